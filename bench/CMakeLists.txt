# Benchmarks print numbers; they never fail on timing. `posecast bench ...` is the user-facing
# entry point; workloads live in the core so the tool and these targets share them.

if(POSECAST_WITH_VULKAN)
  add_executable(posecast_bench_vulkan_pose vulkan_pose_bench.cpp)
  target_link_libraries(posecast_bench_vulkan_pose PRIVATE posecast_vulkan)
  target_compile_definitions(posecast_bench_vulkan_pose PRIVATE POSECAST_SHARED_DIR="${POSECAST_SHARED_DIR}")
endif()

# Key lookup (K2): the baked uniform time index vs the seed's linear search vs binary search.
find_package(benchmark REQUIRED)
add_executable(posecast_bench_key_lookup key_lookup_bench.cpp)
target_link_libraries(posecast_bench_key_lookup PRIVATE posecast_core benchmark::benchmark)

if(TARGET posecast_service)
  add_executable(posecast_bench_service service_bench.cpp)
  target_link_libraries(posecast_bench_service PRIVATE posecast_service)
  target_include_directories(posecast_bench_service PRIVATE ${CMAKE_SOURCE_DIR}/tests)
  target_compile_definitions(posecast_bench_service PRIVATE POSECAST_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
endif()

# Client SDK: frame decode and palette sampling per unit (synthetic Fox-shaped rig).
if(TARGET posecast_client)
  add_executable(posecast_bench_sdk sdk_client_bench.cpp)
  target_link_libraries(posecast_bench_sdk PRIVATE posecast_client posecast_options benchmark::benchmark)
  target_include_directories(posecast_bench_sdk PRIVATE ${CMAKE_SOURCE_DIR}/tests)
endif()
