#!/usr/bin/env bash
# Soak mode of the fault and load suite (docs/faults.md): the same cases as CI with longer
# durations (RPP_SOAK=1: 4 arms for 60 s, floods for 30 s, 5 s sim stop, 500 random CDR
# payloads per topic, 100 000-point setpoints) and the proptest fuzzing of the parsers and
# handlers (tests/core/fuzz_inputs.rs) with many more cases.
#
#   bash tests/soak.sh                       # PROPTEST_CASES=50000 by default (~45 s here)
#   PROPTEST_CASES=100000 bash tests/soak.sh
#   bash tests/soak.sh -k four_arms          # extra arguments go to pytest
#
# The measured figures of every case are appended as JSON lines to $RPP_FAULT_FIGURES
# (default: out/faults/soak_figures.jsonl).
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export RPP_SOAK=1
export PROPTEST_CASES="${PROPTEST_CASES:-50000}"
export RPP_FAULT_FIGURES="${RPP_FAULT_FIGURES:-$PWD/out/faults/soak_figures.jsonl}"
mkdir -p "$(dirname "$RPP_FAULT_FIGURES")"
start=$(date +%s)

echo "== build"
cargo build --workspace --bins

echo "== proptest fuzzing of the parsers and handlers, PROPTEST_CASES=$PROPTEST_CASES"
cargo test --test core fuzz_inputs::
fuzz_s=$(( $(date +%s) - start ))

echo "== fault and load suite, soak durations (figures -> $RPP_FAULT_FIGURES)"
set +e
python3 -m pytest -q -p no:cacheprovider -s -rxX tests/py/test_faults.py tests/py/test_load.py \
    tests/py/test_safety.py "$@"
rc=$?
set -e
echo "soak: fuzzing ${fuzz_s} s, total $(( $(date +%s) - start )) s, pytest rc ${rc}"
exit "$rc"
