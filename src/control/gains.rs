//! Every gain type of the six control laws, with its validation. A leaf: it knows nothing of
//! the laws (in [`super::laws`]) or of the controller that runs them; the formulas the gains
//! enter and their units are in the law modules.
//!
//! Sign convention throughout: e = q − q_d, ė = q̇ − q̇_d.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::regressor::{self, Theta, ThetaBounds, THETA_NAMES};
use crate::model::Dynamics;

/// Every mode name, as `mode` parameters and gain files spell them.
pub const MODE_NAMES: [&str; 6] = ["pd", "fuzzy_pd", "fuzzy_pid", "robust", "adaptive", "fuzzy_direct"];

/// PD gains K_P (1/s²) and K_D (1/s) per joint.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PdGains {
    pub kp: Vector3<f64>,
    pub kd: Vector3<f64>,
}

/// Fuzzy-PD gains: base and regulation parts per joint.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FuzzyPdGains {
    pub kp_base: Vector3<f64>,
    pub kp_reg: Vector3<f64>,
    pub kd_base: Vector3<f64>,
    pub kd_reg: Vector3<f64>,
}

/// `fuzzy_pid`: the fuzzy-PD gains plus K_I (1/s³) and the integral limit (rad·s, m·s).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FuzzyPidGains {
    pub pd: FuzzyPdGains,
    pub ki: Vector3<f64>,
    pub integral_limit: Vector3<f64>,
}

/// The robust term's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobustParams {
    /// Λ (1/s): σ = ė + Λ e.
    pub lambda: Vector3<f64>,
    /// φ (rad/s, m/s): boundary-layer half-width on σ.
    pub boundary_layer: Vector3<f64>,
    /// η (rad/s², m/s²): extra gain beyond the declared bounds (reaching margin), ≥ 0.
    pub margin: Vector3<f64>,
    /// Declared bounds on the true θ (the model error) including the constant bias.
    pub bounds: ThetaBounds,
}

/// `robust`: fuzzy-PD gains plus the robust term.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobustGains {
    pub pd: FuzzyPdGains,
    pub robust: RobustParams,
}

/// `adaptive` (Slotine–Li).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveGains {
    /// Λ (1/s).
    pub lambda: Vector3<f64>,
    /// K_D (N·m·s/rad, N·s/m, N·s/m).
    pub kd: Vector3<f64>,
    /// Γ (diagonal, ≥ 0; 0 freezes that estimate), units θ_k² / (J s).
    pub gamma: Theta,
    /// The projection box; must contain the model's θ (the initial estimate).
    pub bounds: ThetaBounds,
}

/// The gains of one mode (the variant is the mode).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[allow(clippy::large_enum_variant)] // Copy, handed to the real-time loop by value
pub enum Gains {
    Pd(PdGains),
    FuzzyPd(FuzzyPdGains),
    /// Fuzzy-PD computed torque plus integral action with anti-windup.
    FuzzyPid(FuzzyPidGains),
    /// Fuzzy-PD computed torque plus a boundary-layer robust term.
    Robust(RobustGains),
    /// Slotine–Li adaptive inverse dynamics.
    Adaptive(AdaptiveGains),
    /// Fuzzy-scheduled PD plus gravity compensation (gains in effort units).
    FuzzyDirect(FuzzyPdGains),
}

impl Gains {
    /// `pd`, `fuzzy_pd`, `fuzzy_pid`, `robust`, `adaptive` or `fuzzy_direct`.
    pub fn mode_name(&self) -> &'static str {
        match self {
            Gains::Pd(_) => "pd",
            Gains::FuzzyPd(_) => "fuzzy_pd",
            Gains::FuzzyPid(_) => "fuzzy_pid",
            Gains::Robust(_) => "robust",
            Gains::Adaptive(_) => "adaptive",
            Gains::FuzzyDirect(_) => "fuzzy_direct",
        }
    }

    /// Every gain finite and ≥ 0 (and the new modes' parameters in range); the message
    /// names the gain (the new modes name it as the gain file does, e.g. `fuzzy_pid.ki[1]`).
    pub fn validate(&self) -> Result<(), String> {
        let check = |v: &Vector3<f64>, name: &str| check3(v, name, false);
        match self {
            Gains::Pd(g) => {
                check(&g.kp, "kp")?;
                check(&g.kd, "kd")
            }
            Gains::FuzzyPd(g) => {
                check(&g.kp_base, "kp_base")?;
                check(&g.kp_reg, "kp_reg")?;
                check(&g.kd_base, "kd_base")?;
                check(&g.kd_reg, "kd_reg")
            }
            Gains::FuzzyPid(g) => g.validate(),
            Gains::Robust(g) => g.validate(),
            Gains::Adaptive(g) => g.validate(),
            Gains::FuzzyDirect(g) => check_fuzzy_pd(g, "fuzzy_direct"),
        }
    }

    /// Checks that need the controller's model: the bounds of `robust` and `adaptive` must
    /// contain the model's θ.
    pub fn validate_with_model(&self, model: &Dynamics) -> Result<(), String> {
        self.validate()?;
        let theta = regressor::theta_of(model);
        match self {
            Gains::Robust(g) => g.robust.bounds.check_contains(&theta, "robust"),
            Gains::Adaptive(g) => g.bounds.check_contains(&theta, "adaptive"),
            _ => Ok(()),
        }
    }

    /// Modes with the bumpless transfer (the four modes for a wrong model).
    pub(crate) fn is_new_mode(&self) -> bool {
        !matches!(self, Gains::Pd(_) | Gains::FuzzyPd(_))
    }
}

pub(crate) fn check3(v: &Vector3<f64>, name: &str, positive: bool) -> Result<(), String> {
    for i in 0..3 {
        if !v[i].is_finite() {
            return Err(format!("{name}[{i}] = {} is not finite", v[i]));
        }
        if positive && v[i] <= 0.0 {
            return Err(format!("{name}[{i}] = {} must be > 0", v[i]));
        }
        if v[i] < 0.0 {
            return Err(format!(
                "{name}[{i}] = {} is negative (the loop would be unstable)",
                v[i]
            ));
        }
    }
    Ok(())
}

/// The four fuzzy-PD gain vectors, named `{prefix}.kp_base` etc. (allocates only on error:
/// the real-time loop validates on every configuration change).
pub(crate) fn check_fuzzy_pd(g: &FuzzyPdGains, prefix: &str) -> Result<(), String> {
    for (v, field) in [
        (&g.kp_base, "kp_base"),
        (&g.kp_reg, "kp_reg"),
        (&g.kd_base, "kd_base"),
        (&g.kd_reg, "kd_reg"),
    ] {
        check3(v, field, false).map_err(|m| format!("{prefix}.{m}"))?;
    }
    Ok(())
}

impl FuzzyPidGains {
    pub fn validate(&self) -> Result<(), String> {
        check_fuzzy_pd(&self.pd, "fuzzy_pd")?;
        check3(&self.ki, "fuzzy_pid.ki", false)?;
        check3(&self.integral_limit, "fuzzy_pid.integral_limit", false)
    }
}

impl RobustParams {
    pub fn validate(&self) -> Result<(), String> {
        check3(&self.lambda, "robust.lambda", true)?;
        check3(&self.boundary_layer, "robust.boundary_layer", true)?;
        check3(&self.margin, "robust.margin", false)?;
        self.bounds.validate("robust")
    }
}

impl RobustGains {
    pub fn validate(&self) -> Result<(), String> {
        check_fuzzy_pd(&self.pd, "fuzzy_pd")?;
        self.robust.validate()
    }
}

impl AdaptiveGains {
    pub fn validate(&self) -> Result<(), String> {
        check3(&self.lambda, "adaptive.lambda", true)?;
        check3(&self.kd, "adaptive.kd", true)?;
        for (k, (g, name)) in self.gamma.iter().zip(THETA_NAMES).enumerate() {
            if !(g.is_finite() && *g >= 0.0) {
                return Err(format!("adaptive.gamma[{k}] ({name}) = {g} must be finite and >= 0"));
            }
        }
        self.bounds.validate("adaptive")
    }
}
