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

/// `(link, [visual geometry element], [collision geometry element], material rgba)` read back.
fn shapes_read_back(text: &str) -> Vec<(String, String, String, Option<String>)> {
    let doc = roxmltree::Document::parse(text).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name("link"))
        .map(|l| {
            let geom = |tag: &str| -> String {
                let e = l
                    .children()
                    .find(|c| c.has_tag_name(tag))
                    .unwrap_or_else(|| panic!("link {:?} has no <{tag}>", l.attribute("name")));
                let o = e.children().find(|c| c.has_tag_name("origin")).unwrap();
                let g = e.children().find(|c| c.has_tag_name("geometry")).unwrap();
                let shape = g.children().find(|c| c.is_element()).unwrap();
                let attrs: Vec<String> = shape
                    .attributes()
                    .map(|a| format!("{}={}", a.name(), a.value()))
                    .collect();
                format!(
                    "{} {} @{}",
                    shape.tag_name().name(),
                    attrs.join(" "),
                    o.attribute("xyz").unwrap()
                )
            };
            let rgba = l
                .children()
                .find(|c| c.has_tag_name("visual"))
                .and_then(|v| v.descendants().find(|c| c.has_tag_name("color")))
                .and_then(|c| c.attribute("rgba"))
                .map(str::to_string);
            (
                l.attribute("name").unwrap().to_string(),
                geom("visual"),
                geom("collision"),
                rgba,
            )
        })
        .collect()
}

#[test]
fn every_link_has_a_visual_and_an_equal_collision_primitive_sized_from_the_geometry() {
    use rpp_control::model::urdf::{ArmShapes, Shape, MATERIALS};
    for p in [physical(), rpp_control::model::ModelParams::load("paper").unwrap()] {
        let parts = shapes_read_back(&to_urdf(&p));
        let names: Vec<&str> = parts.iter().map(|(l, ..)| l.as_str()).collect();
        assert_eq!(names, ["base_link", "link1", "link2", "link3", "tool0"]);
        for (link, vis, col, rgba) in &parts {
            assert_eq!(vis, col, "{link}: collision differs from visual");
            assert!(rgba.is_some(), "{link}: visual without a colour");
        }
        let colours: Vec<&str> = parts.iter().map(|(.., c)| c.as_deref().unwrap()).collect();
        assert_eq!(colours[3], "1.0 0.45 0.0 1.0", "the radial arm is orange");
        assert_eq!(MATERIALS[2].0, "rpp_orange");
        let s = ArmShapes::of(&p);
        let (lo2, hi2) = (p.joints[1].position_min, p.joints[1].position_max);
        let (lo3, hi3) = (p.joints[2].position_min, p.joints[2].position_max);
        // the pedestal reaches from the floor to joint 1
        let (o, Shape::Cylinder { length, .. }, _) = s.part("base_link").unwrap() else {
            panic!("pedestal is not a cylinder")
        };
        assert!((o[2] - length / 2.0).abs() < 1e-12 && (o[2] + length / 2.0 - p.base_height_m).abs() < 1e-12);
        // the column carries the carriage over d2's whole travel
        let (oc, Shape::Cylinder { length: lc, radius: rc }, _) = s.part("link1").unwrap() else {
            panic!("column is not a cylinder")
        };
        let (_, Shape::Box { size: carriage }, _) = s.part("link2").unwrap() else {
            panic!("carriage is not a box")
        };
        assert!(oc[2] - lc / 2.0 <= lo2 + 1e-12 && oc[2] + lc / 2.0 >= hi2 + carriage[2] / 2.0 - 1e-12);
        assert!(
            carriage[0] > 2.0 * rc && carriage[1] > 2.0 * rc,
            "the carriage encloses the column"
        );
        // the bar ends at the tool point and passes through the carriage at every d3
        let (ob, Shape::Box { size: bar }, _) = s.part("link3").unwrap() else {
            panic!("arm is not a box")
        };
        assert!((ob[1] + bar[1] / 2.0).abs() < 1e-12 && (bar[1] - hi3).abs() < 1e-12);
        for d3 in [lo3, hi3] {
            let (tail, tip) = (d3 + ob[1] - bar[1] / 2.0, d3 + ob[1] + bar[1] / 2.0);
            assert!(
                tail <= 0.0 && tip > 0.0,
                "d3 = {d3}: bar [{tail}, {tip}] misses the column"
            );
        }
        assert!(matches!(
            s.part("tool0"),
            Some(([0.0, 0.0, 0.0], Shape::Sphere { .. }, 3))
        ));
    }
}
