# The client SDK. codec/ is gRPC-free and shared with the server (encoder side); posecast_client
# adds the stream client: decoding into caller buffers, interpolation, the palette and skinning
# reference, and the gRPC connection and subscription. Installed and exported as
# find_package(posecast_client) -> posecast::client, posecast::codec, posecast::proto.
add_subdirectory(codec)

if(NOT TARGET posecast_proto)
  message(STATUS "posecast_client: no posecast_proto (POSECAST_WITH_GRPC=OFF): the SDK is not built")
  return()
endif()

add_library(posecast_client STATIC
  src/client.cpp
  src/pose_store.cpp
  src/rig_info.cpp
  src/server_clock.cpp
  src/skinning.cpp
  src/unit_stream.cpp)
add_library(posecast::client ALIAS posecast_client)
target_include_directories(posecast_client PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
# posecast_proto is private: the public headers expose no generated types.
target_link_libraries(posecast_client
  PUBLIC posecast_codec Threads::Threads
  PRIVATE posecast_proto $<BUILD_INTERFACE:posecast_options>)
target_compile_features(posecast_client PUBLIC cxx_std_20)
if(POSECAST_SANITIZE)
  # The installed libraries of a sanitized build need the sanitizer runtimes in the consumer.
  target_link_options(posecast_client INTERFACE $<INSTALL_INTERFACE:-fsanitize=address,undefined>)
endif()

# ---- install and export -----------------------------------------------------------------------
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
set(POSECAST_CLIENT_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/posecast_client)
set_target_properties(posecast_client PROPERTIES EXPORT_NAME client)
set_target_properties(posecast_codec PROPERTIES EXPORT_NAME codec)
set_target_properties(posecast_proto PROPERTIES EXPORT_NAME proto)
install(TARGETS posecast_client posecast_codec posecast_proto
  EXPORT posecast_clientTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT posecast_sdk
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT posecast_sdk
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/posecast codec/include/posecast
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT posecast_sdk)
# The generated headers (posecast/v1/*.pb.h) and the .proto sources they came from.
install(DIRECTORY ${POSECAST_PROTO_GENERATED_DIR}/posecast
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT posecast_sdk
  FILES_MATCHING PATTERN "*.h")
install(DIRECTORY ${POSECAST_PROTO_SOURCE_DIR}/posecast
  DESTINATION ${CMAKE_INSTALL_DATADIR}/posecast/proto COMPONENT posecast_sdk
  FILES_MATCHING PATTERN "*.proto")
install(FILES shaders/skinning.vert shaders/skinning.glsl
  DESTINATION ${CMAKE_INSTALL_DATADIR}/posecast/shaders COMPONENT posecast_sdk)
install(EXPORT posecast_clientTargets
  NAMESPACE posecast::
  DESTINATION ${POSECAST_CLIENT_CMAKE_DIR} COMPONENT posecast_sdk)
configure_package_config_file(cmake/posecast_clientConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/posecast_clientConfig.cmake
  INSTALL_DESTINATION ${POSECAST_CLIENT_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/posecast_clientConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES
  ${CMAKE_CURRENT_BINARY_DIR}/posecast_clientConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/posecast_clientConfigVersion.cmake
  DESTINATION ${POSECAST_CLIENT_CMAKE_DIR} COMPONENT posecast_sdk)
