//! `robust` — fuzzy-PD computed torque plus a boundary-layer robust term (Spong-style, per
//! joint):
//!
//! u = D̂ a_nom + Ĉ q̇ + Ĝ + τ_r,  a_nom = q̈_d − K̂_P e − K̂_D ė,
//! τ_r,i = −ρ_i sat(σ_i / φ_i),  σ = ė + Λ e,
//! ρ_i = Σ_k |Y_ik(q, q̇, q̇, a_nom)| Δθ_k + D̂_ii η_i,  Δθ_k = max(θ̂_k − θ_min,k, θ_max,k − θ̂_k),
//!
//! θ̂ = the model's θ (biases 0); K̂_P (1/s²), K̂_D (1/s) scheduled as in `fuzzy_pd`, Λ in
//! 1/s, φ in rad/s, m/s, η in rad/s², m/s², τ_r and u in N·m, N, N. Since the dynamics are
//! linear in θ, the true arm obeys D q̈ = D a_nom + Δ + τ_r with
//! Δ = Y(q, q̇, q̇, a_nom)(θ̂ − θ), so per joint
//! ë_i + K̂_D ė_i + K̂_P e_i = (Δ_i + τ_r,i) / D_ii and |Δ_i| ≤ ρ_i − D̂_ii η_i whenever θ
//! lies in the declared box: the bound needs no division by (1 − α) as Spong's general one
//! does (D is diagonal, the robust term reaches each joint through 1/D_ii > 0). Outside the
//! boundary layer σ_i (Δ_i + τ_r,i) ≤ −D̂_ii η_i |σ_i| (σ is Spong's Bᵀ P x for a P > 0
//! when 0 < Λ < K_D and the gains are fixed; with scheduled gains this is a design rule,
//! not a proof). At rest inside the layer 0 = −D_ii K̂_P e_i + Δ_i − ρ_i Λ_i e_i / φ_i, so
//! |e_i| = |Δ_i| / (D_ii K̂_P,i + ρ_i Λ_i / φ_i) < φ_i / Λ_i: the ultimate bound.
//!
//! Stateless; a switch into it is made bumpless by the decaying [`Bumpless`] offset.

use nalgebra::Vector3;

use super::common::{computed_torque, outer_loop, Bumpless};
use super::{Command, Context, Step};
use crate::control::gains::{RobustGains, RobustParams};
use crate::control::regressor::{regressor, Theta, ThetaBounds, N_THETA};

/// Δθ_k = max(θ̂_k − θ_min,k, θ_max,k − θ̂_k, 0): how far the true θ may lie from the
/// model's `theta0` (precomputed per configuration).
pub fn delta_theta(bounds: &ThetaBounds, theta0: &Theta) -> Theta {
    let mut dtheta = Theta::zeros();
    for k in 0..N_THETA {
        dtheta[k] = (theta0[k] - bounds.lower[k]).max(bounds.upper[k] - theta0[k]).max(0.0);
    }
    dtheta
}

/// One step of the `robust` law; `dtheta` from [`delta_theta`].
#[inline]
pub fn step(cx: &Context, g: &RobustGains, dtheta: &Theta, bumpless: &mut Bumpless, s: &Step) -> Command {
    let k = cx.scheduler.schedule(&g.pd, &s.e, &s.ed);
    let a_nom = outer_loop(&s.reference.acceleration, &k.kp, &k.kd, &s.e, &s.ed);
    let sliding = s.ed + g.robust.lambda.component_mul(&s.e);
    let robust_effort = robust_term(cx, &g.robust, dtheta, &a_nom, &sliding, s);
    let mut u = computed_torque(cx.model, &s.q, &s.qd, &a_nom) + robust_effort;
    u += bumpless.offset(&u, s.dt);
    Command {
        sliding,
        robust_effort,
        ..Command::of(s, &k, u, cx.limit(&u))
    }
}

/// τ_r,i = −ρ_i sat(σ_i / φ_i) (0 where σ_i / φ_i is not finite).
#[inline]
fn robust_term(
    cx: &Context,
    r: &RobustParams,
    dtheta: &Theta,
    a_nom: &Vector3<f64>,
    sliding: &Vector3<f64>,
    s: &Step,
) -> Vector3<f64> {
    let y = regressor(&s.q, &s.qd, &s.qd, a_nom, cx.model.g);
    let dm = cx.model.mass_diagonal(&s.q);
    let bound = y.abs() * dtheta;
    let mut tau = Vector3::zeros();
    for i in 0..3 {
        let rho = bound[i] + dm[i] * r.margin[i];
        let x = (sliding[i] / r.boundary_layer[i]).clamp(-1.0, 1.0);
        tau[i] = if x.is_finite() { -rho * x } else { 0.0 };
    }
    tau
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::gains::FuzzyPdGains;
    use crate::control::laws::test_support::{at, close, inverse_dynamics, model, off_reference, scheduler};
    use crate::control::regressor::theta_of;

    /// ρ from the regressor's rows written out (module doc of `regressor`, v = q̇, a = a_nom):
    /// Y0 = (a1, 2 d3 a1 + w, d3² a1 + d3 w, 0, 0, 1, 0, 0) with w = 2 ḋ3 θ̇1,
    /// Y1 = (0, 0, 0, a2 + g, 0, 0, 1, 0), Y2 = (0, −θ̇1², −d3 θ̇1², 0, a3, 0, 0, 1).
    #[test]
    fn robust_term_is_minus_rho_times_the_saturated_sliding_variable() {
        let (d, sch) = (model(), scheduler());
        let cx = Context {
            model: &d,
            scheduler: &sch,
            effort_limit: None,
        };
        let theta0 = theta_of(&d);
        let lo = Theta::from([0.1, 0.02, 0.3, 0.5, 0.4, 1.0, 2.0, 3.0]);
        let hi = Theta::from([0.2, 0.01, 0.1, 1.5, 0.2, 2.0, 1.0, 0.5]);
        let bounds = ThetaBounds {
            lower: theta0 - lo,
            upper: theta0 + hi,
        };
        let dth = delta_theta(&bounds, &theta0);
        assert!(dth
            .iter()
            .zip(lo.iter().zip(hi.iter()))
            .all(|(v, (a, b))| (v - a.max(*b)).abs() < 1e-12));
        let mut g = RobustGains {
            pd: FuzzyPdGains {
                kp_base: Vector3::new(100.0, 80.0, 60.0),
                kp_reg: Vector3::zeros(),
                kd_base: Vector3::new(20.0, 18.0, 16.0),
                kd_reg: Vector3::zeros(),
            },
            robust: RobustParams {
                lambda: Vector3::new(20.0, 10.0, 5.0),
                boundary_layer: Vector3::repeat(100.0),
                margin: Vector3::new(0.5, 0.7, 0.9),
                bounds,
            },
        };
        let s = at(off_reference());
        let a = s.reference.acceleration - g.pd.kp_base.component_mul(&s.e) - g.pd.kd_base.component_mul(&s.ed);
        let (q, qd) = (s.q, s.qd);
        let (d3, w) = (q[2], 2.0 * qd[2] * qd[0]);
        let c = -qd[0] * qd[0];
        let rows = [
            [
                a[0],
                2.0 * d3 * a[0] + w,
                d3 * d3 * a[0] + d3 * w,
                0.0,
                0.0,
                1.0,
                0.0,
                0.0,
            ],
            [0.0, 0.0, 0.0, a[1] + d.g, 0.0, 0.0, 1.0, 0.0],
            [0.0, c, d3 * c, 0.0, a[2], 0.0, 0.0, 1.0],
        ];
        let dm = d.mass_diagonal(&q);
        let rho = Vector3::from_fn(|i, _| {
            rows[i].iter().zip(dth.iter()).map(|(y, t)| y.abs() * t).sum::<f64>() + dm[i] * g.robust.margin[i]
        });
        let sigma = s.ed + g.robust.lambda.component_mul(&s.e);
        // inside the boundary layer: τ_r = −ρ σ / φ
        let out = step(&cx, &g, &dth, &mut Bumpless::fresh(), &s);
        let tau = -rho.component_mul(&sigma) / 100.0;
        assert!(close(&out.sliding, &sigma) && close(&out.robust_effort, &tau));
        assert!(close(&out.effort, &(inverse_dynamics(&d, &q, &qd, &a) + tau)));
        // far outside it: τ_r = −ρ sign(σ)
        g.robust.boundary_layer = Vector3::repeat(1e-9);
        let out = step(&cx, &g, &dth, &mut Bumpless::fresh(), &s);
        let tau = -rho.component_mul(&sigma.map(f64::signum));
        assert!(close(&out.robust_effort, &tau));
    }
}
