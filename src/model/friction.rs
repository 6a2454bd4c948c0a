//! Joint friction, the same term in the plant and in the controller's model:
//!
//! τ_f(q̇) = F_v ⊙ q̇ + F_c ⊙ tanh(q̇ ⊘ ε)
//!
//! per joint (θ1, d2, d3): viscous coefficients F_v (N·m·s/rad, N·s/m, N·s/m), Coulomb
//! levels F_c (N·m, N, N) and the smoothing velocity ε (rad/s, m/s, m/s) of the smooth sign
//! tanh(q̇/ε) (|tanh| ≥ 0.76 above |q̇| = ε, 0.9999 above 5 ε). The dynamics become
//! D(q) q̈ + C(q, q̇) q̇ + G(q) + τ_f(q̇) = τ.
//!
//! **Stiction.** The smooth sign has no discontinuity at q̇ = 0, so the plant cannot chatter
//! there; its slope at rest, ∂τ_f/∂q̇ = F_v + F_c/ε, is a stiff damper that the plant's
//! integrator resolves ([`Friction::rest_stiffness`] sets its substeps, see
//! [`crate::sim::Plant::substeps_for`]). A force |f| < F_c on a joint at rest makes it creep at
//! |q̇| ≈ ε atanh(|f|/F_c) instead of sticking exactly: the price of a model that is linear
//! in F_v and F_c (so identifiable by least squares) and smooth.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Default smoothing velocity ε of the Coulomb term (rad/s, m/s).
pub const DEFAULT_EPSILON: f64 = 0.01;

fn default_epsilon() -> [f64; 3] {
    [DEFAULT_EPSILON; 3]
}

/// Viscous and smooth-Coulomb friction per joint (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    /// F_v (N·m·s/rad, N·s/m, N·s/m), ≥ 0.
    #[serde(default)]
    pub viscous: [f64; 3],
    /// F_c (N·m, N, N), ≥ 0.
    #[serde(default)]
    pub coulomb: [f64; 3],
    /// ε (rad/s, m/s, m/s), > 0.
    #[serde(default = "default_epsilon")]
    pub epsilon: [f64; 3],
}

impl Default for Friction {
    fn default() -> Self {
        Self::NONE
    }
}

impl Friction {
    /// No friction (ε at its default).
    pub const NONE: Friction = Friction {
        viscous: [0.0; 3],
        coulomb: [0.0; 3],
        epsilon: [DEFAULT_EPSILON; 3],
    };

    /// τ_f(q̇) = F_v ⊙ q̇ + F_c ⊙ tanh(q̇ ⊘ ε) (N·m, N, N).
    #[inline]
    pub fn force(&self, qd: &Vector3<f64>) -> Vector3<f64> {
        let mut f = Vector3::zeros();
        for i in 0..3 {
            let mut v = self.viscous[i] * qd[i];
            if self.coulomb[i] != 0.0 {
                v += self.coulomb[i] * (qd[i] / self.epsilon[i]).tanh();
            }
            f[i] = v;
        }
        f
    }

    /// Whether every coefficient is zero.
    pub fn is_zero(&self) -> bool {
        self.viscous.iter().chain(self.coulomb.iter()).all(|v| *v == 0.0)
    }

    /// ∂τ_f,i/∂q̇_i at rest, F_v + F_c/ε (the largest slope of the term).
    pub fn rest_stiffness(&self) -> Vector3<f64> {
        Vector3::from_fn(|i, _| self.viscous[i] + self.coulomb[i] / self.epsilon[i])
    }

    /// Every value finite, F_v, F_c ≥ 0 and ε > 0; the message names `{prefix}.viscous[i]` etc.
    pub fn validate(&self, prefix: &str) -> Result<(), String> {
        for (name, v, strict) in [
            ("viscous", &self.viscous, false),
            ("coulomb", &self.coulomb, false),
            ("epsilon", &self.epsilon, true),
        ] {
            for (i, x) in v.iter().enumerate() {
                if !x.is_finite() {
                    return Err(format!("{prefix}.{name}[{i}] = {x} is not finite"));
                }
                if strict && *x <= 0.0 {
                    return Err(format!("{prefix}.{name}[{i}] = {x} must be > 0"));
                }
                if !strict && *x < 0.0 {
                    return Err(format!("{prefix}.{name}[{i}] = {x} must be >= 0 (friction dissipates)"));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_is_viscous_plus_smooth_coulomb_and_odd() {
        let f = Friction {
            viscous: [0.5, 20.0, 10.0],
            coulomb: [0.3, 8.0, 4.0],
            epsilon: [0.01, 0.02, 0.05],
        };
        let qd = Vector3::new(0.01, -0.5, 0.05);
        let t = f.force(&qd);
        assert!((t[0] - (0.005 + 0.3 * 1f64.tanh())).abs() < 1e-15);
        assert!((t[1] - (-10.0 - 8.0 * 25f64.tanh())).abs() < 1e-12);
        assert!((t[2] - (0.5 + 4.0 * 1f64.tanh())).abs() < 1e-15);
        assert_eq!(f.force(&-qd), -t);
        assert_eq!(f.force(&Vector3::zeros()), Vector3::zeros());
        assert_eq!(f.rest_stiffness(), Vector3::new(0.5 + 30.0, 20.0 + 400.0, 10.0 + 80.0));
        assert!(Friction::NONE.is_zero() && !f.is_zero());
    }

    #[test]
    fn validation_names_the_entry() {
        let mut f = Friction::NONE;
        f.coulomb[1] = -1.0;
        assert_eq!(
            f.validate("friction").unwrap_err(),
            "friction.coulomb[1] = -1 must be >= 0 (friction dissipates)"
        );
        f.coulomb[1] = 0.0;
        f.epsilon[2] = 0.0;
        assert_eq!(
            f.validate("friction").unwrap_err(),
            "friction.epsilon[2] = 0 must be > 0"
        );
        f.epsilon[2] = 0.01;
        f.viscous[0] = f64::NAN;
        assert!(f.validate("x").unwrap_err().starts_with("x.viscous[0] = NaN"));
    }
}
