//! The command-line tools end to end, in one test binary: `rpp_tune` (tune, evaluate and
//! its scenario flags, `--controllers`, compare) and `rpp_model`, each run as a child
//! process (`CARGO_BIN_EXE_*`). `cargo test --test cli <module>::`.

#[path = "../common/mod.rs"]
mod common;

mod identify;
mod modes;
mod tune;
