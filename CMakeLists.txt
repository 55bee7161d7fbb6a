cmake_minimum_required(VERSION 3.25)
project(posecast VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

option(POSECAST_WERROR "Treat warnings as errors" OFF)
option(POSECAST_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(POSECAST_BUILD_TESTS "Build the unit tests" ON)
option(POSECAST_BUILD_BENCH "Build the benchmarks" ON)
option(POSECAST_WITH_VULKAN "Build the Vulkan compute backend (posecast_vulkan)" ON)
option(POSECAST_WITH_GRPC "Build the gRPC wire contract (posecast_proto) and the server (posecastd)" ON)

include(cmake/CompilerOptions.cmake)

find_package(glm REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(Threads REQUIRED)
find_package(CLI11 CONFIG QUIET)

# Where the shared assets live (../shared beside the checkout); tests read real models from it.
set(POSECAST_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "The shared folder with spec and assets")

if(POSECAST_WITH_GRPC)
  # Found here so that the imported targets are visible to proto/, server/ and client-sdk/.
  find_package(Protobuf REQUIRED)
  find_package(gRPC CONFIG REQUIRED)
  add_subdirectory(proto)
endif()
add_subdirectory(client-sdk)
add_subdirectory(server)
if(POSECAST_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(POSECAST_BUILD_BENCH)
  add_subdirectory(bench)
endif()
