//! `/tf` from a joint state through the model's kinematics, and the CDR of what the view
//! serves itself (`/tf`, `robot_description`) — pure, no I/O.
//!
//! One transform per non-root link of the URDF ([`crate::model::urdf::to_urdf`]), parent
//! to child, as `robot_state_publisher` computes them from the URDF's joints:
//!
//! | parent | child | joint | translation | rotation |
//! |---|---|---|---|---|
//! | `base_link` | `link1` | θ1 (revolute, z) | (0, 0, d1) | Rot_z(θ1) |
//! | `link1` | `link2` | d2 (prismatic, z) | (0, 0, d2) | identity |
//! | `link2` | `link3` | d3 (prismatic, y) | (0, d3, 0) | identity |
//! | `link3` | `tool0` | fixed | 0 | Rot_x(−π/2) |
//!
//! Their product is [`crate::model::kinematics::forward`] (a test checks it to 1e-12).
//! The fixed `tool0` transform goes on `/tf` with the others (not `/tf_static`), so one
//! topic carries the whole tree. [`setpoint_transform`] gives the tool pose of a reference
//! position as frame [`SETPOINT_FRAME`] in `base_link`, so the 3D panel shows where the arm
//! is going beside where it is.

use nalgebra::{Matrix4, UnitQuaternion, Vector3 as NVector3};

use crate::model::kinematics;
use crate::ros::msgs::{Header, JointState, Quaternion, Time, Transform, TransformStamped, Vector3};

/// The URDF's root frame.
pub const BASE_FRAME: &str = "base_link";
/// The frame of the controller's reference (tool pose at the setpoint position).
pub const SETPOINT_FRAME: &str = "tool0_setpoint";
/// `(parent, child)` of the transforms [`link_transforms`] returns, in that order.
pub const LINK_FRAMES: [(&str, &str); 4] = [
    ("base_link", "link1"),
    ("link1", "link2"),
    ("link2", "link3"),
    ("link3", "tool0"),
];

/// The arm's joint positions from a joint state: by name when the message names the
/// model's joints, else positionally when it has exactly three positions and no names.
/// `None` when a joint is missing or a value is not finite.
pub fn joint_positions(js: &JointState, joint_names: &[String; 3]) -> Option<NVector3<f64>> {
    let mut q = NVector3::zeros();
    if js.name.is_empty() {
        if js.position.len() != 3 {
            return None;
        }
        q.copy_from_slice(&js.position);
    } else {
        if js.name.len() != js.position.len() {
            return None;
        }
        for (i, want) in joint_names.iter().enumerate() {
            let k = js.name.iter().position(|n| n == want)?;
            q[i] = js.position[k];
        }
    }
    q.iter().all(|v| v.is_finite()).then_some(q)
}

fn quat(x: f64, y: f64, z: f64, w: f64) -> Quaternion {
    Quaternion { x, y, z, w }
}

fn stamped(stamp: Time, parent: &str, child: &str, t: [f64; 3], r: Quaternion) -> TransformStamped {
    TransformStamped {
        header: Header {
            stamp,
            frame_id: parent.to_string(),
        },
        child_frame_id: child.to_string(),
        transform: Transform {
            translation: Vector3 {
                x: t[0],
                y: t[1],
                z: t[2],
            },
            rotation: r,
        },
    }
}

/// The four link transforms ([`LINK_FRAMES`]) of joint position `q` = (θ1, d2, d3).
pub fn link_transforms(base_height_m: f64, q: &NVector3<f64>, stamp: Time) -> Vec<TransformStamped> {
    let (s, c) = (0.5 * q[0]).sin_cos();
    let h = std::f64::consts::FRAC_1_SQRT_2;
    vec![
        stamped(
            stamp,
            "base_link",
            "link1",
            [0.0, 0.0, base_height_m],
            quat(0.0, 0.0, s, c),
        ),
        stamped(stamp, "link1", "link2", [0.0, 0.0, q[1]], quat(0.0, 0.0, 0.0, 1.0)),
        stamped(stamp, "link2", "link3", [0.0, q[2], 0.0], quat(0.0, 0.0, 0.0, 1.0)),
        stamped(stamp, "link3", "tool0", [0.0, 0.0, 0.0], quat(-h, 0.0, 0.0, h)),
    ]
}

/// The homogeneous matrix of one transform.
pub fn to_matrix(t: &Transform) -> Matrix4<f64> {
    let r = &t.rotation;
    let q = UnitQuaternion::new_normalize(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z));
    let mut m = q.to_homogeneous();
    m[(0, 3)] = t.translation.x;
    m[(1, 3)] = t.translation.y;
    m[(2, 3)] = t.translation.z;
    m
}

/// The pose of `child` in `root`, composing a tree of transforms (`None` if not connected).
pub fn compose(transforms: &[TransformStamped], root: &str, child: &str) -> Option<Matrix4<f64>> {
    let mut m = Matrix4::identity();
    let mut frame = child.to_string();
    for _ in 0..=transforms.len() {
        if frame == root {
            return Some(m);
        }
        let t = transforms.iter().find(|t| t.child_frame_id == frame)?;
        m = to_matrix(&t.transform) * m;
        frame = t.header.frame_id.clone();
    }
    None
}

/// The tool pose of reference position `q_ref` as frame [`SETPOINT_FRAME`] in `base_link`.
pub fn setpoint_transform(base_height_m: f64, q_ref: &NVector3<f64>, stamp: Time) -> TransformStamped {
    let m = kinematics::forward(base_height_m, q_ref);
    let rot = nalgebra::Rotation3::from_matrix_unchecked(m.fixed_view::<3, 3>(0, 0).into_owned());
    let q = UnitQuaternion::from_rotation_matrix(&rot);
    stamped(
        stamp,
        BASE_FRAME,
        SETPOINT_FRAME,
        [m[(0, 3)], m[(1, 3)], m[(2, 3)]],
        quat(q.i, q.j, q.k, q.w),
    )
}

pub use crate::ros::msgs::{decode_cdr, encode_cdr};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_by_name_and_by_order() {
        let names = ["theta1".to_string(), "d2".to_string(), "d3".to_string()];
        let js = JointState {
            name: vec!["d3".into(), "theta1".into(), "d2".into()],
            position: vec![0.7, 0.1, 0.2],
            ..Default::default()
        };
        assert_eq!(joint_positions(&js, &names), Some(NVector3::new(0.1, 0.2, 0.7)));
        let js = JointState {
            position: vec![0.1, 0.2, 0.7],
            ..Default::default()
        };
        assert_eq!(joint_positions(&js, &names), Some(NVector3::new(0.1, 0.2, 0.7)));
        let bad = JointState {
            name: vec!["x".into(), "theta1".into(), "d2".into()],
            position: vec![0.7, 0.1, 0.2],
            ..Default::default()
        };
        assert_eq!(joint_positions(&bad, &names), None);
        let nan = JointState {
            position: vec![f64::NAN, 0.2, 0.7],
            ..Default::default()
        };
        assert_eq!(joint_positions(&nan, &names), None);
    }

    #[test]
    fn cdr_round_trip() {
        let js = JointState {
            name: vec!["a".into()],
            position: vec![1.5],
            ..Default::default()
        };
        let raw = encode_cdr(&js).unwrap();
        assert_eq!(&raw[0..4], &[0, 1, 0, 0]);
        assert_eq!(decode_cdr::<JointState>(&raw).unwrap(), js);
        assert!(decode_cdr::<JointState>(&raw[..2]).is_err());
    }
}
