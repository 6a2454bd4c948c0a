//! `fuzzy_pd` — computed torque with fuzzy-scheduled gains (paper eqs. 10–17):
//!
//! u = D̂(q) a_q + Ĉ(q, q̇) q̇ + Ĝ(q),  a_q = q̈_d − K̂_P e − K̂_D ė,
//! K̂_P = K_P^b + K_P^r ΔW1(e / E),  K̂_D = K_D^b + K_D^r ΔW2(·)
//!
//! per joint (see [`super::schedule`]); K̂_P in 1/s², K̂_D in 1/s, u in N·m, N, N. Static:
//! `dt` is not used.

use super::common::{computed_torque, outer_loop};
use super::{Command, Context, Step};
use crate::control::gains::FuzzyPdGains;

/// One step of the `fuzzy_pd` law.
#[inline]
pub fn step(cx: &Context, g: &FuzzyPdGains, s: &Step) -> Command {
    let k = cx.scheduler.schedule(g, &s.e, &s.ed);
    let a_q = outer_loop(&s.reference.acceleration, &k.kp, &k.kd, &s.e, &s.ed);
    let u = computed_torque(cx.model, &s.q, &s.qd, &a_q);
    Command::of(s, &k, u, cx.limit(&u))
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::control::laws::schedule::SchedulerConfig;
    use crate::control::laws::test_support::{at, close, inverse_dynamics, model, off_reference, scheduler};

    /// Inside the breakpoints the paper scheduler is ΔW(x) = 1 − 0.5 (1 − |x|) with
    /// x = e / E, for both gains by default.
    #[test]
    fn scheduled_gains_enter_the_computed_torque_law() {
        let (d, sch) = (model(), scheduler());
        let cx = Context {
            model: &d,
            scheduler: &sch,
            effort_limit: None,
        };
        let g = FuzzyPdGains {
            kp_base: Vector3::new(100.0, 80.0, 60.0),
            kp_reg: Vector3::new(100.0, 90.0, 80.0),
            kd_base: Vector3::new(20.0, 18.0, 16.0),
            kd_reg: Vector3::new(2.0, 3.0, 4.0),
        };
        let s = at(off_reference());
        let c = step(&cx, &g, &s);
        let scale = SchedulerConfig::default().error_scale;
        let w = s.e.zip_map(&scale, |e, big_e| 0.5 + 0.5 * (e / big_e).abs());
        let kp = g.kp_base + g.kp_reg.component_mul(&w);
        let kd = g.kd_base + g.kd_reg.component_mul(&w);
        assert!(close(&c.kp, &kp) && close(&c.kd, &kd) && close(&c.dw1, &w) && close(&c.dw2, &w));
        let a = s.reference.acceleration - kp.component_mul(&s.e) - kd.component_mul(&s.ed);
        assert!(close(&c.effort, &inverse_dynamics(&d, &s.q, &s.qd, &a)));
    }
}
