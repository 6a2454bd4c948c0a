//! `rpp_record`: record ROS 2 topics to a rosbag2 directory (MCAP), as `ros2 bag record`.
//! Usage: rpp_record [TOPIC...] [-a] [-o DIR] [-b BYTES] [-d S] [--duration S] [--reindex DIR]
//!        [--ros-args -r __ns:=/arm -r __node:=NAME]

fn main() {
    std::process::exit(rpp_control::record::cli::main());
}
