//! The RPP arm's dynamics written linearly in its parameters:
//!
//! D(q) a + C(q, q̇) v + G(q) + b = Y(q, q̇, v, a) θ
//!
//! for any vectors v, a (Slotine–Li evaluate it at v = q̇_r, a = q̈_r). From
//! [`crate::model::dynamics`], with r = d3 + c3:
//!
//! * D11 = J0 + μ r² = (J0 + μ c3²) + 2 (μ c3) d3 + μ d3²
//! * (C v)_1 = μ r (ḋ3 v1 + θ̇1 v3),  (C v)_3 = −μ r θ̇1 v1,  μ r = μ d3 + μ c3
//! * D22 = m_lift, G2 = m_lift g,  D33 = m_rad
//!
//! so the dynamics are linear in the eight parameters
//!
//! | k | θ_k | unit | meaning |
//! |---|---|---|---|
//! | 0 | J_a = J0 + μ c3² | kg·m² | inertia about the vertical axis with the reach at d3 = 0 |
//! | 1 | h = μ c3 | kg·m | first moment of the swinging mass about the d3 point |
//! | 2 | μ | kg | mass swinging at radius r (physical: m3 + payload) |
//! | 3 | m_lift | kg | mass lifted by joint 2 (physical: m2 + m3 + payload) |
//! | 4 | m_rad | kg | mass moved by joint 3 (physical: m3 + payload) |
//! | 5–7 | b1, b2, b3 | N·m, N, N | constant effort the actuators must supply beyond the model (unmodelled constant forces; a constant disturbance d is b = −d) |
//!
//! and, with rows θ1, d2, d3 (zeros left out):
//!
//! * Y\[0\] = (a1, 2 d3 a1 + w, d3² a1 + d3 w, 0, 0, 1, 0, 0),  w = ḋ3 v1 + θ̇1 v3
//! * Y\[1\] = (0, 0, 0, a2 + g, 0, 0, 1, 0)
//! * Y\[2\] = (0, −θ̇1 v1, −d3 θ̇1 v1, 0, a3, 0, 0, 1)
//!
//! These are the base (identifiable) parameters of both formulations: `physical` maps
//! links to (J0, μ, c3, m_lift, m_rad) and the `paper` one has c3 = 0 (so h = 0, J_a = J0 =
//! Iyy + 2 Izz, μ = m1 + m2 + m3); either is linear in its link masses and inertias through
//! these sums, but the individual link values are not separable from the motion (e.g. the
//! paper's Iyy and Izz only appear as Iyy + 2 Izz), so θ holds the sums. A point payload
//! m_p at the tool point changes μ, m_lift and m_rad by +m_p and leaves J_a and h unchanged
//! (see [`Dynamics::with_payload`]). The gravity constant g is known, not estimated.

use nalgebra::{SMatrix, SVector, Vector3};

use crate::model::Dynamics;

/// Number of parameters in θ.
pub const N_THETA: usize = 8;

/// θ as a vector.
pub type Theta = SVector<f64, N_THETA>;

/// The regressor Y (3 × 8).
pub type Regressor = SMatrix<f64, 3, N_THETA>;

/// Names of θ's entries, with their units (for reports and publishing).
pub const THETA_NAMES: [&str; N_THETA] = [
    "j_a_kg_m2",
    "h_kg_m",
    "mu_kg",
    "m_lift_kg",
    "m_rad_kg",
    "bias_theta1_n_m",
    "bias_d2_n",
    "bias_d3_n",
];

/// Indices of θ's entries.
pub mod idx {
    pub const J_A: usize = 0;
    pub const H: usize = 1;
    pub const MU: usize = 2;
    pub const M_LIFT: usize = 3;
    pub const M_RAD: usize = 4;
    pub const BIAS: usize = 5;
}

/// Whether θ_k is physically non-negative (an inertia or a mass); h and the biases are signed.
pub const THETA_NONNEGATIVE: [bool; N_THETA] = [true, false, true, true, true, false, false, false];

/// θ of a model (biases zero).
pub fn theta_of(d: &Dynamics) -> Theta {
    let mut t = Theta::zeros();
    t[idx::J_A] = d.j0 + d.mu * d.c3 * d.c3;
    t[idx::H] = d.mu * d.c3;
    t[idx::MU] = d.mu;
    t[idx::M_LIFT] = d.m_lift;
    t[idx::M_RAD] = d.m_rad;
    t
}

/// The model whose θ this is (biases ignored; needs μ > 0): c3 = h / μ, J0 = J_a − h² / μ.
pub fn dynamics_of(theta: &Theta, g: f64) -> Dynamics {
    let mu = theta[idx::MU];
    let c3 = theta[idx::H] / mu;
    Dynamics {
        j0: theta[idx::J_A] - theta[idx::H] * c3,
        mu,
        m_lift: theta[idx::M_LIFT],
        m_rad: theta[idx::M_RAD],
        c3,
        g,
        friction: crate::model::Friction::NONE,
    }
}

/// Y(q, q̇, v, a) such that Y θ = D(q) a + C(q, q̇) v + G(q) + b (see the module doc).
#[inline]
pub fn regressor(q: &Vector3<f64>, qd: &Vector3<f64>, v: &Vector3<f64>, a: &Vector3<f64>, g: f64) -> Regressor {
    let d3 = q[2];
    let w = qd[2] * v[0] + qd[0] * v[2];
    let c = -qd[0] * v[0];
    let mut y = Regressor::zeros();
    y[(0, 0)] = a[0];
    y[(0, 1)] = 2.0 * d3 * a[0] + w;
    y[(0, 2)] = d3 * (d3 * a[0] + w);
    y[(0, 5)] = 1.0;
    y[(1, 3)] = a[1] + g;
    y[(1, 6)] = 1.0;
    y[(2, 1)] = c;
    y[(2, 2)] = d3 * c;
    y[(2, 4)] = a[2];
    y[(2, 7)] = 1.0;
    y
}

/// The diagonal of D(q) for parameters θ: (J_a + 2 h d3 + μ d3², m_lift, m_rad).
#[inline]
pub fn mass_diagonal(theta: &Theta, q: &Vector3<f64>) -> Vector3<f64> {
    let d3 = q[2];
    Vector3::new(
        theta[idx::J_A] + d3 * (2.0 * theta[idx::H] + theta[idx::MU] * d3),
        theta[idx::M_LIFT],
        theta[idx::M_RAD],
    )
}

/// A box [lower, upper] on θ (bounds on the model error, and the adaptive mode's projection set).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ThetaBounds {
    pub lower: Theta,
    pub upper: Theta,
}

impl ThetaBounds {
    /// A box around a model: inertias and first moment within ±`rel` of the model's, the
    /// masses from (1 − rel) × model up to (1 + rel) × model + `payload_kg`, biases within
    /// ±`bias` (N·m, N, N). Lower bounds of masses and inertias are clamped at 0.
    pub fn around(d: &Dynamics, rel: f64, payload_kg: f64, bias: Vector3<f64>) -> Self {
        let t = theta_of(d);
        let mut lower = Theta::zeros();
        let mut upper = Theta::zeros();
        for k in 0..idx::BIAS {
            let (a, b) = (t[k] * (1.0 - rel), t[k] * (1.0 + rel));
            lower[k] = a.min(b);
            upper[k] = a.max(b);
            if THETA_NONNEGATIVE[k] {
                lower[k] = lower[k].max(0.0);
            }
        }
        for k in [idx::MU, idx::M_LIFT, idx::M_RAD] {
            upper[k] += payload_kg;
        }
        for i in 0..3 {
            lower[idx::BIAS + i] = -bias[i];
            upper[idx::BIAS + i] = bias[i];
        }
        Self { lower, upper }
    }

    /// Every bound finite, lower ≤ upper, masses and inertias ≥ 0. The message names
    /// `{prefix}.theta_min[k]` / `theta_max[k]` and the parameter.
    pub fn validate(&self, prefix: &str) -> Result<(), String> {
        for k in 0..N_THETA {
            let (lo, hi) = (self.lower[k], self.upper[k]);
            let name = THETA_NAMES[k];
            if !lo.is_finite() {
                return Err(format!("{prefix}.theta_min[{k}] ({name}) = {lo} is not finite"));
            }
            if !hi.is_finite() {
                return Err(format!("{prefix}.theta_max[{k}] ({name}) = {hi} is not finite"));
            }
            if lo > hi {
                return Err(format!(
                    "{prefix}.theta_min[{k}] ({name}) = {lo} is above theta_max = {hi}"
                ));
            }
            if THETA_NONNEGATIVE[k] && lo < 0.0 {
                return Err(format!(
                    "{prefix}.theta_min[{k}] ({name}) = {lo} is negative (a mass or inertia is >= 0)"
                ));
            }
        }
        Ok(())
    }

    /// The model's θ must lie inside (it is the initial estimate / the nominal point).
    pub fn check_contains(&self, theta: &Theta, prefix: &str) -> Result<(), String> {
        for k in 0..N_THETA {
            let name = THETA_NAMES[k];
            if theta[k] < self.lower[k] {
                return Err(format!(
                    "{prefix}.theta_min[{k}] ({name}) = {} is above the model's value {} (the bounds must contain the model)",
                    self.lower[k], theta[k]
                ));
            }
            if theta[k] > self.upper[k] {
                return Err(format!(
                    "{prefix}.theta_max[{k}] ({name}) = {} is below the model's value {} (the bounds must contain the model)",
                    self.upper[k], theta[k]
                ));
            }
        }
        Ok(())
    }

    /// θ clamped into the box (the Euclidean projection onto it).
    #[inline]
    pub fn project(&self, theta: &Theta) -> Theta {
        let mut t = *theta;
        for k in 0..N_THETA {
            t[k] = t[k].clamp(self.lower[k], self.upper[k]);
        }
        t
    }
}

/// Number of parameters identified from data: the five rigid-body base parameters
/// θ_0..θ_4 of [`Theta`] and the six friction coefficients (F_v,1..3, F_c,1..3).
pub const N_ID: usize = 11;

/// The identification parameter vector θ_id = (J_a, h, μ, m_lift, m_rad, F_v1, F_v2, F_v3,
/// F_c1, F_c2, F_c3).
pub type IdTheta = SVector<f64, N_ID>;

/// The identification regressor (3 × [`N_ID`]).
pub type IdRegressor = SMatrix<f64, 3, N_ID>;

/// Names of θ_id's entries, with their units.
pub const ID_NAMES: [&str; N_ID] = [
    "j_a_kg_m2",
    "h_kg_m",
    "mu_kg",
    "m_lift_kg",
    "m_rad_kg",
    "viscous_theta1_n_m_s_rad",
    "viscous_d2_n_s_m",
    "viscous_d3_n_s_m",
    "coulomb_theta1_n_m",
    "coulomb_d2_n",
    "coulomb_d3_n",
];

/// Which θ_id entries are physically ≥ 0 (all but h, the signed first moment).
pub const ID_NONNEGATIVE: [bool; N_ID] = [true, false, true, true, true, true, true, true, true, true, true];

/// First index of the friction coefficients in θ_id.
pub const ID_FRICTION: usize = idx::BIAS;

/// θ_id of a model: its base parameters and its friction.
pub fn id_theta_of(d: &Dynamics) -> IdTheta {
    let t = theta_of(d);
    let mut x = IdTheta::zeros();
    for k in 0..ID_FRICTION {
        x[k] = t[k];
    }
    for i in 0..3 {
        x[ID_FRICTION + i] = d.friction.viscous[i];
        x[ID_FRICTION + 3 + i] = d.friction.coulomb[i];
    }
    x
}

/// The model of θ_id (c3 = h / μ, J0 = J_a − h² / μ; needs μ > 0) with smoothing `epsilon`.
pub fn dynamics_of_id(x: &IdTheta, g: f64, epsilon: [f64; 3]) -> Dynamics {
    let mut t = Theta::zeros();
    for k in 0..ID_FRICTION {
        t[k] = x[k];
    }
    let mut d = dynamics_of(&t, g);
    d.friction = crate::model::Friction {
        viscous: [x[ID_FRICTION], x[ID_FRICTION + 1], x[ID_FRICTION + 2]],
        coulomb: [x[ID_FRICTION + 3], x[ID_FRICTION + 4], x[ID_FRICTION + 5]],
        epsilon,
    };
    d
}

/// Y_id(q, q̇, q̈) with Y_id θ_id = D(q) q̈ + C(q, q̇) q̇ + G(q) + τ_f(q̇): the first five
/// columns of [`regressor`] at v = q̇, a = q̈, then diag(q̇) and diag(tanh(q̇ ⊘ ε)).
#[inline]
pub fn id_regressor(
    q: &Vector3<f64>,
    qd: &Vector3<f64>,
    qdd: &Vector3<f64>,
    g: f64,
    epsilon: &[f64; 3],
) -> IdRegressor {
    let y = regressor(q, qd, qd, qdd, g);
    let mut out = IdRegressor::zeros();
    for r in 0..3 {
        for k in 0..ID_FRICTION {
            out[(r, k)] = y[(r, k)];
        }
        out[(r, ID_FRICTION + r)] = qd[r];
        out[(r, ID_FRICTION + 3 + r)] = (qd[r] / epsilon[r]).tanh();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Friction, ModelParams};

    #[test]
    fn friction_columns_reproduce_the_inverse_dynamics_with_friction() {
        let d = ModelParams::preset("physical")
            .unwrap()
            .dynamics()
            .with_payload(5.0)
            .with_friction(Friction {
                viscous: [0.5, 20.0, 10.0],
                coulomb: [0.3, 8.0, 4.0],
                epsilon: [0.01, 0.02, 0.03],
            });
        let x = id_theta_of(&d);
        for (q, qd, qdd) in [
            ([0.3, 0.5, 0.7], [0.4, -0.2, 0.3], [1.0, -2.0, 0.5]),
            ([-1.0, 0.1, 0.3], [-0.005, 0.01, -0.02], [0.0, 3.0, -1.0]),
        ] {
            let (q, qd, qdd) = (Vector3::from(q), Vector3::from(qd), Vector3::from(qdd));
            let tau = d.inverse(&q, &qd, &qdd);
            let y = id_regressor(&q, &qd, &qdd, d.g, &d.friction.epsilon) * x;
            assert!((y - tau).amax() < 1e-12 * (1.0 + tau.amax()), "{y} vs {tau}");
        }
        let back = dynamics_of_id(&x, d.g, d.friction.epsilon);
        for (a, b) in [
            (back.j0, d.j0),
            (back.mu, d.mu),
            (back.c3, d.c3),
            (back.m_lift, d.m_lift),
            (back.m_rad, d.m_rad),
        ] {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
        assert_eq!(back.friction, d.friction);
    }
}
