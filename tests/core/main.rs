//! The pure core in one test binary: the model and its parameters and URDF, the
//! controller and its modes in closed loop, gain files, the PSO and the tuning, the shipped
//! gains, the node's loop cycle and the phase lock, and the fuzzing of every parser and
//! input handler. One module per area, `cargo test --test core <module>::`.

#[path = "../common/mod.rs"]
mod common;

mod closed_loop;
mod control;
mod controller_modes;
mod fuzz_inputs;
mod gain_files;
mod house;
mod identify;
mod loop_core;
mod model;
mod params;
mod phase_lock;
mod pso;
mod shipped_modes;
mod tuning;
mod urdf;
