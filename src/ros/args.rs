//! ROS 2 command-line arguments (in progress).
