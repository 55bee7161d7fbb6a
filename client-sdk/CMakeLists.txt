# The client SDK. codec/ is gRPC-free and shared with the server (encoder side).
add_subdirectory(codec)
