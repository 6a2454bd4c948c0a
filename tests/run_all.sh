#!/usr/bin/env bash
# The whole test suite: formatting, lints, and every test. CI runs exactly this (.ci/run).
set -euo pipefail
cd "$(dirname "$0")/.."
echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy --all-targets -- -D warnings"
cargo clippy --all-targets -- -D warnings
echo "== cargo test"
cargo test --all-targets 2>&1 | tee /tmp/rpp_cargo_test.log
# one summary line in the plain form CI reads
passed=$(grep -Eo '[0-9]+ passed' /tmp/rpp_cargo_test.log | awk '{s+=$1} END {print s+0}')
failed=$(grep -Eo '[0-9]+ failed' /tmp/rpp_cargo_test.log | awk '{s+=$1} END {print s+0}')
echo "cargo: ${passed} passed, ${failed} failed"
