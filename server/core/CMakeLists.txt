# posecast_core: the animation core. Authoring data, importers, baker and the CPU backend.
# It knows nothing of Vulkan or gRPC.
file(GLOB_RECURSE POSECAST_CORE_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
# Unity's text serialization (import/unity) is read with yaml-cpp, one document body at a time.
find_package(yaml-cpp REQUIRED)
add_library(posecast_core STATIC ${POSECAST_CORE_SOURCES})
target_include_directories(posecast_core PUBLIC ${CMAKE_SOURCE_DIR}/server)
target_link_libraries(posecast_core
  PUBLIC posecast_options glm::glm nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE TinyGLTF::TinyGLTF yaml-cpp)
target_compile_definitions(posecast_core PUBLIC GLM_FORCE_XYZW_ONLY GLM_ENABLE_EXPERIMENTAL)
# The stream adapter (core/stream) hands poses to the pose codec.
target_link_libraries(posecast_core PUBLIC posecast_codec)
# The pose stage's AVX2 kernel (runtime dispatch, runtime/cpu/pose_wide.h): only this file is
# compiled for AVX2; the rest of the binary stays SSE2 (any x86-64).
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/runtime/cpu/pose_stage_avx2.cpp
  PROPERTIES COMPILE_OPTIONS "-mavx2")
