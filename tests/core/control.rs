//! The fuzzy engine and the controller step against closed forms.

use crate::common::physical;
use nalgebra::Vector3;
use rpp_control::control::fuzzy::{FuzzySet, FuzzySystem, MembershipFn, Rule};
use rpp_control::control::{Controller, ControllerConfig, FuzzyPdGains, Gains, PdGains, Reference, SchedulerConfig};
use rpp_control::model::JointState;

fn mu_z(x: f64) -> f64 {
    (1.0 - x.abs()).max(0.0)
}

#[test]
fn paper_scheduler_equals_one_minus_half_mu_z() {
    let f = FuzzySystem::paper_scheduler(1.0, 1.0, 0.5).unwrap();
    let mut x = -3.0;
    while x <= 3.0 {
        let expect = 1.0 - 0.5 * mu_z(x);
        assert!(
            (f.evaluate(&[x]) - expect).abs() < 1e-12,
            "x = {x}: {} vs {expect}",
            f.evaluate(&[x])
        );
        x += 0.01;
    }
    assert_eq!(f.evaluate(&[0.0]), 0.5);
    assert_eq!(f.evaluate(&[1e9]), 1.0);
    assert_eq!(f.evaluate(&[-1e9]), 1.0);
    // wider sets: breakpoints at +-2
    let g = FuzzySystem::paper_scheduler(2.0, 1.0, 0.5).unwrap();
    assert!((g.evaluate(&[1.0]) - (1.0 - 0.5 * 0.5)).abs() < 1e-12);
}

#[test]
fn two_input_rule_table_matches_hand_computation() {
    // Inputs x1 (sets N: tri(-2,-1,0), P: tri(0,1,2)) and x2 (sets S: trap(-inf,-inf,0,1), B: trap(0,1,inf,inf)).
    // Rules: (N,S)->-1, (N,B)->2, (P,S)->3, (P,B)->-4, (any, B)->10.
    let tri = |l, p, r| MembershipFn::Triangle {
        left: l,
        peak: p,
        right: r,
    };
    let inf = f64::INFINITY;
    let inputs = vec![
        vec![
            FuzzySet {
                name: "N".into(),
                membership: tri(-2.0, -1.0, 0.0),
            },
            FuzzySet {
                name: "P".into(),
                membership: tri(0.0, 1.0, 2.0),
            },
        ],
        vec![
            FuzzySet {
                name: "S".into(),
                membership: MembershipFn::Trapezoid {
                    a: -inf,
                    b: -inf,
                    c: 0.0,
                    d: 1.0,
                },
            },
            FuzzySet {
                name: "B".into(),
                membership: MembershipFn::Trapezoid {
                    a: 0.0,
                    b: 1.0,
                    c: inf,
                    d: inf,
                },
            },
        ],
    ];
    let r = |a: Option<u8>, b: Option<u8>, y: f64| Rule {
        antecedent: [a, b, None, None],
        output: y,
    };
    let rules = vec![
        r(Some(0), Some(0), -1.0),
        r(Some(0), Some(1), 2.0),
        r(Some(1), Some(0), 3.0),
        r(Some(1), Some(1), -4.0),
        r(None, Some(1), 10.0),
    ];
    let f = FuzzySystem::new(inputs, rules, 0.0).unwrap();
    // x = (-0.25, 0.4): mu_N = 0.25, mu_P = 0; mu_S = 0.6, mu_B = 0.4
    // w = (0.15, 0.10, 0, 0, 0.4); num = -0.15 + 0.2 + 4.0 = 4.05; den = 0.65
    let y = f.evaluate(&[-0.25, 0.4]);
    assert!((y - 4.05 / 0.65).abs() < 1e-12, "{y}");
    // x1 outside every set and x2 small: only rules with "any" on x1 could fire; (any,B) has mu_B = 0 -> default
    assert_eq!(f.evaluate(&[5.0, -1.0]), 0.0);
}

#[test]
fn invalid_fuzzy_configurations_are_refused() {
    let bad = FuzzySystem::new(
        vec![vec![FuzzySet {
            name: "Z".into(),
            membership: MembershipFn::Triangle {
                left: 1.0,
                peak: 0.0,
                right: 2.0,
            },
        }]],
        vec![Rule {
            antecedent: [Some(0), None, None, None],
            output: 1.0,
        }],
        0.0,
    );
    assert!(bad.unwrap_err().to_string().contains("`Z`"));
    let bad_rule = FuzzySystem::new(
        vec![vec![FuzzySet {
            name: "Z".into(),
            membership: MembershipFn::Triangle {
                left: -1.0,
                peak: 0.0,
                right: 1.0,
            },
        }]],
        vec![Rule {
            antecedent: [Some(3), None, None, None],
            output: 1.0,
        }],
        0.0,
    );
    assert!(bad_rule.unwrap_err().to_string().contains("rule 0"));
}

fn config(gains: Gains) -> ControllerConfig {
    let p = physical();
    ControllerConfig {
        model: p.dynamics(),
        gains,
        scheduler: SchedulerConfig::default(),
        effort_limit: None,
    }
}

#[test]
fn pd_step_is_the_computed_torque_law() {
    let p = physical();
    let d = p.dynamics();
    let kp = Vector3::new(50.0, 30.0, 40.0);
    let kd = Vector3::new(14.0, 10.0, 12.0);
    let mut c = Controller::new(config(Gains::Pd(PdGains { kp, kd }))).unwrap();
    let x = JointState::new(Vector3::new(0.5, 0.1, 0.5), Vector3::new(0.2, -0.1, 0.3));
    let r = Reference {
        position: Vector3::new(0.2, 0.5, 1.0),
        velocity: Vector3::new(0.0, 0.1, 0.0),
        acceleration: Vector3::new(1.0, 0.0, -1.0),
    };
    let u = c.update(&x, &r, 1e-3);
    // by hand, joint by joint
    let e = x.position - r.position;
    let ed = x.velocity - r.velocity;
    let a = r.acceleration - kp.component_mul(&e) - kd.component_mul(&ed);
    let rr = x.position[2] + d.c3;
    let d11 = d.j0 + d.mu * rr * rr;
    let tau1 = d11 * a[0] + 2.0 * d.mu * rr * x.velocity[2] * x.velocity[0];
    let f2 = d.m_lift * a[1] + d.m_lift * d.g;
    let f3 = d.m_rad * a[2] - d.mu * rr * x.velocity[0].powi(2);
    assert!((u.effort - Vector3::new(tau1, f2, f3)).norm() < 1e-10);
    assert_eq!(u.kp, kp);
    assert_eq!(u.saturated, [false; 3]);
}

#[test]
fn fuzzy_gains_follow_the_schedule_and_saturation_is_flagged() {
    let g = FuzzyPdGains {
        kp_base: Vector3::new(10.0, 20.0, 30.0),
        kp_reg: Vector3::new(40.0, 50.0, 60.0),
        kd_base: Vector3::new(1.0, 2.0, 3.0),
        kd_reg: Vector3::new(4.0, 5.0, 6.0),
    };
    let mut cfg = config(Gains::FuzzyPd(g));
    let mut c = Controller::new(cfg).unwrap();
    let s = SchedulerConfig::default();
    let x = JointState::new(Vector3::new(0.1, 0.3, 0.9), Vector3::zeros());
    let r = Reference::hold(Vector3::new(0.0, 0.5, 1.5));
    let u = c.update(&x, &r, 1e-3);
    for i in 0..3 {
        let xi = (x.position[i] - r.position[i]) / s.error_scale[i];
        let w = 1.0 - 0.5 * mu_z(xi);
        assert!((u.dw1[i] - w).abs() < 1e-12);
        assert!((u.kp[i] - (g.kp_base[i] + g.kp_reg[i] * w)).abs() < 1e-12);
        assert!((u.kd[i] - (g.kd_base[i] + g.kd_reg[i] * w)).abs() < 1e-12);
    }
    cfg.effort_limit = Some(Vector3::new(1.0, 1000.0, 1.0));
    let mut c = Controller::new(cfg).unwrap();
    let u2 = c.update(&x, &r, 1e-3);
    assert_eq!(u2.saturated, [true, false, true]);
    assert_eq!(u2.effort[0], u2.effort_unsaturated[0].signum() * 1.0);
    assert_eq!(u2.effort[1], u2.effort_unsaturated[1]);
}

#[test]
fn bad_gains_are_refused_and_old_gains_stay() {
    let good = Gains::Pd(PdGains {
        kp: Vector3::new(1.0, 2.0, 3.0),
        kd: Vector3::new(1.0, 1.0, 1.0),
    });
    let mut c = Controller::new(config(good)).unwrap();
    let e = c
        .set_gains(Gains::Pd(PdGains {
            kp: Vector3::new(1.0, f64::NAN, 3.0),
            kd: Vector3::zeros(),
        }))
        .unwrap_err();
    assert!(e.to_string().contains("kp[1]"), "{e}");
    let e = c
        .set_gains(Gains::Pd(PdGains {
            kp: Vector3::new(1.0, 2.0, 3.0),
            kd: Vector3::new(0.0, -1.0, 0.0),
        }))
        .unwrap_err();
    assert!(e.to_string().contains("kd[1]"), "{e}");
    assert_eq!(c.config().gains, good);
}

#[test]
fn trajectories_step_move_and_path_hit_their_knots() {
    use rpp_control::control::trajectory::{Knot, Trajectory};
    let nan = f64::NAN;
    let q0 = Vector3::new(0.5, 0.1, 0.5);
    // a step
    let mut s = Trajectory::from_points(&[Knot {
        time_s: 0.0,
        position: Vector3::new(0.2, 0.5, 1.0),
        velocity: Vector3::repeat(nan),
        acceleration: Vector3::zeros(),
    }])
    .unwrap();
    s.activate(&q0);
    assert_eq!(s.sample(0.0).position, Vector3::new(0.2, 0.5, 1.0));
    // a smooth move over 2 s: min-jerk midpoint is exactly halfway, peak velocity 15/8 d/T
    let mut m = Trajectory::from_points(&[Knot {
        time_s: 2.0,
        position: Vector3::new(0.2, 0.5, nan),
        velocity: Vector3::repeat(nan),
        acceleration: Vector3::zeros(),
    }])
    .unwrap();
    m.activate(&q0);
    let mid = m.sample(1.0);
    assert!((mid.position - Vector3::new(0.35, 0.3, 0.5)).norm() < 1e-12);
    assert!((mid.velocity[1] - 15.0 / 8.0 * 0.4 / 2.0).abs() < 1e-12);
    assert!(mid.acceleration.norm() < 1e-12);
    assert_eq!(m.sample(0.0).position, q0);
    assert!(m.sample(0.0).velocity.norm() < 1e-15);
    assert_eq!(m.sample(5.0).position, Vector3::new(0.2, 0.5, 0.5), "unnamed d3 holds");
    // velocity is the derivative of position (central difference)
    let h = 1e-6;
    let fd = (m.sample(0.7 + h).position - m.sample(0.7 - h).position) / (2.0 * h);
    assert!((fd - m.sample(0.7).velocity).norm() < 1e-6);
    let fa = (m.sample(0.7 + h).velocity - m.sample(0.7 - h).velocity) / (2.0 * h);
    assert!((fa - m.sample(0.7).acceleration).norm() < 1e-5);
    // a path through two knots, passing the via point at its time with its velocity
    let via = Knot {
        time_s: 1.0,
        position: Vector3::new(0.0, 0.3, 0.8),
        velocity: Vector3::new(0.1, 0.0, 0.2),
        acceleration: Vector3::zeros(),
    };
    let end = Knot {
        time_s: 3.0,
        position: Vector3::new(-0.2, 0.6, 1.0),
        velocity: Vector3::repeat(nan),
        acceleration: Vector3::zeros(),
    };
    let mut p = Trajectory::from_points(&[via, end]).unwrap();
    p.activate(&q0);
    let at = p.sample(1.0);
    assert!((at.position - via.position).norm() < 1e-12 && (at.velocity - via.velocity).norm() < 1e-12);
    assert_eq!(p.sample(3.0).position, end.position);
    // refused: decreasing times, too many points, empty
    assert!(Trajectory::from_points(&[via, Knot { time_s: 0.5, ..end }]).is_err());
    assert!(Trajectory::from_points(&[]).is_err());
    assert!(Trajectory::from_points(&vec![end; 40]).is_err());
}
