#!/usr/bin/env bash
# The real-ROS 2 suite (tests/ros2/): the ros2 CLI, rclpy, ros2 bag and ros2 launch of a
# ROS 2 Jazzy against the built nodes, under rmw_fastrtps_cpp and rmw_cyclonedds_cpp,
# with LOCALHOST discovery on the host and default discovery inside private network
# namespaces. Called by tests/run_all.sh; extra arguments go to pytest (e.g. -k cli, -x).
#
#   bash tests/ros2/run.sh [PYTEST_ARGS...]
#
# Needs ROS 2 Jazzy: $ROS2_ENV, ../shared/ros2-jazzy/env.sh beside the checkout,
# or an already sourced Jazzy (ROS_DISTRO=jazzy, ros2 on
# PATH). Without one it prints "SKIP: ..." and exits 0. Nodes: target/release, else
# target/debug ($RPP_ROS2_PROFILE=debug|release: that profile only). Knobs:
# RPP_ROS2_REPEAT (runs per CLI command and configuration, default 5; RPP_ROS2_FULL=1: 20),
# RPP_ROS2_PARALLEL (CLI processes at once, 5), RPP_ROS2_SPIN_TIME (2 s),
# RPP_ROS2_CLI_TIMEOUT (15 s), RPP_ROS2_COLCON_WS (reuse a built workspace),
# RPP_ROS2_REPORT (where the JSON tallies go).
# Exit status: pytest's (0 = all passed or skipped).
set -euo pipefail
cd "$(dirname "$0")/../.."
repo=$(pwd -P)

env_sh=""
for f in "${ROS2_ENV:-}" "$repo/../shared/ros2-jazzy/env.sh"; do
  if [ -n "$f" ] && [ -f "$f" ]; then env_sh=$f; break; fi
done
if [ -z "$env_sh" ] && ! { [ "${ROS_DISTRO:-}" = jazzy ] && command -v ros2 >/dev/null 2>&1; }; then
  echo "SKIP: tests/ros2: no ROS 2 Jazzy (no ../shared/ros2-jazzy/env.sh, \$ROS2_ENV or sourced Jazzy with ros2 on PATH)"
  exit 0
fi
[ -z "$env_sh" ] || export ROS2_ENV="$env_sh"
missing=$(python3 - <<'EOF'
import importlib.util
print(" ".join(m for m in ("pytest", "mcap", "rosbags", "matplotlib", "yaml") if importlib.util.find_spec(m) is None))
EOF
)
if [ -n "$missing" ]; then
  echo "tests/ros2: python packages missing ($missing): python3 -m pip install -r requirements.txt" >&2
  exit 1
fi
case "${RPP_ROS2_PROFILE:-}" in
  debug|release) profiles=$RPP_ROS2_PROFILE ;;
  "") profiles="release debug" ;;
  *) echo "tests/ros2: RPP_ROS2_PROFILE must be debug or release, not $RPP_ROS2_PROFILE" >&2; exit 2 ;;
esac
for b in rpp_sim rpp_controller rpp_record; do
  found=""
  for p in $profiles; do
    if [ -x "${CARGO_TARGET_DIR:-target}/$p/$b" ]; then found=$p; break; fi
  done
  if [ -z "$found" ]; then
    echo "tests/ros2: $b not built in target/{${profiles// /,}} (cargo build --workspace --bins --tests)" >&2
    exit 1
  fi
done
echo "tests/ros2: nodes from ${CARGO_TARGET_DIR:-target}/$found, ROS 2 from ${env_sh:-the calling environment}"
start=$(date +%s)
set +e
# the pytest process must not be on a host-wide discovery range either way: children get
# their environment from the fixtures; ROS_* of the caller are irrelevant to it
# test paths given (tests/ros2/test_x.py[::name]): run those, else the whole directory
paths=(tests/ros2)
for a in "$@"; do
  case "$a" in tests/ros2/*) paths=() ;; esac
done
python3 -m pytest -q -p no:cacheprovider -rfEs --durations=12 ${paths[@]+"${paths[@]}"} "$@"
rc=$?
set -e
echo "tests/ros2: $(( $(date +%s) - start )) s wall, pytest exit status $rc"
exit "$rc"
