//! The ROS 2 edge without a bus, in one test binary: ROS arguments, messages and type
//! hashes, the nodes' parameter schemas and stores, their inputs and modes. One module per
//! area, `cargo test --test ros <module>::`. (The tests over real DDS are `tests/bus/`.)

#[path = "../common/mod.rs"]
mod common;

mod args;
mod msgs;
mod node_inputs;
mod node_modes;
mod param_schema;
mod type_hashes;
