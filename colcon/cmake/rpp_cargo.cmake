# Drive cargo from an ament_cmake package (included by colcon/rpp_control/CMakeLists.txt
# and sim_node/CMakeLists.txt).
#
#   rpp_cargo_build(PACKAGE <cargo package> BINARIES <bin>...)
#
# adds an ALL target that runs cargo on the repository's Cargo workspace every time the
# package is built (cargo decides what is out of date, so source changes are always
# picked up) and installs the binaries to lib/${PROJECT_NAME}/, where `ros2 run` and
# launch_ros look for them.
#
# Cache variables (colcon build --cmake-args -DNAME=VALUE):
#   RPP_CARGO_PROFILE     release (default), debug, or any cargo profile name
#   RPP_CARGO_TARGET_DIR  cargo's target directory; empty = $CARGO_TARGET_DIR at
#                         configure time if set, else <build base>/rpp_cargo_target,
#                         shared by rpp_control and rpp_sim so nothing is built twice
#   RPP_CARGO_TESTS       AUTO (default: ON for the debug profile, OFF otherwise), ON,
#                         OFF: build `--workspace --bins --tests`, what tests/run_all.sh
#                         builds, so a colcon build into the same target dir and the
#                         test suite reuse each other's artifacts (same units, same
#                         features); OFF builds `-p <package> --bins`
#   RPP_CARGO_LOCKED      pass --locked (default ON: Cargo.lock is committed)
#   RPP_CARGO_OFFLINE     pass --offline (default OFF; CARGO_NET_OFFLINE=true also works)
#   RPP_CARGO_ARGS        extra cargo build arguments (;-list), e.g. -j;1
#   RPP_CARGO             the cargo executable (found on PATH, $CARGO_HOME/bin, ~/.cargo/bin)
# (Cache variables stick in an existing build directory until they are set again.)

# The repository root, with symlinks resolved: a checkout linked into a workspace's src/
# then gives cargo the same paths as a build in the checkout itself.
get_filename_component(RPP_REPO_ROOT "${CMAKE_CURRENT_LIST_DIR}/../.." REALPATH)
if(NOT EXISTS "${RPP_REPO_ROOT}/Cargo.toml")
  message(FATAL_ERROR "rpp_cargo: no Cargo.toml at the repository root ${RPP_REPO_ROOT}")
endif()

set(RPP_CARGO_PROFILE "release" CACHE STRING "cargo profile (release, debug, or a custom profile)")
set(RPP_CARGO_TARGET_DIR "" CACHE STRING "cargo target directory (empty: \$CARGO_TARGET_DIR or <build base>/rpp_cargo_target)")
set(RPP_CARGO_LOCKED ON CACHE BOOL "pass --locked to cargo")
set(RPP_CARGO_OFFLINE OFF CACHE BOOL "pass --offline to cargo")
set(RPP_CARGO_ARGS "" CACHE STRING "extra arguments for cargo build (;-separated)")
# AUTO is decided at every configure, so switching RPP_CARGO_PROFILE in an existing
# build directory switches the selection with it
set(RPP_CARGO_TESTS AUTO CACHE STRING "build with --workspace --bins --tests (the test suite's feature set): AUTO (= for debug), ON, OFF")
set_property(CACHE RPP_CARGO_TESTS PROPERTY STRINGS AUTO ON OFF)
if(RPP_CARGO_TESTS STREQUAL "AUTO")
  if(RPP_CARGO_PROFILE STREQUAL "debug" OR RPP_CARGO_PROFILE STREQUAL "dev")
    set(_rpp_with_tests ON)
  else()
    set(_rpp_with_tests OFF)
  endif()
elseif(RPP_CARGO_TESTS)
  set(_rpp_with_tests ON)
else()
  set(_rpp_with_tests OFF)
endif()

find_program(RPP_CARGO cargo HINTS "$ENV{CARGO_HOME}/bin" "$ENV{HOME}/.cargo/bin")
if(NOT RPP_CARGO)
  message(FATAL_ERROR "rpp_cargo: cargo not found (install the Rust toolchain, cargo >= 1.85, or pass -DRPP_CARGO=/path/to/cargo)")
endif()

if(NOT RPP_CARGO_TARGET_DIR STREQUAL "")
  set(_rpp_target_dir "${RPP_CARGO_TARGET_DIR}")
elseif(DEFINED ENV{CARGO_TARGET_DIR} AND NOT "$ENV{CARGO_TARGET_DIR}" STREQUAL "")
  set(_rpp_target_dir "$ENV{CARGO_TARGET_DIR}")
else()
  # colcon builds each package in <build base>/<package>: the parent is shared by both
  # Rust packages of this repository.
  get_filename_component(_rpp_target_dir "${CMAKE_BINARY_DIR}/../rpp_cargo_target" ABSOLUTE)
endif()
# a relative directory (cache variable or environment) is taken relative to the repository
# root, where cargo runs (a STRING, not a PATH cache variable: CMake would make a relative
# PATH absolute against its own working directory, build/<package> under colcon)
get_filename_component(RPP_CARGO_TARGET_DIR_RESOLVED "${_rpp_target_dir}" ABSOLUTE BASE_DIR "${RPP_REPO_ROOT}")

# the profile's output directory: cargo maps dev -> debug, every other profile to its name
if(RPP_CARGO_PROFILE STREQUAL "debug" OR RPP_CARGO_PROFILE STREQUAL "dev")
  set(_rpp_profile_args)
  set(_rpp_profile_dir debug)
elseif(RPP_CARGO_PROFILE STREQUAL "release")
  set(_rpp_profile_args --release)
  set(_rpp_profile_dir release)
else()
  set(_rpp_profile_args --profile ${RPP_CARGO_PROFILE})
  set(_rpp_profile_dir ${RPP_CARGO_PROFILE})
endif()
set(RPP_CARGO_OUT_DIR "${RPP_CARGO_TARGET_DIR_RESOLVED}/${_rpp_profile_dir}")

# cargo runs without the ROS 2 prefixes' entries in PKG_CONFIG_PATH. The Rust crates link
# no ROS library, but openssl-sys (DDS Security, via rustdds) finds OpenSSL with pkg-config
# and reruns its build script whenever PKG_CONFIG_PATH changes: the sourced ROS 2
# environment (and colcon, per package) changed it, so every colcon build after a plain
# `cargo build` rebuilt openssl and everything above it twice (≈ 3 min), and the next plain
# build rebuilt them again. Entries under $AMENT_PREFIX_PATH / $CMAKE_PREFIX_PATH are
# dropped; the user's own entries stay.
set(_rpp_pcp_kept)
string(REPLACE ":" ";" _rpp_pcp_in "$ENV{PKG_CONFIG_PATH}")
string(REPLACE ":" ";" _rpp_ros_prefixes "$ENV{AMENT_PREFIX_PATH}:$ENV{CMAKE_PREFIX_PATH}")
foreach(_entry IN LISTS _rpp_pcp_in)
  if(_entry STREQUAL "")
    continue()
  endif()
  set(_rpp_is_ros FALSE)
  foreach(_prefix IN LISTS _rpp_ros_prefixes)
    if(NOT _prefix STREQUAL "")
      string(FIND "${_entry}/" "${_prefix}/" _at)
      if(_at EQUAL 0)
        set(_rpp_is_ros TRUE)
      endif()
    endif()
  endforeach()
  if(NOT _rpp_is_ros)
    list(APPEND _rpp_pcp_kept "${_entry}")
  endif()
endforeach()
if(_rpp_pcp_kept)
  string(REPLACE ";" ":" _rpp_pcp_kept "${_rpp_pcp_kept}")
  set(RPP_CARGO_ENV "PKG_CONFIG_PATH=${_rpp_pcp_kept}")
else()
  set(RPP_CARGO_ENV --unset=PKG_CONFIG_PATH)
endif()

function(rpp_cargo_build)
  cmake_parse_arguments(ARG "" "PACKAGE" "BINARIES" ${ARGN})
  if(NOT ARG_PACKAGE OR NOT ARG_BINARIES)
    message(FATAL_ERROR "rpp_cargo_build(PACKAGE <name> BINARIES <bin>...)")
  endif()
  if(_rpp_with_tests)
    # exactly what tests/run_all.sh builds: same units, same features, no rebuilds
    set(_select --workspace --bins --tests)
  else()
    set(_select -p ${ARG_PACKAGE} --bins)
  endif()
  set(_args build ${_rpp_profile_args} ${_select}
    --manifest-path "${RPP_REPO_ROOT}/Cargo.toml"
    --target-dir "${RPP_CARGO_TARGET_DIR_RESOLVED}")
  if(RPP_CARGO_LOCKED)
    list(APPEND _args --locked)
  endif()
  if(RPP_CARGO_OFFLINE)
    list(APPEND _args --offline)
  endif()
  list(APPEND _args ${RPP_CARGO_ARGS})

  string(REPLACE ";" " " _shown "${_args}")
  message(STATUS "${PROJECT_NAME}: cargo ${_shown} (env ${RPP_CARGO_ENV})")
  message(STATUS "${PROJECT_NAME}: installs ${ARG_BINARIES} from ${RPP_CARGO_OUT_DIR}")

  # A custom target has no output file, so it is always out of date: cargo runs on
  # every build and does nothing when nothing changed.
  add_custom_target(${PROJECT_NAME}_cargo ALL
    COMMAND "${CMAKE_COMMAND}" -E env ${RPP_CARGO_ENV} "${RPP_CARGO}" ${_args}
    WORKING_DIRECTORY "${RPP_REPO_ROOT}"
    COMMENT "cargo build (${RPP_CARGO_PROFILE}) of ${ARG_PACKAGE}"
    USES_TERMINAL
    VERBATIM)

  foreach(_bin IN LISTS ARG_BINARIES)
    install(PROGRAMS "${RPP_CARGO_OUT_DIR}/${_bin}" DESTINATION lib/${PROJECT_NAME})
  endforeach()
endfunction()
