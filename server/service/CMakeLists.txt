# posecast_service: posecastd's engine (tick thread, subscriptions, history) and its gRPC
# services. The core (posecast_core) stays gRPC-free; only this library links gRPC.
file(GLOB POSECAST_SERVICE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
find_package(yaml-cpp REQUIRED)
add_library(posecast_service STATIC ${POSECAST_SERVICE_SOURCES})
target_include_directories(posecast_service PUBLIC ${CMAKE_SOURCE_DIR}/server)
target_link_libraries(posecast_service
  PUBLIC posecast_core posecast_codec posecast_proto
  PRIVATE posecast_options gRPC::grpc++_reflection yaml-cpp)
target_compile_definitions(posecast_service PRIVATE POSECAST_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
if(TARGET posecast_vulkan)
  target_link_libraries(posecast_service PRIVATE posecast_vulkan)  # --backend vulkan
endif()
