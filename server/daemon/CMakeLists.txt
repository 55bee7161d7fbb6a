add_executable(posecastd main.cpp)
target_link_libraries(posecastd PRIVATE posecast_service posecast_options CLI11::CLI11)
