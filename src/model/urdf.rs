//! URDF of the arm, generated from a parameter set.
//!
//! Frames: `base_link` at the floor; joint 1 (`revolute`, axis z) at height d1; joint 2
//! (`prismatic`, axis z) lifts the carriage; joint 3 (`prismatic`, axis y of the carriage
//! frame, i.e. the reach direction at θ1 = 0) extends the arm; `tool0` is fixed to the
//! arm with rpy = (−π/2, 0, 0) so that its pose equals the DH tool frame of
//! [`crate::model::kinematics::forward`]. Link frames stay parallel to the base frame at
//! θ1 = 0, so each link's inertia is written as its principal moments (ixx, iyy, izz).
//! The shipped file `launch_scripts/config/rpp_arm.urdf` is this output for the
//! `physical` preset; a test keeps the two in sync.
//!
//! Every link has a `<visual>` and a `<collision>` primitive sized from the geometry
//! ([`ArmShapes::of`]): `base_link` a pedestal up to joint 1, `link1` the column the
//! carriage rides on over d2's travel, `link2` the carriage, `link3` the radial arm (a bar
//! of length d3_max ending at the tool point, so it slides through the carriage) and
//! `tool0` a sphere at the tool point, each with its own named material
//! ([`MATERIALS`]), so RViz and Foxglove/Lichtblick's 3D panel draw the arm moving.

use std::fmt::Write;

use super::params::{JointKind, JointSpec, LinkSpec, ModelParams};

fn num(v: f64) -> String {
    // shortest round-trip representation: parsing it back gives the same f64
    format!("{v:?}")
}

/// Material names and colours (RGBA, 0..1) of the arm's parts: pedestal and column, carriage,
/// radial arm, tool marker.
pub const MATERIALS: [(&str, [f64; 4]); 4] = [
    ("rpp_grey", [0.6, 0.6, 0.62, 1.0]),
    ("rpp_blue", [0.12, 0.35, 0.75, 1.0]),
    ("rpp_orange", [1.0, 0.45, 0.0, 1.0]),
    ("rpp_red", [0.85, 0.1, 0.1, 1.0]),
];

/// A primitive of a link's visual and collision: its origin in the link frame (m) and shape.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Cylinder along the link's z axis: radius, length (m).
    Cylinder { radius: f64, length: f64 },
    /// Box: sizes along x, y, z (m).
    Box { size: [f64; 3] },
    /// Sphere: radius (m).
    Sphere { radius: f64 },
}

/// The arm's visual/collision primitives, sized from the parameters.
///
/// With s = max(d1 + d2_max, d3_max) (the arm's overall size), the column's radius is
/// r = 0.035 s; the pedestal (radius 2r) spans z ∈ [0, d1] in `base_link`; the column spans
/// z ∈ [min(d2_min, 0), d2_max + h/2] in `link1` (h = 2.5 r, the carriage's height), so
/// the carriage never leaves it; the carriage is a 3r × 3r × h box at `link2`'s origin;
/// the radial arm a 1.4r × d3_max × 1.4r bar along y in `link3` from y = −d3_max to 0 (its
/// tip at the tool point); the tool marker a sphere of radius 1.2r at `tool0`.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmShapes {
    /// `(link, origin xyz in the link frame, shape, material index into MATERIALS)`.
    pub parts: [(&'static str, [f64; 3], Shape, usize); 5],
}

impl ArmShapes {
    /// The primitives of `params`' geometry.
    pub fn of(params: &ModelParams) -> Self {
        let d1 = params.base_height_m;
        let (lo2, hi2) = (params.joints[1].position_min, params.joints[1].position_max);
        let hi3 = params.joints[2].position_max;
        let size = (d1 + hi2).max(hi3).max(0.1);
        let r = 0.035 * size;
        let h = 2.5 * r;
        let col_lo = lo2.min(0.0);
        let col_hi = hi2 + h / 2.0;
        let arm = 1.4 * r;
        ArmShapes {
            parts: [
                (
                    "base_link",
                    [0.0, 0.0, d1 / 2.0],
                    Shape::Cylinder {
                        radius: 2.0 * r,
                        length: d1.max(1e-3),
                    },
                    0,
                ),
                (
                    "link1",
                    [0.0, 0.0, (col_lo + col_hi) / 2.0],
                    Shape::Cylinder {
                        radius: r,
                        length: col_hi - col_lo,
                    },
                    0,
                ),
                (
                    "link2",
                    [0.0, 0.0, 0.0],
                    Shape::Box {
                        size: [3.0 * r, 3.0 * r, h],
                    },
                    1,
                ),
                ("link3", [0.0, -hi3 / 2.0, 0.0], Shape::Box { size: [arm, hi3, arm] }, 2),
                ("tool0", [0.0, 0.0, 0.0], Shape::Sphere { radius: 1.2 * r }, 3),
            ],
        }
    }

    /// The primitive of `link`, if it has one.
    pub fn part(&self, link: &str) -> Option<([f64; 3], Shape, usize)> {
        self.parts
            .iter()
            .find(|(l, ..)| *l == link)
            .map(|(_, o, sh, m)| (*o, *sh, *m))
    }
}

/// A size or offset of a primitive, to 0.1 mm (they are drawings, not the model).
fn mm(v: f64) -> String {
    format!("{v:.4}")
}

fn geometry(shape: &Shape) -> String {
    match shape {
        Shape::Cylinder { radius, length } => {
            format!("<cylinder radius=\"{}\" length=\"{}\"/>", mm(*radius), mm(*length))
        }
        Shape::Box { size } => format!("<box size=\"{} {} {}\"/>", mm(size[0]), mm(size[1]), mm(size[2])),
        Shape::Sphere { radius } => format!("<sphere radius=\"{}\"/>", mm(*radius)),
    }
}

/// The `<visual>` and `<collision>` elements of `link` (none when it has no primitive).
fn shapes_xml(s: &mut String, shapes: &ArmShapes, link: &str) {
    let Some((o, shape, m)) = shapes.part(link) else {
        return;
    };
    let origin = format!("<origin xyz=\"{} {} {}\" rpy=\"0 0 0\"/>", mm(o[0]), mm(o[1]), mm(o[2]));
    let (name, c) = MATERIALS[m];
    let g = geometry(&shape);
    let _ = writeln!(s, "    <visual>");
    let _ = writeln!(s, "      {origin}");
    let _ = writeln!(s, "      <geometry>{g}</geometry>");
    let _ = writeln!(
        s,
        "      <material name=\"{name}\"><color rgba=\"{} {} {} {}\"/></material>",
        num(c[0]),
        num(c[1]),
        num(c[2]),
        num(c[3])
    );
    let _ = writeln!(s, "    </visual>");
    let _ = writeln!(s, "    <collision>");
    let _ = writeln!(s, "      {origin}");
    let _ = writeln!(s, "      <geometry>{g}</geometry>");
    let _ = writeln!(s, "    </collision>");
}

/// The URDF (XML text) of `params`.
pub fn to_urdf(params: &ModelParams) -> String {
    let mut s = String::new();
    let robot = format!("rpp_arm_{}", params.name);
    let _ = writeln!(s, "<?xml version=\"1.0\"?>");
    let _ = writeln!(
        s,
        "<!-- Generated by rpp_model (subcommand urdf) from the parameter set `{}` ({:?} formulation). Do not edit by hand. -->",
        params.name, params.formulation
    );
    let _ = writeln!(s, "<robot name=\"{robot}\">");
    let shapes = ArmShapes::of(params);
    let _ = writeln!(s, "  <link name=\"base_link\">");
    shapes_xml(&mut s, &shapes, "base_link");
    let _ = writeln!(s, "  </link>");
    let parents = ["base_link", "link1", "link2"];
    let origins = [
        format!("0 0 {}", num(params.base_height_m)),
        "0 0 0".into(),
        "0 0 0".into(),
    ];
    let axes = ["0 0 1", "0 0 1", "0 1 0"];
    for i in 0..3 {
        link_xml(&mut s, &params.links[i], LINK_NAMES[i], &shapes);
        joint_xml(
            &mut s,
            &params.joints[i],
            parents[i],
            LINK_NAMES[i],
            &origins[i],
            axes[i],
        );
    }
    tool_xml(&mut s, &shapes);
    let _ = writeln!(s, "</robot>");
    s
}

/// The URDF names of the three moving links, base to tip.
const LINK_NAMES: [&str; 3] = ["link1", "link2", "link3"];

/// One moving link: its inertial block (centre of mass, mass, principal inertia) and shapes.
fn link_xml(s: &mut String, l: &LinkSpec, name: &str, shapes: &ArmShapes) {
    let [ixx, iyy, izz] = l.inertia_kg_m2;
    let _ = writeln!(s, "  <link name=\"{name}\">");
    let _ = writeln!(s, "    <!-- {} -->", l.name);
    let _ = writeln!(s, "    <inertial>");
    let _ = writeln!(
        s,
        "      <origin xyz=\"{} {} {}\" rpy=\"0 0 0\"/>",
        num(l.com_m[0]),
        num(l.com_m[1]),
        num(l.com_m[2])
    );
    let _ = writeln!(s, "      <mass value=\"{}\"/>", num(l.mass_kg));
    let _ = writeln!(
        s,
        "      <inertia ixx=\"{}\" ixy=\"0\" ixz=\"0\" iyy=\"{}\" iyz=\"0\" izz=\"{}\"/>",
        num(ixx),
        num(iyy),
        num(izz)
    );
    let _ = writeln!(s, "    </inertial>");
    shapes_xml(s, shapes, name);
    let _ = writeln!(s, "  </link>");
}

/// The joint from `parent` to `child`: its kind, origin, axis and limits.
fn joint_xml(s: &mut String, j: &JointSpec, parent: &str, child: &str, origin: &str, axis: &str) {
    let kind = match j.kind {
        JointKind::Revolute => "revolute",
        JointKind::Prismatic => "prismatic",
    };
    let _ = writeln!(s, "  <joint name=\"{}\" type=\"{kind}\">", j.name);
    let _ = writeln!(s, "    <parent link=\"{parent}\"/>");
    let _ = writeln!(s, "    <child link=\"{child}\"/>");
    let _ = writeln!(s, "    <origin xyz=\"{origin}\" rpy=\"0 0 0\"/>");
    let _ = writeln!(s, "    <axis xyz=\"{axis}\"/>");
    let _ = writeln!(
        s,
        "    <limit lower=\"{}\" upper=\"{}\" velocity=\"{}\" effort=\"{}\"/>",
        num(j.position_min),
        num(j.position_max),
        num(j.velocity_max),
        num(j.effort_max)
    );
    let _ = writeln!(s, "  </joint>");
}

/// `tool0`, fixed on link3, turned −π/2 about x.
fn tool_xml(s: &mut String, shapes: &ArmShapes) {
    let _ = writeln!(s, "  <link name=\"tool0\">");
    shapes_xml(s, shapes, "tool0");
    let _ = writeln!(s, "  </link>");
    let _ = writeln!(s, "  <joint name=\"tool0_fixed\" type=\"fixed\">");
    let _ = writeln!(s, "    <parent link=\"link3\"/>");
    let _ = writeln!(s, "    <child link=\"tool0\"/>");
    let _ = writeln!(
        s,
        "    <origin xyz=\"0 0 0\" rpy=\"{} 0 0\"/>",
        num(-std::f64::consts::FRAC_PI_2)
    );
    let _ = writeln!(s, "  </joint>");
}
