//! The URDF is generated from the parameters; the shipped file is that output, and a
//! URDF read back independently gives the same kinematics and dynamics.

use crate::common::{floats, physical};
use nalgebra::{Matrix3, Matrix4, Rotation3, Translation3, Vector3};
use rpp_control::model::kinematics::forward;
use rpp_control::model::urdf::to_urdf;

const SHIPPED: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/launch_scripts/config/rpp_arm.urdf"
));

#[test]
fn shipped_urdf_is_in_sync_with_the_physical_preset() {
    let p = physical();
    assert_eq!(
        to_urdf(&p),
        SHIPPED,
        "launch_scripts/config/rpp_arm.urdf is stale: regenerate with `cargo run --bin rpp_model -- urdf --params physical > launch_scripts/config/rpp_arm.urdf`"
    );
}

struct UJoint {
    kind: String,
    xyz: Vector3<f64>,
    rpy: Vector3<f64>,
    axis: Vector3<f64>,
}

fn origin(node: roxmltree::Node) -> (Vector3<f64>, Vector3<f64>) {
    let o = node.children().find(|c| c.has_tag_name("origin")).unwrap();
    let xyz = floats(o.attribute("xyz").unwrap_or("0 0 0"));
    let rpy = floats(o.attribute("rpy").unwrap_or("0 0 0"));
    (
        Vector3::new(xyz[0], xyz[1], xyz[2]),
        Vector3::new(rpy[0], rpy[1], rpy[2]),
    )
}

fn tf(xyz: Vector3<f64>, rpy: Vector3<f64>) -> Matrix4<f64> {
    let r = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
    Translation3::from(xyz).to_homogeneous() * r.to_homogeneous()
}

#[test]
fn urdf_read_back_gives_the_same_fk_and_dynamics() {
    let p = physical();
    let text = to_urdf(&p);
    let doc = roxmltree::Document::parse(&text).unwrap();
    let joints: Vec<UJoint> = doc
        .descendants()
        .filter(|n| n.has_tag_name("joint"))
        .map(|j| {
            let (xyz, rpy) = origin(j);
            let axis = j
                .children()
                .find(|c| c.has_tag_name("axis"))
                .map(|a| floats(a.attribute("xyz").unwrap()))
                .unwrap_or(vec![0.0, 0.0, 0.0]);
            UJoint {
                kind: j.attribute("type").unwrap().into(),
                xyz,
                rpy,
                axis: Vector3::new(axis[0], axis[1], axis[2]),
            }
        })
        .collect();
    assert_eq!(joints.len(), 4);
    let names: Vec<&str> = doc
        .descendants()
        .filter(|n| n.has_tag_name("joint"))
        .map(|j| j.attribute("name").unwrap())
        .collect();
    assert_eq!(&names[..3], &["theta1", "d2", "d3"]);
    for q in [
        Vector3::new(0.0, 0.0, 0.5),
        Vector3::new(0.7, 0.3, 0.9),
        Vector3::new(-2.0, 0.8, 0.3),
    ] {
        let mut t = Matrix4::identity();
        let mut qi = 0;
        for j in &joints {
            t *= tf(j.xyz, j.rpy);
            match j.kind.as_str() {
                "revolute" => {
                    t *= Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(j.axis), q[qi]).to_homogeneous();
                    qi += 1;
                }
                "prismatic" => {
                    t *= Translation3::from(j.axis * q[qi]).to_homogeneous();
                    qi += 1;
                }
                _ => {}
            }
        }
        let fk = forward(p.base_height_m, &q);
        assert!((t - fk).abs().max() < 1e-12, "URDF chain {t} != DH {fk} at {q}");
    }
    // masses and inertias read back give the physical lumped coefficients
    let links: Vec<(f64, Vector3<f64>, Matrix3<f64>)> = doc
        .descendants()
        .filter(|n| n.has_tag_name("inertial"))
        .map(|i| {
            let (xyz, _) = origin(i);
            let m: f64 = i
                .children()
                .find(|c| c.has_tag_name("mass"))
                .unwrap()
                .attribute("value")
                .unwrap()
                .parse()
                .unwrap();
            let it = i.children().find(|c| c.has_tag_name("inertia")).unwrap();
            let g = |k: &str| -> f64 { it.attribute(k).unwrap().parse().unwrap() };
            (
                m,
                xyz,
                Matrix3::new(
                    g("ixx"),
                    g("ixy"),
                    g("ixz"),
                    g("ixy"),
                    g("iyy"),
                    g("iyz"),
                    g("ixz"),
                    g("iyz"),
                    g("izz"),
                ),
            )
        })
        .collect();
    assert_eq!(links.len(), 3);
    let d = p.dynamics();
    assert!((links.iter().map(|l| l.2[(2, 2)]).sum::<f64>() - d.j0).abs() < 1e-15);
    assert_eq!(links[2].0, d.mu);
    assert_eq!(links[1].0 + links[2].0, d.m_lift);
    assert_eq!(links[2].1[1], d.c3);
}
