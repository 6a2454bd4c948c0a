#!/usr/bin/env bash
# The main job, on a fresh machine: install the Python packages, build (release), run
# both nodes, send the paper's Table 4 setpoint, print the per-joint results.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install -q -r requirements.txt
cargo build --release --workspace
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
python3 launch_scripts/demo.py --bin-dir target/release "$@"
