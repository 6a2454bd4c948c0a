//! Real DDS on loopback, in one test binary: the nodes' parameter services against a
//! Python Cyclone DDS client and a `ros2-client` one, and the RustDDS patches (wake-ups,
//! receive coalescing, USER_DATA type hashes). One module per area, `cargo test --test bus
//! <module>::`.
//!
//! These tests share one process, hence RustDDS's process-wide state: each holds
//! `common::dds_shared()` while it has participants, or `common::dds_exclusive()` when it
//! changes a process-wide setting (receive coalescing) or needs the bus to itself.

#[path = "../common/mod.rs"]
mod common;

mod dds_patches;
mod dds_user_data;
mod param_services;
