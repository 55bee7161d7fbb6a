# The client SDK. codec/ is gRPC-free and shared with the server (encoder side); posecast_client
# adds the stream client (decoding, interpolation, skinning reference, the gRPC subscription).
add_subdirectory(codec)

add_library(posecast_client STATIC
  src/pose_store.cpp
  src/rig_info.cpp
  src/server_clock.cpp
  src/skinning.cpp
  src/unit_stream.cpp)
add_library(posecast::client ALIAS posecast_client)
target_include_directories(posecast_client PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(posecast_client PUBLIC posecast_codec Threads::Threads PRIVATE $<BUILD_INTERFACE:posecast_options>)
target_compile_features(posecast_client PUBLIC cxx_std_20)
