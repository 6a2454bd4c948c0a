//! `pd` — computed torque with fixed gains (paper eqs. 10–15):
//!
//! u = D̂(q) a_q + Ĉ(q, q̇) q̇ + Ĝ(q),  a_q = q̈_d − K_P e − K_D ė,
//!
//! K_P in 1/s², K_D in 1/s per joint, u in N·m, N, N. With an exact model the closed loop
//! obeys ë + K_D ė + K_P e = 0 per joint. Static: `dt` is not used.

use super::common::{computed_torque, outer_loop};
use super::schedule::Scheduled;
use super::{Command, Context, Step};
use crate::control::gains::PdGains;

/// One step of the `pd` law.
#[inline]
pub fn step(cx: &Context, g: &PdGains, s: &Step) -> Command {
    let a_q = outer_loop(&s.reference.acceleration, &g.kp, &g.kd, &s.e, &s.ed);
    let u = computed_torque(cx.model, &s.q, &s.qd, &a_q);
    Command::of(s, &Scheduled::fixed(g.kp, g.kd), u, cx.limit(&u))
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::control::laws::test_support::{
        at, close, inverse_dynamics, model, model_with_friction, off_reference, scheduler,
    };
    use crate::control::laws::Reference;

    #[test]
    fn a_model_with_friction_compensates_it_in_the_feedforward() {
        let (d, sch) = (model_with_friction(), scheduler());
        let cx = Context {
            model: &d,
            scheduler: &sch,
            effort_limit: None,
        };
        let g = PdGains {
            kp: Vector3::new(50.0, 30.0, 40.0),
            kd: Vector3::new(14.0, 10.0, 12.0),
        };
        let s = at(off_reference());
        let c = step(&cx, &g, &s);
        let a = s.reference.acceleration - g.kp.component_mul(&s.e) - g.kd.component_mul(&s.ed);
        let with = inverse_dynamics(&d, &s.q, &s.qd, &a);
        assert!(close(&c.effort, &with));
        // the friction term is there: q̇ = (0.4, −0.2, 0.3) gives 0.5·0.4 + 0.3·tanh(40) on θ1 …
        let without = inverse_dynamics(&model(), &s.q, &s.qd, &a);
        let f = with - without;
        assert!((f[0] - (0.2 + 0.3 * 40f64.tanh())).abs() < 1e-12, "{f}");
        assert!((f[1] - (-4.0 - 8.0 * 20f64.tanh())).abs() < 1e-12, "{f}");
    }

    #[test]
    fn zero_error_gives_the_inverse_dynamics_feedforward_and_errors_feed_back_through_d() {
        let (d, sch) = (model(), scheduler());
        let cx = Context {
            model: &d,
            scheduler: &sch,
            effort_limit: None,
        };
        let g = PdGains {
            kp: Vector3::new(50.0, 30.0, 40.0),
            kd: Vector3::new(14.0, 10.0, 12.0),
        };
        // on the reference: u = D(q) q̈_d + C(q, q̇) q̇ + G(q), whatever the gains
        let here = at(Reference::default());
        let r = Reference {
            position: here.q,
            velocity: here.qd,
            acceleration: Vector3::new(1.0, -2.0, 0.5),
        };
        let s = at(r);
        let c = step(&cx, &g, &s);
        assert_eq!((c.error, c.error_rate), (Vector3::zeros(), Vector3::zeros()));
        assert!(close(&c.effort, &inverse_dynamics(&d, &s.q, &s.qd, &r.acceleration)));
        // off it: a_q = q̈_d − K_P e − K_D ė
        let s = at(off_reference());
        let c = step(&cx, &g, &s);
        let a = s.reference.acceleration - g.kp.component_mul(&s.e) - g.kd.component_mul(&s.ed);
        assert!(close(&c.effort, &inverse_dynamics(&d, &s.q, &s.qd, &a)));
        assert_eq!(
            (c.kp, c.kd, c.dw1, c.dw2),
            (g.kp, g.kd, Vector3::zeros(), Vector3::zeros())
        );
        assert_eq!(c.saturated, [false; 3]);
        // and clamped to a limit (joint 2 carries the lift's weight, m_lift g > 1 N)
        let l = Vector3::repeat(1.0);
        let limited = Context {
            effort_limit: Some(&l),
            ..cx
        };
        let c = step(&limited, &g, &s);
        assert_eq!(c.effort[1], 1.0);
        assert!(c.saturated[1]);
        assert!(close(&c.effort_unsaturated, &inverse_dynamics(&d, &s.q, &s.qd, &a)));
    }
}
