//! `fuzzy_pid` — fuzzy-PD computed torque plus integral action:
//!
//! a = q̈_d − K̂_P e − K̂_D ė − K_I z,  z = ∫ e dt,  u = D̂ a + Ĉ q̇ + Ĝ,
//!
//! K̂_P (1/s²), K̂_D (1/s) scheduled as in `fuzzy_pd`, K_I in 1/s³, z in rad·s, m·s, u in
//! N·m, N, N. (The a = q̈_d + K̂_D ė + K̂_P e + K_I ∫e is the same law written with
//! e = q_d − q.) With an exact model the error obeys the linear third-order ODE
//! z⃛ + K_D z̈ + K_P ż + K_I z = 0 per joint. Anti-windup: z_i is not advanced when joint i's
//! actuator is saturated and the advance would push it further into the limit
//! (conditional integration), and |z_i| ≤ `integral_limit_i` (rad·s, m·s) always. The
//! integral of this step is used first, then advanced by forward Euler over `dt`.
//!
//! Bumpless: on a pending transfer z is set so that D̂ (−K_I z) absorbs u_pd − u_prev
//! (where K_I > 0, within the integral limit); what is left decays as the
//! [`Bumpless`] offset.

use nalgebra::Vector3;

use super::common::{computed_torque, outer_loop, Bumpless};
use super::{Command, Context, Step};
use crate::control::gains::FuzzyPidGains;

/// One step of the `fuzzy_pid` law; `integral` is z, advanced by this step.
#[inline]
pub fn step(
    cx: &Context,
    g: &FuzzyPidGains,
    integral: &mut Vector3<f64>,
    bumpless: &mut Bumpless,
    s: &Step,
) -> Command {
    let k = cx.scheduler.schedule(&g.pd, &s.e, &s.ed);
    let a_pd = outer_loop(&s.reference.acceleration, &k.kp, &k.kd, &s.e, &s.ed);
    if let Some(prev) = bumpless.pending_from() {
        absorb(cx, g, &a_pd, &prev, integral, s);
    }
    let z = *integral;
    let a_q = a_pd - g.ki.component_mul(&z);
    let mut u = computed_torque(cx.model, &s.q, &s.qd, &a_q);
    // what the integral could not absorb (its limit) decays as an offset
    u += bumpless.offset(&u, s.dt);
    let (effort, sat) = cx.limit(&u);
    integrate(g, integral, &u, &sat, s);
    Command {
        integral: z,
        ..Command::of(s, &k, u, (effort, sat))
    }
}

/// The bumpless transfer: u = u_pd − D̂ K_I z  =>  z = (u_pd − u_prev) / (D̂ K_I), clamped
/// to the limit, per joint with K_I > 0 (0 otherwise; left alone if not finite).
#[inline]
fn absorb(
    cx: &Context,
    g: &FuzzyPidGains,
    a_pd: &Vector3<f64>,
    prev: &Vector3<f64>,
    integral: &mut Vector3<f64>,
    s: &Step,
) {
    let dm = cx.model.mass_diagonal(&s.q);
    let u_pd = computed_torque(cx.model, &s.q, &s.qd, a_pd);
    for i in 0..3 {
        let z = if g.ki[i] > 0.0 {
            (u_pd[i] - prev[i]) / (dm[i] * g.ki[i])
        } else {
            0.0
        };
        if z.is_finite() {
            integral[i] = z.clamp(-g.integral_limit[i], g.integral_limit[i]);
        }
    }
}

/// Conditional integration: z_i += e_i dt changes u_i by −D̂_ii K_I,i e_i dt; skipped when
/// that pushes a saturated actuator further into its limit; |z_i| ≤ the integral limit.
#[inline]
fn integrate(g: &FuzzyPidGains, integral: &mut Vector3<f64>, u: &Vector3<f64>, sat: &[bool; 3], s: &Step) {
    for i in 0..3 {
        let dz = s.e[i] * s.dt;
        if !dz.is_finite() {
            continue;
        }
        let push = -dz; // sign of the change of u_i (D̂_ii K_I,i ≥ 0)
        if sat[i] && ((u[i] > 0.0 && push > 0.0) || (u[i] < 0.0 && push < 0.0)) {
            continue;
        }
        let lim = g.integral_limit[i];
        integral[i] = (integral[i] + dz).clamp(-lim, lim);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::gains::FuzzyPdGains;
    use crate::control::laws::test_support::{at, close, inverse_dynamics, model, off_reference, scheduler};

    fn gains() -> FuzzyPidGains {
        FuzzyPidGains {
            pd: FuzzyPdGains {
                kp_base: Vector3::repeat(600.0),
                kp_reg: Vector3::zeros(),
                kd_base: Vector3::repeat(50.0),
                kd_reg: Vector3::zeros(),
            },
            ki: Vector3::new(6000.0, 3000.0, 1000.0),
            integral_limit: Vector3::new(1.0, 1.0, 1.0),
        }
    }

    /// u = D (q̈_d − K_P e − K_D ė − K_I z) + C q̇ + G with this step's z, then z += e dt.
    #[test]
    fn integral_enters_the_outer_loop_and_advances_by_e_dt() {
        let (d, sch) = (model(), scheduler());
        let cx = Context {
            model: &d,
            scheduler: &sch,
            effort_limit: None,
        };
        let g = gains();
        let s = at(off_reference());
        let z0 = Vector3::new(1e-3, -2e-3, 3e-4);
        let mut z = z0;
        let mut b = Bumpless::fresh();
        let c = step(&cx, &g, &mut z, &mut b, &s);
        let a = s.reference.acceleration
            - g.pd.kp_base.component_mul(&s.e)
            - g.pd.kd_base.component_mul(&s.ed)
            - g.ki.component_mul(&z0);
        assert!(close(&c.effort, &inverse_dynamics(&d, &s.q, &s.qd, &a)));
        assert_eq!(c.integral, z0);
        assert!(close(&z, &(z0 + s.e * s.dt)));
    }

    /// Joint 2 saturated at +limit with e_2 < 0 (the advance would raise u_2 further): z_2
    /// stays; the others advance; the limit caps |z|.
    #[test]
    fn conditional_integration_and_the_integral_limit() {
        let (d, sch) = (model(), scheduler());
        let l = Vector3::new(1e6, 1.0, 1e6);
        let cx = Context {
            model: &d,
            scheduler: &sch,
            effort_limit: Some(&l),
        };
        let mut g = gains();
        g.integral_limit[2] = 1e-6;
        let s = at(off_reference());
        assert!(s.e[1] < 0.0);
        let mut z = Vector3::zeros();
        let c = step(&cx, &g, &mut z, &mut Bumpless::fresh(), &s);
        assert_eq!(c.saturated, [false, true, false]);
        assert!(c.effort_unsaturated[1] > 1.0);
        assert_eq!(z, Vector3::new(s.e[0] * s.dt, 0.0, 1e-6));
    }

    /// A pending transfer sets z so that the first step sends u_prev exactly.
    #[test]
    fn bumpless_transfer_goes_into_the_integral() {
        let (d, sch) = (model(), scheduler());
        let cx = Context {
            model: &d,
            scheduler: &sch,
            effort_limit: None,
        };
        let g = gains();
        let s = at(off_reference());
        let mut z = Vector3::zeros();
        let mut b = Bumpless::fresh();
        let (mut z_probe, mut b_probe) = (z, b);
        let u0 = step(&cx, &g, &mut z_probe, &mut b_probe, &s).effort;
        let prev = u0 + Vector3::new(-0.5, 2.0, 1.0);
        b.last_effort = Some(prev);
        b.arm(true);
        let c = step(&cx, &g, &mut z, &mut b, &s);
        assert!(close(&c.effort, &prev));
        assert!(b.offset.amax() < 1e-9, "all of it absorbed by z: {:?}", b.offset);
        let dm = d.mass_diagonal(&s.q);
        assert!(close(&c.integral, &(u0 - prev).component_div(&dm.component_mul(&g.ki))));
    }
}
