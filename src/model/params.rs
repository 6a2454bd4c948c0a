//! Parameter sets of the RPP arm: loading, validation and the lumped coefficients the
//! dynamics use.
//!
//! A parameter file (YAML) names the joints with their limits and the three links with
//! mass, centre of mass and principal inertias. Two formulations map links to the lumped
//! coefficients of
//!
//! K = ½ (J0 + μ r²) θ̇1² + ½ m_lift ḋ2² + ½ m_rad ḋ3²,  r = d3 + c3,  U = m_lift g d2:
//!
//! * `physical` — Lagrangian of real links: μ = m3, m_lift = m2 + m3, m_rad = m3,
//!   J0 = I1zz + I2zz + I3zz, c3 = the arm's centre-of-mass offset along the reach axis.
//! * `paper` — eqs. (7)–(9) of Mahmoodabadi & Ziaei (2019) as printed: μ = m1 + m2 + m3,
//!   J0 = Iyy + 2 Izz (the `paper:` block), m_lift = m2 + m3, m_rad = m3, c3 = 0.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::friction::Friction;

/// The shipped `physical` preset (file `launch_scripts/config/model_physical.yaml`).
pub const PHYSICAL_PRESET_YAML: &str = include_str!("../../launch_scripts/config/model_physical.yaml");
/// The shipped `paper` preset (file `launch_scripts/config/model_paper.yaml`).
pub const PAPER_PRESET_YAML: &str = include_str!("../../launch_scripts/config/model_paper.yaml");

/// Why a parameter set was refused. Every variant names the source and the field.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    #[error("{source_name}: cannot read file: {message}")]
    Io { source_name: String, message: String },
    #[error("{source_name}: invalid YAML or wrong field/type: {message}")]
    Parse { source_name: String, message: String },
    #[error("{source_name}: field `{field}`: {problem}")]
    Invalid {
        source_name: String,
        field: String,
        problem: String,
    },
    #[error("unknown preset `{0}` (known presets: physical, paper; or give a file path)")]
    UnknownPreset(String),
}

/// Which mapping from links to lumped coefficients is used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Formulation {
    Physical,
    Paper,
}

/// Joint kind (URDF vocabulary).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    Revolute,
    Prismatic,
}

/// One joint: name and limits (rad or m; rad/s or m/s; N·m or N).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    pub name: String,
    pub kind: JointKind,
    pub position_min: f64,
    pub position_max: f64,
    pub velocity_max: f64,
    pub effort_max: f64,
}

/// One rigid link: mass (kg), centre of mass (m, in the link frame, axes parallel to the
/// base frame at θ1 = 0) and principal inertias about the centre of mass (kg·m²).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    pub name: String,
    pub mass_kg: f64,
    pub com_m: [f64; 3],
    pub inertia_kg_m2: [f64; 3],
}

/// The `paper:` block: the two inertias eq. (7) names.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperInertia {
    pub iyy_kg_m2: f64,
    pub izz_kg_m2: f64,
}

/// A whole parameter set, as read from a file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelParams {
    pub name: String,
    pub formulation: Formulation,
    pub gravity_m_s2: f64,
    /// d1: height of the joint-2 zero above the base (m).
    pub base_height_m: f64,
    pub joints: [JointSpec; 3],
    pub links: [LinkSpec; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paper: Option<PaperInertia>,
    /// Lumped coefficients identified from data (`rpp_tune identify`): when present they
    /// replace the ones the formulation computes from the links (the links still give the
    /// geometry, e.g. for the URDF).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub identified: Option<IdentifiedDynamics>,
    /// Joint friction the model compensates (see [`crate::model::friction`]); none when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<Friction>,
}

/// The `identified:` block: the lumped coefficients of [`Dynamics`] as estimated from a
/// recording, with where they came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentifiedDynamics {
    pub j0_kg_m2: f64,
    pub mu_kg: f64,
    pub c3_m: f64,
    pub m_lift_kg: f64,
    pub m_rad_kg: f64,
    /// What they were identified from (a bag or trace path), for provenance.
    #[serde(default)]
    pub source: String,
}

/// Lumped dynamic coefficients (see module doc). Copy-able and tiny: the hot path uses this.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dynamics {
    /// J0 (kg·m²): inertia about the vertical axis that does not depend on the reach.
    pub j0: f64,
    /// μ (kg): mass that swings at radius r = d3 + c3.
    pub mu: f64,
    /// m_lift (kg): mass lifted by joint 2.
    pub m_lift: f64,
    /// m_rad (kg): mass moved by joint 3.
    pub m_rad: f64,
    /// c3 (m): offset of the swinging mass from the d3 point.
    pub c3: f64,
    /// g (m/s²).
    pub g: f64,
    /// Joint friction τ_f(q̇) (zero unless the parameter set or the plant has some).
    #[serde(default, skip_serializing_if = "Friction::is_zero")]
    pub friction: Friction,
}

/// Joint limits as vectors (θ1, d2, d3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    pub position_min: Vector3<f64>,
    pub position_max: Vector3<f64>,
    pub velocity_max: Vector3<f64>,
    pub effort_max: Vector3<f64>,
}

impl Limits {
    /// True when every component of `q` lies inside [min, max].
    pub fn contains_position(&self, q: &Vector3<f64>) -> bool {
        (0..3).all(|i| q[i] >= self.position_min[i] && q[i] <= self.position_max[i])
    }
}

/// The errors [`ModelParams::validate`] gives, naming the file (or preset) and the field.
struct Check<'a>(&'a str);

impl Check<'_> {
    fn bad(&self, field: String, problem: &str) -> ParamsError {
        ParamsError::Invalid {
            source_name: self.0.to_string(),
            field,
            problem: problem.to_string(),
        }
    }

    fn finite(&self, v: f64, field: String) -> Result<(), ParamsError> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(self.bad(field, "must be a finite number"))
        }
    }
}

impl ModelParams {
    /// Parse and validate YAML text; `source_name` (a file path or preset name) goes into
    /// every error message.
    pub fn from_yaml_str(text: &str, source_name: &str) -> Result<Self, ParamsError> {
        let p: ModelParams = serde_yaml::from_str(text).map_err(|e| ParamsError::Parse {
            source_name: source_name.to_string(),
            message: e.to_string(),
        })?;
        p.validate(source_name)?;
        Ok(p)
    }

    /// Read and validate a parameter file.
    pub fn from_file(path: &Path) -> Result<Self, ParamsError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ParamsError::Io {
            source_name: name.clone(),
            message: e.to_string(),
        })?;
        Self::from_yaml_str(&text, &name)
    }

    /// A shipped preset by name (`physical`, `paper`).
    pub fn preset(name: &str) -> Result<Self, ParamsError> {
        match name {
            "physical" => Self::from_yaml_str(PHYSICAL_PRESET_YAML, "preset physical"),
            "paper" => Self::from_yaml_str(PAPER_PRESET_YAML, "preset paper"),
            other => Err(ParamsError::UnknownPreset(other.to_string())),
        }
    }

    /// `physical`, `paper`, or a path to a YAML file.
    pub fn load(spec: &str) -> Result<Self, ParamsError> {
        match spec {
            "physical" | "paper" => Self::preset(spec),
            path => Self::from_file(&PathBuf::from(path)),
        }
    }

    /// Physical plausibility checks; each failure names the field.
    pub fn validate(&self, source_name: &str) -> Result<(), ParamsError> {
        let c = Check(source_name);
        c.finite(self.gravity_m_s2, "gravity_m_s2".into())?;
        if self.gravity_m_s2 < 0.0 {
            return Err(c.bad("gravity_m_s2".into(), "must be >= 0"));
        }
        c.finite(self.base_height_m, "base_height_m".into())?;
        self.validate_joints(&c)?;
        self.validate_links(&c)?;
        self.validate_com(&c)?;
        self.validate_paper(&c)?;
        self.validate_identified(&c)?;
        if let Some(f) = &self.friction {
            f.validate("friction").map_err(|p| {
                let (field, problem) = p.split_once(" = ").unwrap_or(("friction", p.as_str()));
                c.bad(field.to_string(), &format!("= {problem}"))
            })?;
        }
        // D must be positive definite over the whole workspace: J0 + μ r² > 0 always holds
        // with J0 > 0; the radial and lift masses are sums of positive masses.
        Ok(())
    }

    /// Names, kinds (R, P, P), finite limits with min < max, positive velocity and effort
    /// limits, no name twice.
    fn validate_joints(&self, c: &Check) -> Result<(), ParamsError> {
        let kinds = [JointKind::Revolute, JointKind::Prismatic, JointKind::Prismatic];
        for (i, j) in self.joints.iter().enumerate() {
            let f = |s: &str| format!("joints[{i}].{s}");
            if j.name.trim().is_empty() {
                return Err(c.bad(f("name"), "must not be empty"));
            }
            if j.kind != kinds[i] {
                return Err(c.bad(
                    f("kind"),
                    &format!("an RPP arm needs joint {i} to be {:?}", kinds[i]).to_lowercase(),
                ));
            }
            for (v, n) in [
                (j.position_min, "position_min"),
                (j.position_max, "position_max"),
                (j.velocity_max, "velocity_max"),
                (j.effort_max, "effort_max"),
            ] {
                c.finite(v, f(n))?;
            }
            if j.position_min >= j.position_max {
                return Err(c.bad(
                    f("position_min"),
                    &format!(
                        "lower limit {} is not below upper limit {}",
                        j.position_min, j.position_max
                    ),
                ));
            }
            if j.velocity_max <= 0.0 {
                return Err(c.bad(f("velocity_max"), "must be > 0"));
            }
            if j.effort_max <= 0.0 {
                return Err(c.bad(f("effort_max"), "must be > 0"));
            }
        }
        for a in 0..3 {
            for b in (a + 1)..3 {
                if self.joints[a].name == self.joints[b].name {
                    return Err(c.bad(
                        format!("joints[{b}].name"),
                        &format!("duplicate joint name `{}`", self.joints[b].name),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Positive masses, finite centres of mass, principal moments > 0 that a rigid body can
    /// have (the triangle inequality).
    fn validate_links(&self, c: &Check) -> Result<(), ParamsError> {
        for (i, l) in self.links.iter().enumerate() {
            let f = |s: &str| format!("links[{i}].{s}");
            c.finite(l.mass_kg, f("mass_kg"))?;
            if l.mass_kg <= 0.0 {
                return Err(c.bad(f("mass_kg"), &format!("mass must be > 0 kg, got {}", l.mass_kg)));
            }
            for (k, v) in l.com_m.iter().enumerate() {
                c.finite(*v, format!("links[{i}].com_m[{k}]"))?;
            }
            for (k, v) in l.inertia_kg_m2.iter().enumerate() {
                c.finite(*v, format!("links[{i}].inertia_kg_m2[{k}]"))?;
            }
            let [ixx, iyy, izz] = l.inertia_kg_m2;
            if ixx <= 0.0 || iyy <= 0.0 || izz <= 0.0 {
                return Err(c.bad(
                    f("inertia_kg_m2"),
                    "inertia tensor is not positive definite (every principal moment must be > 0)",
                ));
            }
            let tol = 1e-12;
            if ixx + iyy < izz - tol || iyy + izz < ixx - tol || izz + ixx < iyy - tol {
                return Err(c.bad(
                    f("inertia_kg_m2"),
                    "principal moments violate the triangle inequality (no rigid body has them)",
                ));
            }
        }
        Ok(())
    }

    /// The lumped model assumes the column and carriage centres of mass on the vertical
    /// axis and the arm's centre of mass on its reach axis.
    fn validate_com(&self, c: &Check) -> Result<(), ParamsError> {
        for i in 0..2 {
            let com = self.links[i].com_m;
            if com[0] != 0.0 || com[1] != 0.0 {
                return Err(c.bad(
                    format!("links[{i}].com_m"),
                    "x and y must be 0: the model assumes this link's centre of mass on the vertical axis",
                ));
            }
        }
        let c3 = self.links[2].com_m;
        if c3[0] != 0.0 || c3[2] != 0.0 {
            return Err(c.bad(
                "links[2].com_m".into(),
                "x and z must be 0: the model assumes the arm's centre of mass on its reach axis (y)",
            ));
        }
        Ok(())
    }

    /// Formulation `paper` needs its `paper:` block, with positive inertias.
    fn validate_paper(&self, c: &Check) -> Result<(), ParamsError> {
        match (self.formulation, &self.paper) {
            (Formulation::Paper, None) => Err(c.bad(
                "paper".into(),
                "formulation `paper` needs a `paper:` block with iyy_kg_m2 and izz_kg_m2",
            )),
            (Formulation::Paper, Some(p)) => {
                c.finite(p.iyy_kg_m2, "paper.iyy_kg_m2".into())?;
                c.finite(p.izz_kg_m2, "paper.izz_kg_m2".into())?;
                if p.iyy_kg_m2 <= 0.0 {
                    return Err(c.bad("paper.iyy_kg_m2".into(), "must be > 0"));
                }
                if p.izz_kg_m2 <= 0.0 {
                    return Err(c.bad("paper.izz_kg_m2".into(), "must be > 0"));
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// The `identified:` block: finite, J0 ≥ 0, the masses > 0.
    fn validate_identified(&self, c: &Check) -> Result<(), ParamsError> {
        let Some(id) = &self.identified else {
            return Ok(());
        };
        for (v, n) in [
            (id.j0_kg_m2, "j0_kg_m2"),
            (id.mu_kg, "mu_kg"),
            (id.c3_m, "c3_m"),
            (id.m_lift_kg, "m_lift_kg"),
            (id.m_rad_kg, "m_rad_kg"),
        ] {
            c.finite(v, format!("identified.{n}"))?;
        }
        if id.j0_kg_m2 < 0.0 {
            return Err(c.bad("identified.j0_kg_m2".into(), "must be >= 0 (an inertia)"));
        }
        for (v, n) in [
            (id.mu_kg, "mu_kg"),
            (id.m_lift_kg, "m_lift_kg"),
            (id.m_rad_kg, "m_rad_kg"),
        ] {
            if v <= 0.0 {
                return Err(c.bad(format!("identified.{n}"), "must be > 0 (a mass)"));
            }
        }
        Ok(())
    }

    /// The lumped coefficients of this parameter set: the `identified:` block when there is
    /// one, else the formulation's from the links; with the `friction:` block (none if absent).
    pub fn dynamics(&self) -> Dynamics {
        let friction = self.friction.unwrap_or_default();
        if let Some(id) = &self.identified {
            return Dynamics {
                j0: id.j0_kg_m2,
                mu: id.mu_kg,
                m_lift: id.m_lift_kg,
                m_rad: id.m_rad_kg,
                c3: id.c3_m,
                g: self.gravity_m_s2,
                friction,
            };
        }
        Dynamics {
            friction,
            ..self.link_dynamics()
        }
    }

    /// The formulation's lumped coefficients from the links (no friction, `identified:` ignored).
    pub fn link_dynamics(&self) -> Dynamics {
        let m = [self.links[0].mass_kg, self.links[1].mass_kg, self.links[2].mass_kg];
        match self.formulation {
            Formulation::Physical => Dynamics {
                j0: self.links.iter().map(|l| l.inertia_kg_m2[2]).sum(),
                mu: m[2],
                m_lift: m[1] + m[2],
                m_rad: m[2],
                c3: self.links[2].com_m[1],
                g: self.gravity_m_s2,
                friction: Friction::NONE,
            },
            Formulation::Paper => {
                let p = self.paper.as_ref().expect("validated: paper block present");
                Dynamics {
                    j0: p.iyy_kg_m2 + 2.0 * p.izz_kg_m2,
                    mu: m[0] + m[1] + m[2],
                    m_lift: m[1] + m[2],
                    m_rad: m[2],
                    c3: 0.0,
                    g: self.gravity_m_s2,
                    friction: Friction::NONE,
                }
            }
        }
    }

    /// Joint limits as vectors.
    pub fn limits(&self) -> Limits {
        let v = |f: fn(&JointSpec) -> f64| Vector3::new(f(&self.joints[0]), f(&self.joints[1]), f(&self.joints[2]));
        Limits {
            position_min: v(|j| j.position_min),
            position_max: v(|j| j.position_max),
            velocity_max: v(|j| j.velocity_max),
            effort_max: v(|j| j.effort_max),
        }
    }

    /// Joint names in model order (θ1, d2, d3).
    pub fn joint_names(&self) -> [String; 3] {
        [
            self.joints[0].name.clone(),
            self.joints[1].name.clone(),
            self.joints[2].name.clone(),
        ]
    }
}

impl Dynamics {
    /// The same coefficients with an extra point payload `m_p` (kg) at the tool point
    /// (radius d3). Exact: m3 (d3+c3)² + m_p d3² = μ' (d3+c3')² + const with
    /// μ' = μ + m_p, c3' = μ c3 / (μ + m_p), and the constant m_p μ c3² / (μ + m_p) goes
    /// into J0. The lift and radial masses gain m_p. Used for model-mismatch scenarios.
    pub fn with_payload(&self, payload_kg: f64) -> Dynamics {
        let mu = self.mu + payload_kg;
        Dynamics {
            j0: self.j0 + payload_kg * self.mu * self.c3 * self.c3 / mu,
            mu,
            c3: self.mu * self.c3 / mu,
            m_lift: self.m_lift + payload_kg,
            m_rad: self.m_rad + payload_kg,
            g: self.g,
            friction: self.friction,
        }
    }

    /// The same rigid body with friction `f` (the plant's, or the model's compensation).
    pub fn with_friction(&self, f: Friction) -> Dynamics {
        Dynamics { friction: f, ..*self }
    }

    /// All coefficients scaled masses by `factor` (e.g. 1.2 for +20 %), inertia J0 too.
    pub fn scaled_masses(&self, factor: f64) -> Dynamics {
        Dynamics {
            j0: self.j0 * factor,
            mu: self.mu * factor,
            m_lift: self.m_lift * factor,
            m_rad: self.m_rad * factor,
            ..*self
        }
    }
}
