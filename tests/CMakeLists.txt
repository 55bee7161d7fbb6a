find_package(GTest REQUIRED)
include(GoogleTest)

file(GLOB POSECAST_UNIT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cpp)
add_executable(posecast_unit_tests ${POSECAST_UNIT_TEST_SOURCES})
target_link_libraries(posecast_unit_tests PRIVATE posecast_core posecast_codec GTest::gtest GTest::gtest_main TinyGLTF::TinyGLTF)
target_include_directories(posecast_unit_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(posecast_unit_tests PRIVATE
  POSECAST_SHARED_DIR="${POSECAST_SHARED_DIR}"
  POSECAST_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  POSECAST_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
gtest_discover_tests(posecast_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# The codec tests alone, linked only against posecast_codec (the codec has no core dependency;
# this binary builds and runs even where the core does not). Not registered with ctest: the
# same tests run inside posecast_unit_tests.
file(GLOB POSECAST_CODEC_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/codec_*_test.cpp)
add_executable(posecast_codec_tests ${POSECAST_CODEC_TEST_SOURCES})
target_link_libraries(posecast_codec_tests PRIVATE posecast_codec posecast_options GTest::gtest GTest::gtest_main)
target_include_directories(posecast_codec_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
