//! Validation of incoming messages against the arm (pure): setpoints
//! (`trajectory_msgs/JointTrajectory`) and joint states. Joints are matched by name,
//! never by position. Every refusal says what is wrong.

use nalgebra::Vector3;

use super::msgs::{Duration, JointState, JointTrajectory, JointTrajectoryPoint};
use crate::control::trajectory::{Knot, Trajectory, MAX_POINTS};
use crate::model::Limits;

/// At most a few names for a message (a hostile message may carry 100 000).
pub fn name_list(names: &[String]) -> String {
    const SHOW: usize = 8;
    let mut s: String = names
        .iter()
        .take(SHOW)
        .map(|n| truncate(n, 40))
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > SHOW {
        s.push_str(&format!(", … ({} more)", names.len() - SHOW));
    }
    s
}

/// `s` cut to at most `max` characters (with an ellipsis).
pub fn truncate(s: &str, max: usize) -> String {
    if s.chars().count() <= max {
        s.to_string()
    } else {
        let mut t: String = s.chars().take(max).collect();
        t.push('…');
        t
    }
}

/// Map message joint names to model indices; errors name the unknown or duplicate joint.
fn index_map(names: &[String], joints: &[String; 3], what: &str) -> Result<Vec<usize>, String> {
    let mut out = Vec::with_capacity(names.len());
    for (k, n) in names.iter().enumerate() {
        let Some(i) = joints.iter().position(|j| j == n) else {
            return Err(format!(
                "{what}: unknown joint `{}` (known: {})",
                truncate(n, 40),
                joints.join(", ")
            ));
        };
        if names[..k].contains(n) {
            return Err(format!("{what}: joint `{n}` named twice"));
        }
        out.push(i);
    }
    Ok(out)
}

/// A validated setpoint: an empty point list means "stop and hold the current position".
pub fn trajectory_from_msg(
    msg: &JointTrajectory,
    joints: &[String; 3],
    limits: &Limits,
) -> Result<Option<Trajectory>, String> {
    if msg.joint_names.is_empty() {
        return Err("setpoint: joint_names is empty".into());
    }
    let idx = index_map(&msg.joint_names, joints, "setpoint")?;
    if msg.points.is_empty() {
        return Ok(None);
    }
    if msg.points.len() > MAX_POINTS {
        return Err(format!(
            "setpoint: {} points, at most {MAX_POINTS} are accepted",
            msg.points.len()
        ));
    }
    let mut knots = Vec::with_capacity(msg.points.len());
    for (p, pt) in msg.points.iter().enumerate() {
        knots.push(knot_from_point(p, pt, &msg.joint_names, &idx, limits)?);
    }
    Trajectory::from_points(&knots)
        .map(Some)
        .map_err(|e| format!("setpoint: {e}"))
}

/// Point `p` of a setpoint as a knot in model order (`idx[k]`: the model joint of
/// `names[k]`); joints the message does not name stay NaN.
fn knot_from_point(
    p: usize,
    pt: &JointTrajectoryPoint,
    names: &[String],
    idx: &[usize],
    limits: &Limits,
) -> Result<Knot, String> {
    check_point_lengths(p, pt, names.len())?;
    let time_s = time_from_start_s(p, &pt.time_from_start)?;
    let mut position = Vector3::repeat(f64::NAN);
    let mut velocity = Vector3::repeat(f64::NAN);
    let mut acceleration = Vector3::repeat(f64::NAN);
    for (k, &i) in idx.iter().enumerate() {
        let name = &names[k];
        position[i] = checked_position(p, name, pt.positions[k], limits.position_min[i], limits.position_max[i])?;
        if let Some(&v) = pt.velocities.get(k) {
            velocity[i] = checked_velocity(p, name, v, limits.velocity_max[i])?;
        }
        if let Some(&a) = pt.accelerations.get(k) {
            check_acceleration(p, name, a)?;
            acceleration[i] = a;
        }
    }
    Ok(Knot {
        time_s,
        position,
        velocity,
        acceleration,
    })
}

/// Point `p` has one position per joint name (`n`) and none or one velocity,
/// acceleration and effort per joint name.
fn check_point_lengths(p: usize, pt: &JointTrajectoryPoint, n: usize) -> Result<(), String> {
    if pt.positions.len() != n {
        return Err(format!(
            "setpoint point {p}: positions has {} values for {n} joint_names",
            pt.positions.len()
        ));
    }
    if !pt.velocities.is_empty() && pt.velocities.len() != n {
        return Err(format!(
            "setpoint point {p}: velocities has {} values for {n} joint_names (give none or one per joint)",
            pt.velocities.len()
        ));
    }
    if !pt.accelerations.is_empty() && pt.accelerations.len() != n {
        return Err(format!(
            "setpoint point {p}: accelerations has {} values for {n} joint_names",
            pt.accelerations.len()
        ));
    }
    if !pt.effort.is_empty() && pt.effort.len() != n {
        return Err(format!(
            "setpoint point {p}: effort has {} values for {n} joint_names",
            pt.effort.len()
        ));
    }
    Ok(())
}

/// Point `p`'s `time_from_start` in s; it must be a valid non-negative duration.
fn time_from_start_s(p: usize, d: &Duration) -> Result<f64, String> {
    if d.sec < 0 || d.nanosec >= 1_000_000_000 {
        return Err(format!(
            "setpoint point {p}: time_from_start ({}, {}) is not a valid non-negative duration",
            d.sec, d.nanosec
        ));
    }
    Ok(d.sec as f64 + d.nanosec as f64 * 1e-9)
}

/// The position `q` of joint `name` in point `p` (m or rad): finite and within [min, max].
fn checked_position(p: usize, name: &str, q: f64, min: f64, max: f64) -> Result<f64, String> {
    if !q.is_finite() {
        return Err(format!("setpoint point {p}: position of `{name}` = {q} is not finite"));
    }
    if q < min || q > max {
        return Err(format!(
            "setpoint point {p}: `{name}` = {q} is outside its limits [{min}, {max}]"
        ));
    }
    Ok(q)
}

/// The velocity `v` of joint `name` in point `p` (m/s or rad/s): finite and |v| ≤ `max`.
fn checked_velocity(p: usize, name: &str, v: f64, max: f64) -> Result<f64, String> {
    if !v.is_finite() {
        return Err(format!("setpoint point {p}: velocity of `{name}` = {v} is not finite"));
    }
    if v.abs() > max {
        return Err(format!(
            "setpoint point {p}: velocity of `{name}` = {v} exceeds its limit {max}"
        ));
    }
    Ok(v)
}

/// The acceleration `a` of joint `name` in point `p` is finite (it is not used otherwise).
fn check_acceleration(p: usize, name: &str, a: f64) -> Result<(), String> {
    if !a.is_finite() {
        return Err(format!(
            "setpoint point {p}: acceleration of `{name}` = {a} is not finite"
        ));
    }
    Ok(())
}

/// A validated joint state (model order).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateSample {
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    /// header.stamp in ns (plant time).
    pub stamp_ns: i64,
    /// Local monotonic receive time, ns.
    pub recv_ns: i64,
}

/// Validate a `sensor_msgs/JointState` carrying at least our three joints (extra joints
/// are ignored); velocities are required.
pub fn state_from_msg(msg: &JointState, joints: &[String; 3], recv_ns: i64) -> Result<StateSample, String> {
    let n = msg.name.len();
    if msg.position.len() != n {
        return Err(format!(
            "joint_states: position has {} values for {n} names",
            msg.position.len()
        ));
    }
    if msg.velocity.len() != n {
        return Err(format!(
            "joint_states: velocity has {} values for {n} names (the controller needs velocities)",
            msg.velocity.len()
        ));
    }
    let mut position = Vector3::zeros();
    let mut velocity = Vector3::zeros();
    for (i, j) in joints.iter().enumerate() {
        let matches: Vec<usize> = msg
            .name
            .iter()
            .enumerate()
            .filter(|(_, n)| *n == j)
            .map(|(k, _)| k)
            .collect();
        match matches.as_slice() {
            [k] => {
                let (q, v) = (msg.position[*k], msg.velocity[*k]);
                if !q.is_finite() || !v.is_finite() {
                    return Err(format!(
                        "joint_states: `{j}` has non-finite position {q} or velocity {v}"
                    ));
                }
                position[i] = q;
                velocity[i] = v;
            }
            [] => {
                return Err(format!(
                    "joint_states: joint `{j}` missing (got: {})",
                    name_list(&msg.name)
                ))
            }
            _ => return Err(format!("joint_states: joint `{j}` named more than once")),
        }
    }
    let st = &msg.header.stamp;
    if st.nanosec >= 1_000_000_000 {
        return Err(format!(
            "joint_states: header.stamp.nanosec = {} is out of range",
            st.nanosec
        ));
    }
    Ok(StateSample {
        position,
        velocity,
        stamp_ns: st.sec as i64 * 1_000_000_000 + st.nanosec as i64,
        recv_ns,
    })
}

/// An action goal's trajectory (`FollowJointTrajectory`), validated as joint_trajectory_controller's
/// `validate_trajectory_msg` (Jazzy) with the setpoint rules above ([`trajectory_from_msg`]:
/// names, sizes, finite values, limits, at most `MAX_POINTS` (256) points, strictly increasing times), plus:
/// at least one point, at rest at the last point, and — with a nonzero header stamp — not
/// already ended. Partial joint sets are accepted (the others hold).
/// The goal's trajectory, validated, or why it is rejected. `now_ns` is the controller's
/// clock (ROS time: wall or simulated) for the header stamp rule: a trajectory with a
/// nonzero stamp whose last point lies before `now_ns` has already ended.
pub fn goal_trajectory_from_msg(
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
