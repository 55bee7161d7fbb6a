# A standalone project against the installed SDK:
#   cmake -S client-sdk/examples/print_poses -B build-example -DCMAKE_PREFIX_PATH=<sdk prefix>
cmake_minimum_required(VERSION 3.25)
project(print_poses LANGUAGES CXX)

find_package(posecast_client REQUIRED)

add_executable(print_poses main.cpp)
target_link_libraries(print_poses PRIVATE posecast::client)
target_compile_features(print_poses PRIVATE cxx_std_20)
