file(GLOB POSECAST_TOOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(posecast ${POSECAST_TOOL_SOURCES})
target_link_libraries(posecast PRIVATE posecast_core CLI11::CLI11)
target_compile_definitions(posecast PRIVATE POSECAST_SHARED_DIR="${POSECAST_SHARED_DIR}")
