#!/usr/bin/env bash
# RUSTC_WORKSPACE_WRAPPER of tests/run_all.sh: cargo compiles this workspace's own crates
# through clippy-driver (rustc plus Clippy's lints; deps stay on plain rustc), with
# warnings as errors, so one test build both lints every target (what `cargo clippy
# --workspace --all-targets -- -D warnings` checks) and produces what the tests run: a
# separate `cargo clippy` would compile every dependency a second time in check mode (8 of
# the suite's 36 minutes on this 2-core machine). Cargo calls it as `WRAPPER rustc ARGS...`;
# info queries (`rustc -vV`, `--print ...`) pass through unchanged.
for a in "$@"; do
  if [ "$a" = "--crate-name" ]; then exec clippy-driver "$@" -D warnings; fi
done
exec clippy-driver "$@"
