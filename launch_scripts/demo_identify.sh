#!/usr/bin/env bash
# From a recording to a tuned controller (issue 20), on the bus: excite the arm (rpp_sim with a
# 5 kg payload and joint friction the controller does not know), record, identify its dynamics
# from the bag, re-tune fuzzy PD on the identified model, and run the Table 4 step before/after.
# Output: out/demo_identify/{summary.md,summary.json,identified.yaml,tune/,compare/*.png}.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install -q -r requirements.txt
cargo build --release --workspace
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
python3 launch_scripts/demo_identify.py --bin-dir target/release "$@"
