# ament_cmake package rpp_control: builds the repository's top-level Cargo package
# (library + rpp_controller, rpp_tune, rpp_model, rpp_record, rpp_view, rpp_floor) with cargo and installs
# the executables, the launch file and the configuration. The Cargo package itself
# stays at the repository root (plain `cargo build` needs no ROS 2); this directory
# only exists because colcon stops descending at the first package it finds, so a
# package.xml at the root would hide msgs/ (rpp_msgs) and sim_node/ (rpp_sim).
cmake_minimum_required(VERSION 3.18)
project(rpp_control NONE)

find_package(ament_cmake REQUIRED)

include("${CMAKE_CURRENT_SOURCE_DIR}/../cmake/rpp_cargo.cmake")

rpp_cargo_build(
  PACKAGE rpp_control
  BINARIES rpp_controller rpp_tune rpp_model rpp_record rpp_view rpp_floor
)

# share/rpp_control/launch/rpp.launch.py finds its configuration in ../config
install(FILES "${RPP_REPO_ROOT}/launch_scripts/rpp.launch.py"
  DESTINATION share/${PROJECT_NAME}/launch)
install(FILES "${RPP_REPO_ROOT}/launch_scripts/foxglove_layout.json"
  DESTINATION share/${PROJECT_NAME}/config)
install(DIRECTORY "${RPP_REPO_ROOT}/launch_scripts/config/"
  DESTINATION share/${PROJECT_NAME}/config
  FILES_MATCHING PATTERN "*.yaml" PATTERN "*.urdf")

ament_package()
