//! What is looked at, in one test binary: `rpp_view`'s `/tf` and the tuner's PNG figures.
//! `cargo test --test view <module>::`.

#[path = "../common/mod.rs"]
mod common;

mod plot;
mod rate;
mod tf;
