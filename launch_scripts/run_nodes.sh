#!/usr/bin/env bash
# Start rpp_sim and rpp_controller together without ROS 2 installed (the plain
# counterpart of rpp.launch.py). Stops both cleanly on SIGINT/SIGTERM (SIGINT first,
# then SIGTERM after 5 s, as ros2 launch does).
#
# Usage: launch_scripts/run_nodes.sh [--release|--debug] [--ns /arm] [--sim-time]
#                                    [--gains FILE] [-- extra controller ros-args]
# Env: ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (keep DDS on this host).
set -euo pipefail
cd "$(dirname "$0")/.."
profile=release ns=/ sim_time=false gains=""
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --release) profile=release ;;
    --debug) profile=debug ;;
    --ns) ns="$2"; shift ;;
    --sim-time) sim_time=true ;;
    --gains) gains="$2"; shift ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n 2,10p "$0"; exit 0 ;;
    *) echo "run_nodes.sh: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
bin="${CARGO_TARGET_DIR:-target}/$profile"
if [ ! -x "$bin/rpp_controller" ] || [ ! -x "$bin/rpp_sim" ]; then
  if [ "$profile" = release ]; then cargo build --release --workspace; else cargo build --workspace; fi
fi
ctl_args=(--ros-args -r "__ns:=$ns" -p "use_sim_time:=$sim_time")
[ -n "$gains" ] && ctl_args+=(--params-file "$gains")
ctl_args+=("${extra[@]}")
"$bin/rpp_sim" --ros-args -r "__ns:=$ns" -p "use_sim_time:=$sim_time" &
sim=$!
"$bin/rpp_controller" "${ctl_args[@]}" &
ctl=$!
stop() {
  kill -INT "$ctl" "$sim" 2>/dev/null || true
  for _ in $(seq 50); do
    kill -0 "$ctl" 2>/dev/null || kill -0 "$sim" 2>/dev/null || break
    sleep 0.1
  done
  kill -TERM "$ctl" "$sim" 2>/dev/null || true
  wait "$ctl" "$sim" 2>/dev/null || true
}
trap 'stop; exit 0' INT TERM
wait -n "$ctl" "$sim" || true
stop
