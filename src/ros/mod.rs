//! The ROS 2 edge: messages, ROS argument parsing.

pub mod action_server;
pub mod args;
pub mod bus;
pub mod lifecycle;
pub mod lifecycle_services;
pub mod msgs;
pub mod node_params;
pub mod param_services;
pub mod param_store;
pub mod security;
pub mod services;
pub mod setpoint;
pub mod type_hashes;
pub mod typehash;
