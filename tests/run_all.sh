#!/usr/bin/env bash
# The whole test suite: formatting, lints, every Rust test, and the Python bus tests
# (real DDS on loopback against the built nodes). CI runs exactly this (.ci/run).
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
log=$(mktemp -d)
echo "== python packages (requirements.txt)"
python3 -m pip install -q --disable-pip-version-check -r requirements.txt
echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy --all-targets -- -D warnings"
cargo clippy --workspace --all-targets -- -D warnings
echo "== cargo test"
cargo test --workspace 2>&1 | tee "$log/cargo.txt"
echo "== pytest tests/py (bus tests against target/debug nodes)"
# --tests keeps the dev-dependency feature set of `cargo test`, so nothing is rebuilt.
cargo build --workspace --bins --tests
set +e
python3 -m pytest -q -p no:cacheprovider tests/py 2>&1 | tee "$log/pytest.txt"
py=${PIPESTATUS[0]}
set -e
# grep exits 1 when nothing matches (e.g. no "failed" line): never let that end the script.
count() { { grep -Eo "[0-9]+ $1" "$2" || true; } | awk '{s+=$1} END {print s+0}'; }
last() { { grep -Eo "[0-9]+ $1" "$2" || true; } | tail -1 | awk '{print $1+0}'; }
rp=$(count passed "$log/cargo.txt")
rf=$(count failed "$log/cargo.txt")
pp=$(last passed "$log/pytest.txt")
pf=$(last failed "$log/pytest.txt")
pp=${pp:-0}; pf=${pf:-0}
echo "rust: ${rp} passed, ${rf} failed; python: ${pp} passed, ${pf} failed"
echo "total: $((rp + pp)) passed, $((rf + pf)) failed"
[ "$py" -eq 0 ] && [ "$rf" -eq 0 ]
