//! ROS 2 message types (in progress).
