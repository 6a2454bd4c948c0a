//! Parameters of the controller modes that stay exact when the model is wrong (issue 9),
//! with their validation. The laws themselves run in [`super::controller::Controller::update`];
//! sign convention throughout: e = q − q_d, ė = q̇ − q̇_d, and the project's outer loop
//! a_q = q̈_d − K_P e − K_D ė.
//!
//! * `fuzzy_pid` — fuzzy-PD computed torque plus integral action:
//!   a = q̈_d − K̂_P e − K̂_D ė − K_I z,  z = ∫ e dt,  u = D̂ a + Ĉ q̇ + Ĝ.
//!   (The a = q̈_d + K̂_D ė + K̂_P e + K_I ∫e is the same law written with
//!   e = q_d − q.) With an exact model the error obeys the linear third-order ODE
//!   z⃛ + K_D z̈ + K_P ż + K_I z = 0 per joint. Anti-windup: z_i is not advanced when
//!   joint i's actuator is saturated and the advance would push it further into the
//!   limit (conditional integration), and |z_i| ≤ `integral_limit_i` (rad·s, m·s) always.
//! * `robust` — fuzzy-PD computed torque plus a boundary-layer robust term (Spong-style,
//!   per joint): u = D̂ a_nom + Ĉ q̇ + Ĝ + τ_r with a_nom = q̈_d − K̂_P e − K̂_D ė and
//!   τ_r,i = −ρ_i sat(σ_i / φ_i),  σ = ė + Λ e,
//!   ρ_i = Σ_k |Y_ik(q, q̇, q̇, a_nom)| Δθ_k + D̂_ii η_i,  Δθ_k = max(θ̂_k − θ_min,k, θ_max,k − θ̂_k),
//!   θ̂ = the model's θ (biases 0). Since the dynamics are linear in θ, the true arm obeys
//!   D q̈ = D a_nom + Δ + τ_r with Δ = Y(q, q̇, q̇, a_nom)(θ̂ − θ), so per joint
//!   ë_i + K̂_D ė_i + K̂_P e_i = (Δ_i + τ_r,i) / D_ii and |Δ_i| ≤ ρ_i − D̂_ii η_i whenever θ
//!   lies in the declared box: the bound needs no division by (1 − α) as Spong's general
//!   one does (D is diagonal, the robust term reaches each joint through 1/D_ii > 0).
//!   Outside the boundary layer σ_i (Δ_i + τ_r,i) ≤ −D̂_ii η_i |σ_i| (σ is Spong's Bᵀ P x for
//!   a P > 0 when 0 < Λ < K_D and the gains are fixed; with scheduled gains this is a
//!   design rule, not a proof). At rest inside the layer 0 = −D_ii K̂_P e_i + Δ_i − ρ_i Λ_i e_i / φ_i,
//!   so |e_i| = |Δ_i| / (D_ii K̂_P,i + ρ_i Λ_i / φ_i) < φ_i / Λ_i: the ultimate bound.
//! * `adaptive` — Slotine–Li adaptive inverse dynamics with the regressor of
//!   [`super::regressor`]: q̇_r = q̇_d − Λ e, q̈_r = q̈_d − Λ ė, s = ė + Λ e,
//!   u = Y(q, q̇, q̇_r, q̈_r) θ̂ − K_D s,  θ̂̇ = −Γ Yᵀ s, projected onto the box [θ_min, θ_max].
//!   (The u = Y θ̂ + K_D s holds for s = q̇_r − q̇; with s = ė + Λ e the damping
//!   term is −K_D s.) V = ½ sᵀ D s + ½ θ̃ᵀ Γ⁻¹ θ̃ has V̇ = −sᵀ K_D s ≤ 0 (Ḋ − 2C skew), and the
//!   projection only removes components that would increase θ̃ᵀ Γ⁻¹ θ̃ when θ is inside the
//!   box. Under saturation the Lyapunov argument does not hold: a saturated joint's s_i does
//!   not drive the estimates (its rows of Y are left out of Yᵀ s that step).
//! * `fuzzy_direct` — fuzzy-scheduled PD with gravity compensation only, no inverse
//!   dynamics: u = −K̂_P e − K̂_D ė + Ĝ(q) (gains in N·m/rad, N/m and N·m·s/rad, N·s/m).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::controller::FuzzyPdGains;
use super::regressor::{Theta, ThetaBounds, N_THETA, THETA_NAMES};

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

/// The parameter estimates of the adaptive mode, for publishing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimates {
    pub names: [&'static str; N_THETA],
    pub values: [f64; N_THETA],
    pub lower: [f64; N_THETA],
    pub upper: [f64; N_THETA],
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
