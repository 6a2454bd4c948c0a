#!/usr/bin/env bash
# The second main job: an unknown 5 kg payload on the plant (rpp_sim -p payload_kg:=5).
# Builds (release), then for fuzzy PD, fuzzy PID and adaptive inverse dynamics (the shipped
# launch_scripts/config/tuned_<mode>.yaml) runs both nodes and rpp_record, sends the Table 4
# setpoint, records each run (out/demo_payload/bag_<mode>) and writes the comparison from
# the bags: out/demo_payload/compare/{comparison.md,d2.png,estimates.png}.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install -q -r requirements.txt
cargo build --release --workspace
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
python3 launch_scripts/demo.py --bin-dir target/release --modes fuzzy_pd,fuzzy_pid,adaptive \
  --payload-kg 5 --out out/demo_payload "$@"
