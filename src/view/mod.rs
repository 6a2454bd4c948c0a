//! `rpp_view`: a Foxglove WebSocket server that relays the project's topics live, as
//! `foxglove_bridge` does, and serves `robot_description` and `/tf` (computed from
//! `joint_states` by the model's own kinematics), for the `rpp_view` binary
//! (`src/bin/rpp_view.rs`).
//!
//! * [`tf`]: the link transforms of a joint state, the setpoint frame, CDR helpers — pure.
//! * [`relay`]: the DDS readers (the recorder's raw readers) and the WebSocket server
//!   (the official Foxglove SDK, crate `foxglove`).
//! * [`rate`]: the per-stream rate bound (`--max-rate`, `/tf`) — pure.
//! * [`cli`]: the command line.

pub mod cli;
pub mod rate;
pub mod relay;
pub mod tf;
