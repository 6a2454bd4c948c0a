//! Which `FollowJointTrajectory` goals are rejected (`accepted = false`, the arm does not
//! move), as joint_trajectory_controller's `validate_trajectory_msg` (Jazzy) with this
//! controller's own setpoint rules ([`crate::ros::setpoint::trajectory_from_msg`]: names,
//! sizes, finite values, joint and velocity limits, at most 32 points, strictly increasing
//! `time_from_start`). Partial joint sets are accepted: the joints not named hold, as on the
//! `joint_trajectory` topic. Pure.

use crate::control::trajectory::Trajectory;
use crate::model::Limits;
use crate::ros::msgs::JointTrajectory;
use crate::ros::setpoint::trajectory_from_msg;

/// The goal's trajectory, validated, or why it is rejected. `now_ns` is the controller's
/// clock (ROS time: wall or simulated) for the header stamp rule: a trajectory with a
/// nonzero stamp whose last point lies before `now_ns` has already ended.
pub fn goal_trajectory(
    msg: &JointTrajectory,
    joints: &[String; 3],
    limits: &Limits,
    now_ns: i64,
) -> Result<Trajectory, String> {
    if msg.joint_names.is_empty() {
        return Err("goal: empty joint_names".into());
    }
    let Some(last) = msg.points.last() else {
        return Err("goal: the trajectory has no points".into());
    };
    let trajectory = trajectory_from_msg(msg, joints, limits)
        .map_err(|e| e.replacen("setpoint", "goal", 1))?
        .ok_or("goal: the trajectory has no points")?;
    if let Some((k, v)) = last.velocities.iter().enumerate().find(|(_, v)| **v != 0.0) {
        return Err(format!(
            "goal: velocity of `{}` = {v} at the last point: a trajectory must end at rest",
            msg.joint_names[k]
        ));
    }
    let stamp_ns = msg.header.stamp.sec as i64 * 1_000_000_000 + msg.header.stamp.nanosec as i64;
    if stamp_ns != 0 {
        let end_ns = stamp_ns + last.time_from_start.sec as i64 * 1_000_000_000 + last.time_from_start.nanosec as i64;
        if end_ns < now_ns {
            return Err(format!(
                "goal: the trajectory ended {:.3} s ago (header stamp + last time_from_start)",
                (now_ns - end_ns) as f64 * 1e-9
            ));
        }
    }
    Ok(trajectory)
}
