//! The ROS 2 edge: messages, ROS argument parsing.

pub mod args;
pub mod msgs;
