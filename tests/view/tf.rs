//! `rpp_view`'s `/tf`: one transform per non-root link of the URDF, each equal to what the
//! URDF's own joint (origin, axis, type) gives for the joint state, and their chain equal
//! to the model's forward kinematics to 1e-12.

use crate::common::{floats, physical};
use nalgebra::{Matrix4, Rotation3, Translation3, Vector3};
use proptest::prelude::*;
use rpp_control::model::kinematics::forward;
use rpp_control::model::urdf::to_urdf;
use rpp_control::model::ModelParams;
use rpp_control::ros::msgs::{JointState, StringMsg, TfMessage, Time};
use rpp_control::view::tf::{
    compose, decode_cdr, encode_cdr, joint_positions, link_transforms, setpoint_transform, to_matrix, BASE_FRAME,
    LINK_FRAMES, SETPOINT_FRAME,
};

/// (parent, child, joint type, joint name, origin matrix, axis) of one URDF joint.
type UrdfJoint = (String, String, String, String, Matrix4<f64>, Vector3<f64>);

/// Every joint of a URDF.
fn urdf_joints(text: &str) -> Vec<UrdfJoint> {
    let doc = roxmltree::Document::parse(text).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name("joint"))
        .map(|j| {
            let child_attr = |tag: &str, attr: &str| {
                j.children()
                    .find(|c| c.has_tag_name(tag))
                    .and_then(|c| c.attribute(attr))
                    .map(|s| s.to_string())
            };
            let xyz = floats(&child_attr("origin", "xyz").unwrap_or("0 0 0".into()));
            let rpy = floats(&child_attr("origin", "rpy").unwrap_or("0 0 0".into()));
            let axis = floats(&child_attr("axis", "xyz").unwrap_or("1 0 0".into()));
            let origin = Translation3::new(xyz[0], xyz[1], xyz[2]).to_homogeneous()
                * Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).to_homogeneous();
            (
                child_attr("parent", "link").unwrap(),
                child_attr("child", "link").unwrap(),
                j.attribute("type").unwrap().to_string(),
                j.attribute("name").unwrap().to_string(),
                origin,
                Vector3::new(axis[0], axis[1], axis[2]),
            )
        })
        .collect()
}

fn check_against_urdf(p: &ModelParams, q: Vector3<f64>) {
    let names = p.joint_names();
    let tfs = link_transforms(p.base_height_m, &q, Time::new(1, 2));
    let joints = urdf_joints(&to_urdf(p));
    assert_eq!(tfs.len(), joints.len(), "one transform per non-root link");
    let links: Vec<(String, String)> = LINK_FRAMES
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    for (parent, child, kind, jname, origin, axis) in &joints {
        let t = tfs
            .iter()
            .find(|t| t.child_frame_id == *child)
            .expect("a transform per link");
        assert_eq!(t.header.frame_id, *parent);
        assert_eq!(t.header.stamp, Time::new(1, 2));
        assert!(links.contains(&(parent.clone(), child.clone())));
        let v = names.iter().position(|n| n == jname).map(|i| q[i]);
        let motion = match (kind.as_str(), v) {
            ("revolute", Some(v)) => {
                Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(*axis), v).to_homogeneous()
            }
            ("prismatic", Some(v)) => Translation3::from(axis * v).to_homogeneous(),
            ("fixed", None) => Matrix4::identity(),
            other => panic!("unexpected joint {jname}: {other:?}"),
        };
        let want = origin * motion;
        let got = to_matrix(&t.transform);
        assert!((got - want).abs().max() < 1e-12, "{child}: {got} vs URDF {want}");
    }
    let chain = compose(&tfs, BASE_FRAME, "tool0").unwrap();
    let fk = forward(p.base_height_m, &q);
    assert!((chain - fk).abs().max() < 1e-12, "chain {chain} vs FK {fk}");
    // the setpoint frame is the FK pose of the reference
    let sp = setpoint_transform(p.base_height_m, &q, Time::default());
    assert_eq!(sp.header.frame_id, BASE_FRAME);
    assert_eq!(sp.child_frame_id, SETPOINT_FRAME);
    assert!((to_matrix(&sp.transform) - fk).abs().max() < 1e-12);
}

#[test]
fn tf_equals_urdf_joints_and_forward_kinematics() {
    for preset in ["physical", "paper"] {
        let p = ModelParams::preset(preset).unwrap();
        for q in [
            Vector3::new(0.0, 0.0, 0.25),
            Vector3::new(30f64.to_radians(), 0.1, 0.5),
            Vector3::new(-3.0, 1.0, 1.2),
            Vector3::new(std::f64::consts::PI, 0.5, 0.8),
        ] {
            check_against_urdf(&p, q);
        }
    }
}

proptest! {
    #[test]
    fn tf_equals_fk_anywhere(t in -3.2f64..3.2, d2 in -0.5f64..1.5, d3 in 0.0f64..2.0) {
        check_against_urdf(&physical(), Vector3::new(t, d2, d3));
    }
}

#[test]
fn tf_message_survives_cdr_and_joint_state_by_name() {
    let p = physical();
    let js = JointState {
        name: p.joint_names().to_vec(),
        position: vec![0.3, 0.2, 0.9],
        velocity: vec![0.0; 3],
        effort: vec![0.0; 3],
        ..Default::default()
    };
    let raw = encode_cdr(&js).unwrap();
    let back: JointState = decode_cdr(&raw).unwrap();
    let q = joint_positions(&back, &p.joint_names()).unwrap();
    let msg = TfMessage {
        transforms: link_transforms(p.base_height_m, &q, js.header.stamp),
    };
    let raw = encode_cdr(&msg).unwrap();
    let back: TfMessage = decode_cdr(&raw).unwrap();
    assert_eq!(back, msg);
    let s = StringMsg { data: to_urdf(&p) };
    assert_eq!(decode_cdr::<StringMsg>(&encode_cdr(&s).unwrap()).unwrap(), s);
}
