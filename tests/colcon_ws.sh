#!/usr/bin/env bash
# Build this repository as ROS users do: a colcon workspace WS_DIR whose src/ holds a copy
# of the checkout (tracked files plus untracked, not ignored ones: the working tree as
# it is, uncommitted changes included; never target/ or .git/), then `colcon build` there.
# Builds rpp_msgs, rpp_sim and rpp_control into WS_DIR/{build,install,log}.
#
# Usage: tests/colcon_ws.sh WS_DIR [--profile debug|release] [--link] [-- extra colcon build args]
#
#   --profile P   cargo profile (default debug: with `--workspace --bins --tests`, the
#                 artifacts tests/run_all.sh builds, so a warm target/ is reused as is)
#   --link        src/rpp_control is a symlink to the checkout instead of a copy (cargo
#                 then builds the checkout's own files: never out of step with them)
#
# cargo's target directory is $CARGO_TARGET_DIR, else the repository's target/ (passed
# as -DRPP_CARGO_TARGET_DIR): the copy keeps the files' modification times, so cargo
# finds the units it already built fresh. ROS 2: uses `colcon` from PATH, else sources
# $ROS2_ENV, else ../shared/ros2-jazzy/env.sh (next to the checkout), else
# /opt/ros/jazzy/setup.bash.
# Afterwards: `source WS_DIR/install/setup.bash` (not set -u safe), then e.g.
# `ros2 launch rpp_control rpp.launch.py`. Exits non-zero when anything fails; the last
# line is "colcon_ws: built in N s (...)".
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd -P)
ws="" profile=debug link=0
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --profile) profile="${2:?--profile needs debug or release}"; shift ;;
    --profile=*) profile="${1#--profile=}" ;;
    --link) link=1 ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n 2,21p "$0"; exit 0 ;;
    -*) echo "colcon_ws.sh: unknown argument $1" >&2; exit 2 ;;
    *) [ -z "$ws" ] || { echo "colcon_ws.sh: one WS_DIR only" >&2; exit 2; }; ws="$1" ;;
  esac
  shift
done
[ -n "$ws" ] || { grep -m1 "^# Usage:" "$0" >&2; exit 2; }
case "$profile" in debug|release) ;; *) echo "colcon_ws.sh: --profile debug|release, not $profile" >&2; exit 2 ;; esac
mkdir -p "$ws"
ws=$(cd "$ws" && pwd -P)
[ "$ws" != "$repo" ] || { echo "colcon_ws.sh: WS_DIR must not be the repository itself" >&2; exit 2; }
target="${CARGO_TARGET_DIR:-$repo/target}"
case "$target" in /*) ;; *) target="$repo/$target" ;; esac

if ! command -v colcon >/dev/null 2>&1; then
  env_sh="${ROS2_ENV:-}"
  if [ -z "$env_sh" ]; then
    for f in "$repo/../shared/ros2-jazzy/env.sh" /opt/ros/jazzy/setup.bash; do
      if [ -f "$f" ]; then env_sh="$f"; break; fi
    done
  fi
  [ -n "$env_sh" ] || { echo "colcon_ws.sh: no colcon on PATH and no ROS 2 environment found (set ROS2_ENV)" >&2; exit 1; }
  set +u
  # shellcheck disable=SC1090
  source "$env_sh"
  set -u
fi
command -v colcon >/dev/null 2>&1 || { echo "colcon_ws.sh: colcon not found after sourcing the ROS 2 environment" >&2; exit 1; }

start=$(date +%s.%N)
src="$ws/src/rpp_control"
rm -rf "$src"
mkdir -p "$ws/src"
if [ "$link" = 1 ]; then
  ln -s "$repo" "$src"
else
  # tar keeps modification times (cargo compares them with its fingerprints)
  mkdir -p "$src"
  if git -C "$repo" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
    (
      cd "$repo"
      # tracked and untracked-not-ignored files, minus tracked files deleted in the tree
      comm -23 <(git ls-files -co --exclude-standard | LC_ALL=C sort -u) <(git ls-files -d | LC_ALL=C sort -u) |
        tar -cf - --no-recursion --verbatim-files-from -T -
    ) | tar -xf - --no-same-owner -C "$src"
  else
    (cd "$repo" && tar -cf - --exclude=./target --exclude=./.git --exclude=./out .) | tar -xf - --no-same-owner -C "$src"
  fi
fi

# Every cache variable of colcon/cmake/rpp_cargo.cmake is set, so a reused WS_DIR/build
# keeps none from an earlier call. Of the extra colcon arguments, whatever follows their
# --cmake-args joins ours (colcon would keep only the last --cmake-args).
colcon_args=()
cmake_args=("-DRPP_CARGO_PROFILE=$profile" "-DRPP_CARGO_TARGET_DIR=$target" -DRPP_CARGO_TESTS=AUTO
  -DRPP_CARGO_LOCKED=ON -DRPP_CARGO_OFFLINE=OFF -DRPP_CARGO_ARGS=)
in_cmake=0
for a in ${extra[@]+"${extra[@]}"}; do
  if [ "$in_cmake" = 1 ]; then cmake_args+=("$a")
  elif [ "$a" = --cmake-args ]; then in_cmake=1
  else colcon_args+=("$a")
  fi
done
cd "$ws"
colcon build --event-handlers console_cohesion+ ${colcon_args[@]+"${colcon_args[@]}"} --cmake-args "${cmake_args[@]}"

# install/<pkg>/<rel> (colcon's default isolated layout) or install/<rel> (--merge-install)
for rel in lib/rpp_control/rpp_controller lib/rpp_control/rpp_tune lib/rpp_control/rpp_model \
  lib/rpp_control/rpp_record lib/rpp_sim/rpp_sim share/rpp_control/launch/rpp.launch.py \
  share/rpp_control/config/tuned_fuzzy_pd.yaml share/rpp_control/config/rpp_arm.urdf \
  share/rpp_msgs/msg/FuzzyPdState.msg share/rpp_msgs/msg/AdaptiveState.msg share/ament_index/resource_index/packages/rpp_control; do
  pkg=${rel#*/}; pkg=${pkg%%/*}
  [ "$pkg" != ament_index ] || pkg=rpp_control
  [ -e "$ws/install/$pkg/$rel" ] || [ -e "$ws/install/$rel" ] || { echo "colcon_ws.sh: missing install/[$pkg/]$rel" >&2; exit 1; }
done
end=$(date +%s.%N)
echo "colcon_ws: built in $(awk -v a="$start" -v b="$end" 'BEGIN {printf "%.1f", b - a}') s ($ws, profile $profile, target dir $target)"
