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
