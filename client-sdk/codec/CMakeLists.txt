# posecast_codec: the pose stream codec (encoder, decoder, interpolation buffer, error metric).
# No gRPC and no posecast_core dependency: the server and the client SDK both link it.
add_library(posecast_codec STATIC
  src/bitstream.cpp
  src/codec.cpp
  src/interp.cpp
  src/pose_math.cpp
  src/stream_stats.cpp)
target_include_directories(posecast_codec PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(posecast_codec PRIVATE $<BUILD_INTERFACE:posecast_options>)
target_compile_features(posecast_codec PUBLIC cxx_std_20)
