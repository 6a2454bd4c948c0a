//! Validation of incoming messages against the arm (pure): setpoints
//! (`trajectory_msgs/JointTrajectory`) and joint states. Joints are matched by name,
//! never by position. Every refusal says what is wrong.

use nalgebra::Vector3;

use super::msgs::{JointState, JointTrajectory};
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
    let n = msg.joint_names.len();
    let mut knots = Vec::with_capacity(msg.points.len());
    for (p, pt) in msg.points.iter().enumerate() {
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
        let t = pt.time_from_start.sec as f64 + pt.time_from_start.nanosec as f64 * 1e-9;
        if pt.time_from_start.sec < 0 || pt.time_from_start.nanosec >= 1_000_000_000 {
            return Err(format!(
                "setpoint point {p}: time_from_start ({}, {}) is not a valid non-negative duration",
                pt.time_from_start.sec, pt.time_from_start.nanosec
            ));
        }
        let mut position = Vector3::repeat(f64::NAN);
        let mut velocity = Vector3::repeat(f64::NAN);
        for (k, &i) in idx.iter().enumerate() {
            let q = pt.positions[k];
            if !q.is_finite() {
                return Err(format!(
                    "setpoint point {p}: position of `{}` = {q} is not finite",
                    msg.joint_names[k]
                ));
            }
            if q < limits.position_min[i] || q > limits.position_max[i] {
                return Err(format!(
                    "setpoint point {p}: `{}` = {q} is outside its limits [{}, {}]",
                    msg.joint_names[k], limits.position_min[i], limits.position_max[i]
                ));
            }
            position[i] = q;
            if let Some(v) = pt.velocities.get(k) {
                if !v.is_finite() {
                    return Err(format!(
                        "setpoint point {p}: velocity of `{}` = {v} is not finite",
                        msg.joint_names[k]
                    ));
                }
                if v.abs() > limits.velocity_max[i] {
                    return Err(format!(
                        "setpoint point {p}: velocity of `{}` = {v} exceeds its limit {}",
                        msg.joint_names[k], limits.velocity_max[i]
                    ));
                }
                velocity[i] = *v;
            }
            if let Some(a) = pt.accelerations.get(k) {
                if !a.is_finite() {
                    return Err(format!(
                        "setpoint point {p}: acceleration of `{}` = {a} is not finite",
                        msg.joint_names[k]
                    ));
                }
            }
        }
        knots.push(Knot {
            time_s: t,
            position,
            velocity,
        });
    }
    Trajectory::from_points(&knots)
        .map(Some)
        .map_err(|e| format!("setpoint: {e}"))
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
