//! `adaptive` — Slotine–Li adaptive inverse dynamics with the regressor of
//! [`crate::control::regressor`]:
//!
//! q̇_r = q̇_d − Λ e,  q̈_r = q̈_d − Λ ė,  s = ė + Λ e,
//! u = Y(q, q̇, q̇_r, q̈_r) θ̂ + τ̂_f(q̇) − K_D s (τ̂_f: the model's friction, not adapted),  θ̂̇ = −Γ Yᵀ s, projected onto the box [θ_min, θ_max],
//!
//! Λ in 1/s, K_D in N·m·s/rad, N·s/m, N·s/m, Γ diagonal in θ_k² / (J s), u in N·m, N, N.
//! (The u = Y θ̂ + K_D s holds for s = q̇_r − q̇; with s = ė + Λ e the damping term
//! is −K_D s.) V = ½ sᵀ D s + ½ θ̃ᵀ Γ⁻¹ θ̃ has V̇ = −sᵀ K_D s ≤ 0 (Ḋ − 2C skew), and the
//! projection only removes components that would increase θ̃ᵀ Γ⁻¹ θ̃ when θ is inside the
//! box. Under saturation the Lyapunov argument does not hold: a saturated joint's s_i does
//! not drive the estimates (its rows of Y are left out of Yᵀ s that step). The estimate of
//! this step is used first, then advanced by forward Euler over `dt`.
//!
//! Bumpless: on a pending transfer the bias estimates b̂_i (whose columns of Y are 1)
//! absorb u_prev,i − u_i within their bounds; what is left decays as the [`Bumpless`] offset.

use nalgebra::Vector3;

use super::common::Bumpless;
use super::schedule::Scheduled;
use super::{Command, Context, Step};
use crate::control::gains::AdaptiveGains;
use crate::control::regressor::{idx, regressor, Regressor, Theta, N_THETA, THETA_NAMES};

/// The parameter estimates of the adaptive mode, for publishing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimates {
    pub names: [&'static str; N_THETA],
    pub values: [f64; N_THETA],
    pub lower: [f64; N_THETA],
    pub upper: [f64; N_THETA],
}

impl Estimates {
    /// θ̂ with the names of its entries and the projection box of `g`.
    pub fn of(g: &AdaptiveGains, theta_hat: &Theta) -> Self {
        Estimates {
            names: THETA_NAMES,
            values: (*theta_hat).into(),
            lower: g.bounds.lower.into(),
            upper: g.bounds.upper.into(),
        }
    }
}

/// One step of the `adaptive` law; `theta_hat` is θ̂, advanced by this step.
#[inline]
pub fn step(cx: &Context, g: &AdaptiveGains, theta_hat: &mut Theta, bumpless: &mut Bumpless, s: &Step) -> Command {
    let qr_d = s.reference.velocity - g.lambda.component_mul(&s.e);
    let qr_dd = s.reference.acceleration - g.lambda.component_mul(&s.ed);
    let sliding = s.ed + g.lambda.component_mul(&s.e);
    let y = regressor(&s.q, &s.qd, &qr_d, &qr_dd, cx.model.g);
    // the model's friction is known, not adapted: compensated as it is
    let damping = g.kd.component_mul(&sliding) - cx.model.friction.force(&s.qd);
    let mut u = y * *theta_hat - damping;
    if let Some(prev) = bumpless.pending_from() {
        // the bias columns of Y are 1: b̂_i absorbs u_prev,i − u_i
        for i in 0..3 {
            let k = idx::BIAS + i;
            let b = theta_hat[k] + (prev[i] - u[i]);
            if b.is_finite() {
                theta_hat[k] = b.clamp(g.bounds.lower[k], g.bounds.upper[k]);
            }
        }
        u = y * *theta_hat - damping;
    }
    // what the bias bounds could not absorb decays as an offset
    u += bumpless.offset(&u, s.dt);
    let (effort, sat) = cx.limit(&u);
    adapt(g, theta_hat, &y, &sliding, &sat, s.dt);
    Command {
        sliding,
        ..Command::of(s, &Scheduled::fixed(Vector3::zeros(), g.kd), u, (effort, sat))
    }
}

/// θ̂ ← Π(θ̂ − dt Γ Yᵀ s), a saturated joint's s_i left out; kept if the result is not finite.
#[inline]
fn adapt(g: &AdaptiveGains, theta_hat: &mut Theta, y: &Regressor, sliding: &Vector3<f64>, sat: &[bool; 3], dt: f64) {
    let mut s_used = *sliding;
    for i in 0..3 {
        if sat[i] {
            s_used[i] = 0.0;
        }
    }
    let grad = y.tr_mul(&s_used);
    let next = g.bounds.project(&(*theta_hat - (g.gamma.component_mul(&grad)) * dt));
    if next.iter().all(|v| v.is_finite()) {
        *theta_hat = next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::laws::test_support::{at, close, model, off_reference, scheduler};
    use crate::control::regressor::{theta_of, ThetaBounds};

    /// With θ̂ = the model's θ, Y θ̂ = D(q) q̈_r + C(q, q̇) q̇_r + G(q) (C in Christoffel form);
    /// the bias estimates, whose columns of Y are 1, move by −dt Γ_k s_i.
    #[test]
    fn slotine_li_effort_and_bias_adaptation() {
        let (d, sch) = (model(), scheduler());
        let cx = Context {
            model: &d,
            scheduler: &sch,
            effort_limit: None,
        };
        let mut gamma = Theta::zeros();
        for i in 0..3 {
            gamma[idx::BIAS + i] = [100.0, 200.0, 300.0][i];
        }
        let g = AdaptiveGains {
            lambda: Vector3::new(15.0, 10.0, 5.0),
            kd: Vector3::new(60.0, 250.0, 150.0),
            gamma,
            bounds: ThetaBounds::around(&d, 0.5, 10.0, Vector3::new(20.0, 50.0, 30.0)),
        };
        let s = at(off_reference());
        let mut theta_hat = theta_of(&d);
        let c = step(&cx, &g, &mut theta_hat, &mut Bumpless::fresh(), &s);
        let sl = s.ed + g.lambda.component_mul(&s.e);
        let qr_d = s.reference.velocity - g.lambda.component_mul(&s.e);
        let qr_dd = s.reference.acceleration - g.lambda.component_mul(&s.ed);
        let u = d.mass_matrix(&s.q) * qr_dd + d.coriolis_matrix(&s.q, &s.qd) * qr_d + d.gravity(&s.q)
            - g.kd.component_mul(&sl);
        assert!(close(&c.effort, &u));
        assert_eq!((c.sliding, c.kp, c.kd), (sl, Vector3::zeros(), g.kd));
        let mut expected = theta_of(&d);
        for i in 0..3 {
            expected[idx::BIAS + i] -= s.dt * gamma[idx::BIAS + i] * sl[i];
        }
        assert!((theta_hat - expected).amax() < 1e-12, "{theta_hat:?}");
        let e = Estimates::of(&g, &theta_hat);
        assert_eq!((e.names, e.values[idx::BIAS]), (THETA_NAMES, theta_hat[idx::BIAS]));
    }

    /// A saturated joint's s_i does not drive the estimates.
    #[test]
    fn saturated_joint_is_left_out_of_the_adaptation() {
        let (d, sch) = (model(), scheduler());
        let l = Vector3::new(1e6, 1.0, 1e6);
        let cx = Context {
            model: &d,
            scheduler: &sch,
            effort_limit: Some(&l),
        };
        let g = AdaptiveGains {
            lambda: Vector3::repeat(10.0),
            kd: Vector3::repeat(50.0),
            gamma: Theta::repeat(100.0),
            bounds: ThetaBounds::around(&d, 0.5, 10.0, Vector3::new(20.0, 50.0, 30.0)),
        };
        let s = at(off_reference());
        let theta0 = theta_of(&d);
        let mut theta_hat = theta0;
        let c = step(&cx, &g, &mut theta_hat, &mut Bumpless::fresh(), &s);
        assert_eq!(c.saturated, [false, true, false]);
        // joint 2 (d2) alone drives m_lift and b2
        assert_eq!(theta_hat[idx::M_LIFT], theta0[idx::M_LIFT]);
        assert_eq!(theta_hat[idx::BIAS + 1], theta0[idx::BIAS + 1]);
        assert_ne!(theta_hat[idx::BIAS], theta0[idx::BIAS]);
    }
}
