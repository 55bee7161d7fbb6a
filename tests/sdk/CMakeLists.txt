# Client SDK tests (label sdk): the gRPC-free core (decoding, interpolation, palette, skinning
# reference), the shader compile, and the installed-SDK build of the example.
file(GLOB POSECAST_SDK_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(posecast_sdk_tests ${POSECAST_SDK_TEST_SOURCES})
target_link_libraries(posecast_sdk_tests PRIVATE posecast_client posecast_options GTest::gtest GTest::gtest_main)
target_include_directories(posecast_sdk_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
gtest_discover_tests(posecast_sdk_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS sdk)

# The instanced skinning shader compiles for Vulkan.
find_program(POSECAST_GLSLANG_VALIDATOR glslangValidator)
if(POSECAST_GLSLANG_VALIDATOR)
  add_test(NAME sdk_skinning_shader_compiles
    COMMAND ${POSECAST_GLSLANG_VALIDATOR} -V ${CMAKE_SOURCE_DIR}/client-sdk/shaders/skinning.vert
      -o ${CMAKE_CURRENT_BINARY_DIR}/skinning.vert.spv)
  set_tests_properties(sdk_skinning_shader_compiles PROPERTIES LABELS sdk)
endif()
