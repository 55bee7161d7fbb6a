add_executable(posecastd main.cpp)
target_link_libraries(posecastd PRIVATE posecast_service posecast_options CLI11::CLI11)

# `cmake --install <build> --component posecast_server`: the daemon, the tool, the demo's Fox
# (default_demo_rig finds it at <prefix>/share/posecast/assets/fox) and the deploy files.
include(GNUInstallDirs)
install(TARGETS posecastd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT posecast_server)
install(DIRECTORY ${CMAKE_SOURCE_DIR}/assets/fox DESTINATION share/posecast/assets COMPONENT posecast_server)
install(FILES ${CMAKE_SOURCE_DIR}/deploy/posecastd.yaml ${CMAKE_SOURCE_DIR}/deploy/README.md
  DESTINATION share/posecast/deploy COMPONENT posecast_server)
install(FILES ${CMAKE_SOURCE_DIR}/deploy/systemd/posecastd.service
  DESTINATION share/posecast/deploy/systemd COMPONENT posecast_server)
