find_package(GTest REQUIRED)
include(GoogleTest)

file(GLOB POSECAST_UNIT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cpp)
if(NOT POSECAST_WITH_VULKAN)
  # The Vulkan tests need the backend; without it they are left out of the binary.
  list(FILTER POSECAST_UNIT_TEST_SOURCES EXCLUDE REGEX "/vulkan_[^/]*\\.cpp$")
endif()
add_executable(posecast_unit_tests ${POSECAST_UNIT_TEST_SOURCES})
target_link_libraries(posecast_unit_tests PRIVATE posecast_core GTest::gtest GTest::gtest_main TinyGLTF::TinyGLTF)
if(POSECAST_WITH_VULKAN)
  target_link_libraries(posecast_unit_tests PRIVATE posecast_vulkan)
endif()
target_include_directories(posecast_unit_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(posecast_unit_tests PRIVATE
  POSECAST_SHARED_DIR="${POSECAST_SHARED_DIR}"
  POSECAST_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  POSECAST_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
gtest_discover_tests(posecast_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)
