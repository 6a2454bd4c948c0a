#!/usr/bin/env bash
# Build the rpp_anchor package (benches/bus_bench.py --anchor) with colcon against the ROS 2
# Jazzy bundle, out of tree, Release:
#
#   benches/rclcpp_anchor/build.sh OUT_DIR
#
# OUT_DIR gets src/rpp_anchor (a copy of this package), build/, install/ (merged), log/ and
# build.log; the last line printed on stdout is the executable,
# OUT_DIR/install/lib/rpp_anchor/rpp_anchor. Cached: nothing is rebuilt while the package's
# sources (and the bundle's path) hash as at the last successful build.
#
# The package carries a COLCON_IGNORE: the repository is itself a colcon source tree
# (rpp_msgs, rpp_sim, rpp_control), which must not grow a fourth package. The copy in
# OUT_DIR/src has none, and OUT_DIR gets one of its own (OUT_DIR may sit in the checkout).
#
# The bundle: $ROS2_JAZZY_ENV if set, else ../shared/ros2-jazzy/env.sh beside the
# repository. Exit status 2, with the reason on stderr, when there is no ROS 2 to build
# against; 1 when the build fails.
set -euo pipefail

here=$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")" && pwd -P)
repo=$(cd -- "$here/../.." && pwd -P)
if [ $# -ne 1 ]; then
  echo "usage: $0 OUT_DIR" >&2
  exit 64
fi
env_sh=${ROS2_JAZZY_ENV:-$repo/../shared/ros2-jazzy/env.sh}
if [ ! -f "$env_sh" ]; then
  echo "no ROS 2: $env_sh not found" >&2
  exit 2
fi
# shellcheck disable=SC1090
source "$env_sh"
root=${ROS2_JAZZY_ROOT:-$(cd -- "$(dirname -- "$env_sh")" && pwd -P)}
if [ ! -f "$root/ros/share/rclcpp/cmake/rclcppConfig.cmake" ]; then
  echo "no rclcpp CMake config in $root/ros/share/rclcpp/cmake" >&2
  exit 2
fi
for tool in colcon g++ make; do
  if ! command -v "$tool" >/dev/null; then
    echo "no $tool on PATH" >&2
    exit 2
  fi
done

mkdir -p -- "$1"
out=$(cd -- "$1" && pwd -P)
: >"$out/COLCON_IGNORE"
exe=$out/install/lib/rpp_anchor/rpp_anchor
stamp=$out/.sources.sha256
files=(package.xml CMakeLists.txt src/rpp_anchor.cpp)
hash=$( (cd "$here" && sha256sum "${files[@]}"; echo "bundle $root") | sha256sum | cut -d' ' -f1)
if [ -x "$exe" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$hash" ]; then
  echo "rpp_anchor: up to date ($exe)" >&2
  echo "$exe"
  exit 0
fi

rm -f -- "$stamp"
rm -rf -- "$out/src"
mkdir -p "$out/src/rpp_anchor/src"
for f in "${files[@]}"; do
  cp -- "$here/$f" "$out/src/rpp_anchor/$f"
done
cd "$out"
# -DRMW_IMPLEMENTATION=rmw_cyclonedds_cpp only picks the RMW whose CMake config
# find_package(rclcpp) loads (rmw_implementation's default): the bundle's Fast DDS config
# wants Debian's libfoonathan-memory-dev and libtinyxml2-dev (its README), Cyclone's needs
# nothing. The executable links only librmw_implementation, which loads the RMW named by
# $RMW_IMPLEMENTATION at run time: the same binary runs under both RMWs.
if ! colcon --log-base "$out/log" build --base-paths "$out/src" --packages-select rpp_anchor --merge-install \
     --build-base "$out/build" --install-base "$out/install" \
     --cmake-args -DCMAKE_BUILD_TYPE=Release -DRMW_IMPLEMENTATION=rmw_cyclonedds_cpp >"$out/build.log" 2>&1; then
  echo "rpp_anchor: colcon build failed (full log: $out/build.log):" >&2
  tail -n 30 "$out/build.log" >&2
  exit 1
fi
if [ ! -x "$exe" ]; then
  echo "rpp_anchor: colcon build succeeded but $exe is missing" >&2
  exit 1
fi
echo "$hash" >"$stamp"
echo "rpp_anchor: built ($out/build.log)" >&2
echo "$exe"
