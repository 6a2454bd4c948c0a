#!/usr/bin/env bash
# The whole test suite: formatting, lints, every Rust test, the Python bus tests (real
# DDS on loopback against the built nodes) and, where a ROS 2 Jazzy is found, the real-ROS
# suite tests/ros2 (both RMWs, loopback and default discovery in network namespaces).
# CI runs exactly this (.ci/run).
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# no incremental cache: a fresh build is what CI does, and the cache doubles the disk it needs
export CARGO_INCREMENTAL=${CARGO_INCREMENTAL:-0}
log=$(mktemp -d)
echo "== python packages (requirements.txt)"
python3 -m pip install -q --disable-pip-version-check -r requirements.txt
# nftables (packet loss on the link of tests/py/test_two_hosts.py); that test skips with the
# reason where it cannot be installed
if ! command -v nft >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  echo "== nftables (apt-get)"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q nftables >/dev/null 2>&1 \
    || { apt-get update -q >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q nftables >/dev/null 2>&1; } \
    || echo "nftables not installed: tests/py/test_two_hosts.py will skip"
fi
# chromium for the real-browser suite (tests/browser: Lichtblick in headless chromium, driven
# by Playwright for Python from requirements.txt); that suite skips with the reason where it
# cannot be installed
if ! command -v chromium >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  echo "== chromium (apt-get)"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium >/dev/null 2>&1 \
    || { apt-get update -q >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium >/dev/null 2>&1; } \
    || echo "chromium not installed: tests/browser will skip"
fi
echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy + cargo test: every target built once, through clippy-driver (-D warnings)"
# tests/clippy_rustc.sh: the workspace's crates compile through clippy-driver, so this build
# lints every target (as `cargo clippy --workspace --all-targets -- -D warnings`) and is the
# one the tests below run; exported so every later cargo call (the bins, the colcon
# workspace) reuses it instead of rebuilding the workspace's crates
export RUSTC_WORKSPACE_WRAPPER="$PWD/tests/clippy_rustc.sh"
cargo test --workspace --all-targets --no-run
# With a ROS 2 Jazzy beside the checkout, tests/ros/type_hashes.rs also checks our type hashes
# against every type description it installed (share/*/msg|srv/*.json): only its
# AMENT_PREFIX_PATH is passed on, the rest of the ROS environment stays out of the tests.
ros2_env=""
for f in "${ROS2_ENV:-}" ../shared/ros2-jazzy/env.sh; do
  if [ -n "$f" ] && [ -f "$f" ]; then ros2_env=$f; break; fi
done
ament=""
[ -z "$ros2_env" ] || ament=$(bash -c 'source "$1" >/dev/null 2>&1; echo "${AMENT_PREFIX_PATH:-}"' _ "$ros2_env")
AMENT_PREFIX_PATH="${ament:-${AMENT_PREFIX_PATH:-}}" cargo test --workspace 2>&1 | tee "$log/cargo.txt"
echo "== third_party/rustdds: unit tests of the rpp_control patches (security feature)"
# the vendored crate is not a workspace member: its own tests run in a copy outside the
# workspace, with this workspace's Cargo.lock (the same dependency versions)
rdds=$(mktemp -d)
cp -r third_party/rustdds "$rdds/" && cp Cargo.lock "$rdds/rustdds/" && printf '\n[workspace]\n' >> "$rdds/rustdds/Cargo.toml"
(cd "$rdds/rustdds" && RUSTC_WORKSPACE_WRAPPER= CARGO_TARGET_DIR="$rdds/target" \
  cargo test --features security --lib -- rpp_control_patch_tests remote_vendor) 2>&1 | tee -a "$log/cargo.txt"
rm -rf "$rdds"
echo "== pytest tests/py (bus tests against target/debug nodes)"
# --tests keeps the dev-dependency feature set of `cargo test`, so nothing is rebuilt.
cargo build --workspace --bins --tests
set +e
python3 -m pytest -q -p no:cacheprovider tests/py 2>&1 | tee "$log/pytest.txt"
py=${PIPESTATUS[0]}
set -e
echo "== real browser: tests/browser (Lichtblick + rpp_view, headless chromium)"
set +e
bash tests/browser/run.sh 2>&1 | tee "$log/browser.txt"
br=${PIPESTATUS[0]}
set -e
echo "== real ROS 2 Jazzy: tests/ros2 (ros2 CLI, rclpy, ros2 bag, ros2 launch, colcon; both RMWs)"
# skipped with its reason when no Jazzy is found (tests/ros2/run.sh); uses the debug
# binaries built above, so what is tested is what this checkout builds
# RPP_ROS2_TESTS=0 leaves it out (e.g. a quick local run); CI runs it.
r2=0
if [ "${RPP_ROS2_TESTS:-1}" != 0 ]; then
  set +e
  RPP_ROS2_PROFILE=debug bash tests/ros2/run.sh 2>&1 | tee "$log/ros2.txt"
  r2=${PIPESTATUS[0]}
  set -e
else
  echo "SKIP: tests/ros2 left out (RPP_ROS2_TESTS=0)" | tee "$log/ros2.txt"
fi
# grep exits 1 when nothing matches (e.g. no "failed" line): never let that end the script.
count() { { grep -Eo "[0-9]+ $1" "$2" || true; } | awk '{s+=$1} END {print s+0}'; }
last() { { grep -Eo "[0-9]+ $1" "$2" || true; } | tail -1 | awk '{print $1+0}'; }
rp=$(count passed "$log/cargo.txt")
rf=$(count failed "$log/cargo.txt")
pp=$(last passed "$log/pytest.txt")
pf=$(last failed "$log/pytest.txt")
r2p=$(last passed "$log/ros2.txt")
r2f=$(last failed "$log/ros2.txt")
bp=$(last passed "$log/browser.txt")
bf=$(last failed "$log/browser.txt")
pp=${pp:-0}; pf=${pf:-0}; r2p=${r2p:-0}; r2f=${r2f:-0}; bp=${bp:-0}; bf=${bf:-0}
echo "rust: ${rp} passed, ${rf} failed; python: ${pp} passed, ${pf} failed; browser: ${bp} passed, ${bf} failed; real ROS 2: ${r2p} passed, ${r2f} failed"
echo "total: $((rp + pp + bp + r2p)) passed, $((rf + pf + bf + r2f)) failed"
[ "$py" -eq 0 ] && [ "$rf" -eq 0 ] && [ "$br" -eq 0 ] && [ "$r2" -eq 0 ]
