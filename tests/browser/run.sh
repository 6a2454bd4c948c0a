#!/usr/bin/env bash
# The real-browser suite (tests/browser/): the nodes, rpp_view and the Lichtblick web app in
# headless chromium (Playwright for Python) with the shipped layout. Extra arguments go to
# pytest (e.g. -x, -k legend).
#
#   bash tests/browser/run.sh [PYTEST_ARGS...]
#
# Needs: chromium (Debian: apt-get install -y chromium; or $RPP_CHROMIUM), Playwright for Python
# (python3 -m pip install playwright — no browser download, the system chromium is used), the
# Lichtblick web build at ../shared/lichtblick-web/app beside the checkout (or
# $RPP_LICHTBLICK_APP), and the debug nodes (cargo build --workspace --bins). Without chromium,
# Playwright or the web build it prints "SKIP: <reason>" and exits 0; unbuilt nodes are an error.
# Screenshots and timings: out/browser/. Exit status: pytest's.
set -euo pipefail
cd "$(dirname "$0")/../.."
reason=$(python3 - <<'EOF'
import sys
sys.path.insert(0, "tests/browser")
try:
    import lichtblick_util as u
except Exception as e:  # e.g. a broken install
    print(f"tests/browser: cannot import its helpers: {e}")
    raise SystemExit(0)
r = u.missing_reason()
print(r or "")
EOF
)
case "$reason" in
  "") ;;
  "not built:"*) echo "tests/browser: $reason" >&2; exit 1 ;;
  *) echo "SKIP: tests/browser: $reason"; exit 0 ;;
esac
mkdir -p out/browser
start=$(date +%s)
set +e
timeout -k 10 300 python3 -m pytest -q -p no:cacheprovider --durations=5 tests/browser "$@"
rc=$?
set -e
echo "tests/browser: $(( $(date +%s) - start )) s; screenshots in out/browser/ (lichtblick_live.png for docs/figures/)"
[ -f out/browser/timings.json ] && echo "timings: $(tr -d '\n ' < out/browser/timings.json)"
exit $rc
