find_package(GTest REQUIRED)
include(GoogleTest)

file(GLOB POSECAST_UNIT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cpp)
if(NOT POSECAST_WITH_VULKAN)
  # The Vulkan tests need the backend; without it they are left out of the binary.
  list(FILTER POSECAST_UNIT_TEST_SOURCES EXCLUDE REGEX "/vulkan_[^/]*\\.cpp$")
endif()
add_executable(posecast_unit_tests ${POSECAST_UNIT_TEST_SOURCES})
target_link_libraries(posecast_unit_tests PRIVATE posecast_core posecast_codec GTest::gtest GTest::gtest_main TinyGLTF::TinyGLTF)
if(POSECAST_WITH_VULKAN)
  target_link_libraries(posecast_unit_tests PRIVATE posecast_vulkan)
endif()
target_include_directories(posecast_unit_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(posecast_unit_tests PRIVATE
  POSECAST_SHARED_DIR="${POSECAST_SHARED_DIR}"
  POSECAST_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  POSECAST_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
gtest_discover_tests(posecast_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# posecast validate: OK on the demo rigs; on a bad rig, exit status 1 and every error with its
# file and JSON pointer.
if(TARGET posecast)
  foreach(rig rig rig-layers)
    add_test(NAME tool_validate_fox_${rig} COMMAND posecast validate ${CMAKE_SOURCE_DIR}/assets/fox/${rig}.json)
    set_tests_properties(tool_validate_fox_${rig} PROPERTIES LABELS tool PASS_REGULAR_EXPRESSION ": OK: rig ")
  endforeach()
  add_test(NAME tool_validate_bad_rig COMMAND sh -c
    "out=$($<TARGET_FILE:posecast> validate '${CMAKE_CURRENT_SOURCE_DIR}/data/controllers/bad-rig/rig.json' 2>&1); rc=$?; echo \"$out\"; \
     [ $rc -eq 1 ] && \
     echo \"$out\" | grep -qF 'bad.controller.json: /layers/0/stateMachine/states/0/transitions/0/conditions/0/parameter: error: unknown parameter \"sped\"' && \
     echo \"$out\" | grep -qF 'bad.controller.json: /layers/0/stateMachine/states/1/clip: error: unknown clip \"Gallop\"' && \
     echo \"$out\" | grep -qF 'bad.controller.json: /layers/0/stateMachine/states/0/transitions/1: warning:' && \
     echo \"$out\" | grep -qF 'FAILED: 2 error(s)'")
  set_tests_properties(tool_validate_bad_rig PROPERTIES LABELS tool)
  # A rig that loads but does not bake (a K5 weight beyond 1): validate reports what LoadRig would reject.
  add_test(NAME tool_validate_bake_error COMMAND sh -c
    "out=$($<TARGET_FILE:posecast> validate '${CMAKE_CURRENT_SOURCE_DIR}/data/controllers/bake-error/rig.json' 2>&1); rc=$?; echo \"$out\"; \
     [ $rc -eq 1 ] && \
     echo \"$out\" | grep -qF \"clip 'Lean': joint 'b_Root_00' translation key 0: out weight 1.5 is outside [0, 1] (K5)\" && \
     echo \"$out\" | grep -qF 'FAILED: 1 error(s)'")
  set_tests_properties(tool_validate_bake_error PROPERTIES LABELS tool)
  if(POSECAST_WITH_VULKAN)
    # bench vulkan's record: the pose passes right after the state machines (the events need no
    # copy: the state machines write them into host-visible memory), the submission's latency
    # where the device calibrates its clock (lavapipe does), the warm-up it ran, the state
    # machines' blend weights up front (the default form).
    add_test(NAME tool_bench_vulkan_json COMMAND sh -c
      "out=$($<TARGET_FILE:posecast> bench vulkan --workload fox --fox '${CMAKE_SOURCE_DIR}/assets/fox/rig.json' --units 50 --seconds 0.2 --warmup-seconds 0.1 --json 2>&1); rc=$?; echo \"$out\"; \
       [ $rc -eq 0 ] && \
       echo \"$out\" | grep -qE '\"passes\": \\{\"upload\": [0-9.]+, \"state_machine\": [0-9.]+, \"segments\": [0-9.]+' && \
       echo \"$out\" | grep -qE '\"latency_ms\": \\{\"to_gpu_start\": -?[0-9.]+, \"gpu_span\": [0-9.]+, \"after_gpu_end\": -?[0-9.]+\\}' && \
       echo \"$out\" | grep -qF '\"warmup_seconds\": 0.10' && \
       echo \"$out\" | grep -qF '\"state_machine_lazy_weights\": false'")
    set_tests_properties(tool_bench_vulkan_json PROPERTIES LABELS tool)
  endif()
endif()

# End-to-end tests of posecastd on loopback (in-process server, ephemeral port): label "service".
if(TARGET posecast_service)
  file(GLOB POSECAST_SERVICE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/service/*.cpp)
  add_executable(posecast_service_tests ${POSECAST_SERVICE_TEST_SOURCES})
  target_link_libraries(posecast_service_tests PRIVATE posecast_service posecast_options GTest::gtest GTest::gtest_main)
  target_include_directories(posecast_service_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  if(TARGET posecast_vulkan)
    target_compile_definitions(posecast_service_tests PRIVATE POSECAST_WITH_VULKAN=1)  # --backend vulkan test
  endif()
  target_compile_definitions(posecast_service_tests PRIVATE POSECAST_SOURCE_DIR="${CMAKE_SOURCE_DIR}" POSECAST_SHARED_DIR="${POSECAST_SHARED_DIR}")
  gtest_discover_tests(posecast_service_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS service TIMEOUT 120)
endif()
# The server component installs and runs from its prefix (label "install": the release stage
# only, where posecastd is built).
if(TARGET posecastd)
  add_test(NAME server_installed_runs_demo
    COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/install/server_install_runs_demo.sh ${CMAKE_COMMAND} ${CMAKE_BINARY_DIR}
      ${CMAKE_CURRENT_BINARY_DIR}/installed_server)
  set_tests_properties(server_installed_runs_demo PROPERTIES LABELS install TIMEOUT 120)
endif()
if(TARGET posecast_client)
  add_subdirectory(sdk)  # the client SDK (needs the gRPC build)
endif()
