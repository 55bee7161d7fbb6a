add_subdirectory(core)
add_subdirectory(tools/posecast)
