# posecast_vulkan: the Vulkan compute backend. Links to posecast_core; the core never links to it.
find_package(Vulkan REQUIRED)
find_program(GLSLANG_VALIDATOR glslangValidator REQUIRED)

# Compute shaders: glslang -> SPIR-V (Vulkan 1.2) -> a generated .cpp with the words.
set(POSECAST_SHADERS layout_probe exact_math_probe pose_segments pose_sample_blend pose_hierarchy pose_skinning pose_fused pose_one_layer pose_float_curves sm_apply_writes state_machine)
set(spirv_sources)
foreach(name IN LISTS POSECAST_SHADERS)
  set(src ${CMAKE_SOURCE_DIR}/shaders/${name}.comp)
  set(spv ${CMAKE_CURRENT_BINARY_DIR}/shaders/${name}.spv)
  set(cpp ${CMAKE_CURRENT_BINARY_DIR}/shaders/${name}.spv.cpp)
  add_custom_command(
    OUTPUT ${spv}
    COMMAND ${GLSLANG_VALIDATOR} -V --target-env vulkan1.2 --quiet
            -I${CMAKE_SOURCE_DIR}/server -I${CMAKE_SOURCE_DIR}/shaders
            --depfile ${spv}.d -o ${spv} ${src}
    DEPENDS ${src}
    DEPFILE ${spv}.d
    COMMENT "glslang ${name}.comp"
    VERBATIM)
  add_custom_command(
    OUTPUT ${cpp}
    COMMAND ${CMAKE_COMMAND} -DSPV=${spv} -DOUT=${cpp} -DNAME=${name}
            -P ${CMAKE_SOURCE_DIR}/cmake/EmbedSpirv.cmake
    DEPENDS ${spv} ${CMAKE_SOURCE_DIR}/cmake/EmbedSpirv.cmake
    VERBATIM)
  list(APPEND spirv_sources ${cpp})
endforeach()

file(GLOB POSECAST_VULKAN_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(posecast_vulkan STATIC ${POSECAST_VULKAN_SOURCES} ${spirv_sources})
target_include_directories(posecast_vulkan PUBLIC ${CMAKE_SOURCE_DIR}/server)
target_link_libraries(posecast_vulkan PUBLIC posecast_core Vulkan::Vulkan)
target_compile_definitions(posecast_vulkan PUBLIC POSECAST_WITH_VULKAN=1)
