//! `fuzzy_direct` — fuzzy-scheduled PD with gravity compensation only, no inverse dynamics:
//!
//! u = −K̂_P e − K̂_D ė + Ĝ(q) (+ the decaying bumpless offset)
//!
//! with K̂_P, K̂_D scheduled as in `fuzzy_pd` ([`super::schedule`]) but in effort units:
//! N·m/rad, N/m, N/m and N·m·s/rad, N·s/m, N·s/m; u in N·m, N, N.

use super::common::Bumpless;
use super::{Command, Context, Step};
use crate::control::gains::FuzzyPdGains;

/// One step of the `fuzzy_direct` law.
#[inline]
pub fn step(cx: &Context, g: &FuzzyPdGains, bumpless: &mut Bumpless, s: &Step) -> Command {
    let k = cx.scheduler.schedule(g, &s.e, &s.ed);
    let mut u = -k.kp.component_mul(&s.e) - k.kd.component_mul(&s.ed) + cx.model.gravity(&s.q);
    u += bumpless.offset(&u, s.dt);
    Command::of(s, &k, u, cx.limit(&u))
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::control::laws::schedule::SchedulerConfig;
    use crate::control::laws::test_support::{at, close, model, off_reference, scheduler};

    #[test]
    fn pd_in_effort_units_plus_gravity_and_bumpless_from_the_last_effort() {
        let (d, sch) = (model(), scheduler());
        let cx = Context {
            model: &d,
            scheduler: &sch,
            effort_limit: None,
        };
        let g = FuzzyPdGains {
            kp_base: Vector3::new(150.0, 1000.0, 500.0),
            kp_reg: Vector3::new(150.0, 1000.0, 500.0),
            kd_base: Vector3::new(30.0, 150.0, 80.0),
            kd_reg: Vector3::new(5.0, 10.0, 10.0),
        };
        let s = at(off_reference());
        let scale = SchedulerConfig::default().error_scale;
        let w = s.e.zip_map(&scale, |e, big_e| 0.5 + 0.5 * (e / big_e).abs());
        let kp = g.kp_base + g.kp_reg.component_mul(&w);
        let kd = g.kd_base + g.kd_reg.component_mul(&w);
        let u = -kp.component_mul(&s.e) - kd.component_mul(&s.ed) + Vector3::new(0.0, d.m_lift * d.g, 0.0);
        let mut b = Bumpless::fresh();
        let c = step(&cx, &g, &mut b, &s);
        assert!(close(&c.effort, &u));
        // a pending transfer sends the last effort instead, and the offset decays
        b.last_effort = Some(Vector3::new(1.0, 2.0, 3.0));
        b.arm(true);
        let c = step(&cx, &g, &mut b, &s);
        assert!(close(&c.effort, &Vector3::new(1.0, 2.0, 3.0)));
        let c = step(&cx, &g, &mut b, &s);
        let decay = (-s.dt / crate::control::BUMPLESS_DECAY_S).exp();
        assert!(close(&c.effort, &(u + (Vector3::new(1.0, 2.0, 3.0) - u) * decay)));
    }
}
