#!/usr/bin/env bash
# Reproduce the paper's set-up in one command: build, tune PD then fuzzy PD with the
# paper's PSO settings on Table 4's step, write gain files, report and figures.
# Usage: launch_scripts/paper_tuning.sh [OUT_DIR] [extra rpp_tune flags...]
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-out/paper}"
shift || true
cargo build --release --bin rpp_tune --bin rpp_model
./target/release/rpp_tune --preset paper --out "$out" "$@"
echo
echo "Figures: $out/convergence.png $out/position.png $out/effort.png $out/velocity.png"
echo "Report:  $out/report.md (and report.json); gain files: $out/pd_gains.yaml $out/fuzzy_pd_gains.yaml"
