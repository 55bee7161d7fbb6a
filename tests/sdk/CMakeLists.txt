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

# The SDK installs and exports: an outside project finds it with find_package(posecast_client)
# and builds the example against the installed headers and libraries.
add_test(NAME sdk_installed_example_builds
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/build_installed_example.sh ${CMAKE_COMMAND} ${CMAKE_BINARY_DIR}
    ${CMAKE_SOURCE_DIR}/client-sdk/examples/print_poses ${CMAKE_CURRENT_BINARY_DIR}/installed_example
    ${CMAKE_GENERATOR} ${CMAKE_MAKE_PROGRAM})
set_tests_properties(sdk_installed_example_builds PROPERTIES LABELS sdk TIMEOUT 300)

# The shader's math on a Vulkan device against the CPU reference (optional: with the backend).
if(TARGET posecast_vulkan)
  set(spv ${CMAKE_CURRENT_BINARY_DIR}/skinning_check.spv)
  set(spv_cpp ${CMAKE_CURRENT_BINARY_DIR}/skinning_check.spv.cpp)
  add_custom_command(
    OUTPUT ${spv}
    COMMAND ${GLSLANG_VALIDATOR} -V --target-env vulkan1.2 --quiet
            -I${CMAKE_SOURCE_DIR}/client-sdk/shaders
            --depfile ${spv}.d -o ${spv} ${CMAKE_CURRENT_SOURCE_DIR}/vulkan/skinning_check.comp
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/vulkan/skinning_check.comp
    DEPFILE ${spv}.d
    COMMENT "glslang skinning_check.comp"
    VERBATIM)
  add_custom_command(
    OUTPUT ${spv_cpp}
    COMMAND ${CMAKE_COMMAND} -DSPV=${spv} -DOUT=${spv_cpp} -DNAME=skinning_check
            -P ${CMAKE_SOURCE_DIR}/cmake/EmbedSpirv.cmake
    DEPENDS ${spv} ${CMAKE_SOURCE_DIR}/cmake/EmbedSpirv.cmake
    VERBATIM)
  add_executable(posecast_sdk_vulkan_tests vulkan/sdk_skinning_vulkan_test.cpp ${spv_cpp})
  target_link_libraries(posecast_sdk_vulkan_tests PRIVATE posecast_client posecast_vulkan posecast_options
    GTest::gtest GTest::gtest_main)
  target_include_directories(posecast_sdk_vulkan_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
  gtest_discover_tests(posecast_sdk_vulkan_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "sdk;vulkan")
endif()

# End to end on loopback against the in-process server (posecast_service). The SDK itself never
# links server code; only this test does.
if(TARGET posecast_service)
  add_executable(posecast_sdk_e2e_tests e2e/sdk_e2e_test.cpp e2e/sdk_scripted_server_test.cpp)
  target_link_libraries(posecast_sdk_e2e_tests PRIVATE posecast_client posecast_service posecast_proto posecast_options
    GTest::gtest GTest::gtest_main)
  target_include_directories(posecast_sdk_e2e_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
  target_compile_definitions(posecast_sdk_e2e_tests PRIVATE POSECAST_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  gtest_discover_tests(posecast_sdk_e2e_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "sdk;e2e")
endif()
