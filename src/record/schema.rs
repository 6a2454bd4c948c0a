//! The `ros2msg` schema text rosbag2 stores per type, as ROS 2 Jazzy writes it.
//!
//! Same construction as [`crate::ros::msgs::ros2msg_full_text`] (rosbag2's
//! `LocalMessageDefinitionSource::get_full_text`: the type's `.msg` text, then each
//! dependency not yet written — depth first, each level sorted — after a newline, 80 `=`,
//! `MSG: pkg/Name`), but with the exact Jazzy text of `builtin_interfaces/Time` and
//! `builtin_interfaces/Duration`. The copies vendored under `msgs/ros2_std/` carry the
//! newer (rolling) comments ("…, to be added to the seconds component. / e.g. / The time
//! -1.7 seconds is represented as …"); a bag recorded by the real Jazzy rosbag2 0.26.5
//! (`shared/fixtures/rosbag2-jazzy-mcap`) has the shorter comments below. Comments do not
//! change the type hash, only the schema bytes. `tests/record/fixture.rs` checks every
//! schema of that fixture byte for byte against [`ros2msg_schema`].

use std::collections::HashSet;

use crate::ros::msgs::{find_message, msg_dependencies, MessageInfo, UnknownMessageType};

/// `builtin_interfaces/msg/Time.msg` as ROS 2 Jazzy ships it (rcl_interfaces 2.0.x).
pub const JAZZY_TIME_MSG: &str = "# This message communicates ROS Time defined here:
# https://design.ros2.org/articles/clock_and_time.html

# The seconds component, valid over all int32 values.
int32 sec

# The nanoseconds component, valid in the range [0, 1e9).
uint32 nanosec
";

/// `builtin_interfaces/msg/Duration.msg` as ROS 2 Jazzy ships it.
pub const JAZZY_DURATION_MSG: &str = "# Duration defines a period between two time points.
# Messages of this datatype are of ROS Time following this design:
# https://design.ros2.org/articles/clock_and_time.html

# Seconds component, range is valid over any possible int32 value.
int32 sec

# Nanoseconds component in the range of [0, 1e9).
uint32 nanosec
";

/// The `.msg` text rosbag2 on Jazzy would find for `info`.
pub fn jazzy_definition(info: &MessageInfo) -> &'static str {
    match (info.package, info.name) {
        ("builtin_interfaces", "Time") => JAZZY_TIME_MSG,
        ("builtin_interfaces", "Duration") => JAZZY_DURATION_MSG,
        _ => info.definition,
    }
}

/// The full `ros2msg` schema text for `ros_type` (`pkg/msg/Name` or `pkg/Name`).
pub fn ros2msg_schema(ros_type: &str) -> Result<String, UnknownMessageType> {
    let root = find_message(ros_type).ok_or_else(|| UnknownMessageType(ros_type.to_string()))?;
    let mut seen = HashSet::new();
    let mut out = String::new();
    append(root, &mut seen, &mut out, 32)?;
    Ok(out)
}

fn append(
    info: &MessageInfo,
    seen: &mut HashSet<String>,
    out: &mut String,
    depth: u32,
) -> Result<(), UnknownMessageType> {
    if depth == 0 {
        return Err(UnknownMessageType(format!(
            "{} (recursion too deep)",
            info.short_type()
        )));
    }
    let text = jazzy_definition(info);
    out.push_str(text);
    for dep in msg_dependencies(text, info.package) {
        if seen.insert(dep.clone()) {
            let dep_info = find_message(&dep).ok_or_else(|| UnknownMessageType(dep.clone()))?;
            out.push('\n');
            out.push_str(&"=".repeat(80));
            out.push_str("\nMSG: ");
            out.push_str(&dep);
            out.push('\n');
            append(dep_info, seen, out, depth - 1)?;
        }
    }
    Ok(())
}
