//! The rules of `rpp_controller`'s `~/follow_joint_trajectory` action
//! (`control_msgs/action/FollowJointTrajectory`), as ros2_controllers'
//! joint_trajectory_controller (JTC, Jazzy) applies them — pure code, time passed in:
//!
//! - [`tolerance`]: the default tolerances (parameters `constraints.*`), a goal's overrides
//!   (`> 0` overrides, `0` keeps the default, `-1` removes the check, another negative value
//!   or an unknown joint makes the whole goal fall back to the defaults, as JTC's
//!   `get_segment_tolerances`), and the judging of the executing goal each cycle
//!   ([`tolerance::GoalJudge`], run by the loop: path tolerance while the trajectory runs,
//!   goal tolerance and `goal_time` after its last point);
//! - [`goals`]: the goals of the server: their statuses, results (kept
//!   [`goals::RESULT_RETENTION_NS`]), preemption, and cancel requests answered as rcl_action
//!   does (`ERROR_NONE`, `ERROR_UNKNOWN_GOAL_ID`, `ERROR_GOAL_TERMINATED`).
//!
//! Which goals are rejected is the setpoint validation's
//! (`crate::ros::setpoint::goal_trajectory_from_msg`); this module knows no message type.

pub mod goals;
pub mod tolerance;

/// `control_msgs/action/FollowJointTrajectory_Result` error codes.
pub mod error_code {
    pub const SUCCESSFUL: i32 = 0;
    pub const INVALID_GOAL: i32 = -1;
    pub const INVALID_JOINTS: i32 = -2;
    pub const OLD_HEADER_TIMESTAMP: i32 = -3;
    pub const PATH_TOLERANCE_VIOLATED: i32 = -4;
    pub const GOAL_TOLERANCE_VIOLATED: i32 = -5;
}

/// JTC's result texts (Jazzy, ros2_controllers ≥ 4.41).
pub mod text {
    pub const SUCCEEDED: &str = "Goal successfully reached!";
    pub const PATH_VIOLATED: &str = "Aborted due to path tolerance violation";
    pub const PREEMPTED: &str = "Current goal preempted by new incoming action.";
    pub const DEACTIVATED: &str = "Current goal cancelled during deactivate transition.";

    /// `"Aborted due to goal_time_tolerance exceeding by <s> seconds"`, the seconds as C++'s
    /// `std::to_string(double)` writes them (6 decimals).
    pub fn goal_time_violated(late_s: f64) -> String {
        format!("Aborted due to goal_time_tolerance exceeding by {late_s:.6} seconds")
    }
}
