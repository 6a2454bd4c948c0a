# ament_cmake package rpp_sim: builds the Cargo package in this directory (a member of
# the repository's Cargo workspace) with cargo and installs lib/rpp_sim/rpp_sim.
# See ../colcon/cmake/rpp_cargo.cmake for the options (-DRPP_CARGO_PROFILE=...,
# -DRPP_CARGO_TARGET_DIR=...).
cmake_minimum_required(VERSION 3.18)
project(rpp_sim NONE)

find_package(ament_cmake REQUIRED)

include("${CMAKE_CURRENT_SOURCE_DIR}/../colcon/cmake/rpp_cargo.cmake")

rpp_cargo_build(
  PACKAGE rpp_sim
  BINARIES rpp_sim
)

ament_package()
