//! Closed-loop episodes against the analytic solution of ë + K_D ė + K_P e = 0.

use crate::common::physical;
use nalgebra::Vector3;
use rpp_control::control::{Controller, ControllerConfig, FuzzyPdGains, Gains, PdGains, SchedulerConfig};
use rpp_control::model::ModelParams;
use rpp_control::sim::{run_episode, Plant, Scenario, Trace};

/// e(t) for ë + kd ė + kp e = 0, e(0) = e0, ė(0) = 0.
fn analytic(e0: f64, kp: f64, kd: f64, t: f64) -> f64 {
    let s = kd / 2.0;
    let disc = s * s - kp;
    if disc > 1e-12 {
        let r = disc.sqrt();
        let (r1, r2) = (-s + r, -s - r);
        e0 * (r2 * (r1 * t).exp() - r1 * (r2 * t).exp()) / (r2 - r1)
    } else if disc < -1e-12 {
        let w = (-disc).sqrt();
        e0 * (-s * t).exp() * ((w * t).cos() + s / w * (w * t).sin())
    } else {
        e0 * (1.0 + s * t) * (-s * t).exp()
    }
}

fn setup(preset: &str, gains: Gains, dt: f64, duration: f64) -> (Controller, Plant, Scenario, [String; 3]) {
    let p = ModelParams::preset(preset).unwrap();
    let cfg = ControllerConfig {
        model: p.dynamics(),
        gains,
        scheduler: SchedulerConfig::default(),
        effort_limit: None,
    };
    let mut s = Scenario::table4();
    s.dt_s = dt;
    s.duration_s = duration;
    (
        Controller::new(cfg).unwrap(),
        Plant::new(p.dynamics(), p.limits(), 1),
        s,
        p.joint_names(),
    )
}

#[test]
fn perfect_model_error_follows_the_linear_second_order_solution() {
    for preset in ["physical", "paper"] {
        // Table 3's gains: joint 1 slightly underdamped, joints 2-3 underdamped
        let kp = Vector3::new(50.0, 30.0, 40.0);
        let kd = Vector3::new(14.0, 10.0, 12.0);
        let (mut c, plant, s, names) = setup(preset, Gains::Pd(PdGains { kp, kd }), 1e-4, 3.0);
        let mut trace = Trace::default();
        run_episode(&mut c, &plant, &s, &names, &mut trace);
        let e0 = Vector3::from(s.initial_position) - Vector3::from(s.target);
        let mut worst = 0.0f64;
        for smp in &trace.samples {
            for i in 0..3 {
                let e = smp.state.position[i] - s.target[i];
                let dev = (e - analytic(e0[i], kp[i], kd[i], smp.t)).abs() / e0[i].abs();
                worst = worst.max(dev);
            }
        }
        // zero-order hold at 10 kHz shifts the response by O(dt): well below 0.1 % of the step
        assert!(worst < 1e-3, "{preset}: worst relative deviation {worst}");
    }
}

#[test]
fn sampled_data_deviation_shrinks_with_the_period() {
    let kp = Vector3::new(50.0, 30.0, 40.0);
    let kd = Vector3::new(14.0, 10.0, 12.0);
    let dev = |dt: f64| {
        let (mut c, plant, s, names) = setup("physical", Gains::Pd(PdGains { kp, kd }), dt, 2.0);
        let mut trace = Trace::default();
        run_episode(&mut c, &plant, &s, &names, &mut trace);
        trace
            .samples
            .iter()
            .map(|smp| {
                let e = smp.state.position[0] - s.target[0];
                (e - analytic(s.initial_position[0] - s.target[0], kp[0], kd[0], smp.t)).abs()
            })
            .fold(0.0, f64::max)
    };
    let (a, b) = (dev(2e-3), dev(1e-3));
    // first order in dt: halving the period halves the deviation (within 20 %)
    assert!((a / b - 2.0).abs() < 0.4, "ratio {}", a / b);
}

#[test]
fn overdamped_iae_equals_e0_kd_over_kp() {
    let kp = Vector3::new(20.0, 30.0, 40.0);
    let kd = Vector3::new(12.0, 14.0, 15.0);
    let (mut c, plant, s, names) = setup("physical", Gains::Pd(PdGains { kp, kd }), 1e-3, 12.0);
    let m = run_episode(&mut c, &plant, &s, &names, &mut ());
    for i in 0..3 {
        let expect = (s.initial_position[i] - s.target[i]).abs() * kd[i] / kp[i];
        let got = m.joints[i].iae;
        assert!(
            ((got - expect) / expect).abs() < 2e-3,
            "joint {i}: IAE {got} vs {expect}"
        );
        assert!(m.joints[i].overshoot_pct < 1e-6, "overdamped: no overshoot");
    }
    assert!((m.iae_theta1_deg_s - m.joints[0].iae.to_degrees()).abs() < 1e-12);
}

#[test]
fn settling_time_and_overshoot_match_the_second_order_closed_forms() {
    // underdamped joint: overshoot = exp(-zeta pi / sqrt(1 - zeta^2))
    let kp = Vector3::new(100.0, 100.0, 100.0);
    let kd = Vector3::new(10.0, 10.0, 10.0); // zeta = 0.5
    let (mut c, plant, s, names) = setup("physical", Gains::Pd(PdGains { kp, kd }), 1e-4, 4.0);
    let mut trace = Trace::default();
    let m = run_episode(&mut c, &plant, &s, &names, &mut trace);
    let zeta: f64 = 0.5;
    let os = 100.0 * (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp();
    for j in &m.joints {
        assert!(
            (j.overshoot_pct - os).abs() < 0.2,
            "{}: overshoot {} vs {os}",
            j.name,
            j.overshoot_pct
        );
    }
    // settling time: last time the analytic |e| leaves the 2 % band
    let e0 = s.initial_position[0] - s.target[0];
    let mut t_last = 0.0;
    let mut t = 0.0;
    while t < 4.0 {
        if analytic(e0, 100.0, 10.0, t).abs() > 0.02 * e0.abs() {
            t_last = t;
        }
        t += 1e-5;
    }
    let ts = m.joints[0].settling_time_s.unwrap();
    assert!((ts - t_last).abs() < 2e-3, "settling {ts} vs {t_last}");
}

#[test]
fn fuzzy_pd_with_zero_regulation_equals_pd() {
    let kp = Vector3::new(50.0, 30.0, 40.0);
    let kd = Vector3::new(14.0, 10.0, 12.0);
    let (mut a, plant, s, names) = setup("physical", Gains::Pd(PdGains { kp, kd }), 1e-3, 5.0);
    let fz = FuzzyPdGains {
        kp_base: kp,
        kp_reg: Vector3::zeros(),
        kd_base: kd,
        kd_reg: Vector3::zeros(),
    };
    let (mut b, _, _, _) = setup("physical", Gains::FuzzyPd(fz), 1e-3, 5.0);
    let ma = run_episode(&mut a, &plant, &s, &names, &mut ());
    let mb = run_episode(&mut b, &plant, &s, &names, &mut ());
    assert_eq!(ma, mb);
}

#[test]
fn model_mismatch_noise_and_disturbance_change_the_outcome_reproducibly() {
    let kp = Vector3::new(50.0, 30.0, 40.0);
    let kd = Vector3::new(14.0, 10.0, 12.0);
    let (mut c, _, mut s, names) = setup("physical", Gains::Pd(PdGains { kp, kd }), 1e-3, 5.0);
    let p = physical();
    let nominal = run_episode(&mut c, &Plant::new(p.dynamics(), p.limits(), 1), &s, &names, &mut ());
    // a 5 N constant disturbance on d2 leaves a steady error f / (m_lift kp) (PD, no integral)
    s.disturbance = [0.0, 5.0, 0.0];
    let dist = run_episode(&mut c, &Plant::new(p.dynamics(), p.limits(), 1), &s, &names, &mut ());
    let expect = 5.0 / (p.dynamics().m_lift * kp[1]);
    assert!(
        (dist.joints[1].final_error - expect).abs() < 1e-4 * expect.max(1.0),
        "{} vs {expect}",
        dist.joints[1].final_error
    );
    // payload mismatch: the plant is heavier than the model; gravity is under-compensated on d2
    s.disturbance = [0.0; 3];
    s.plant_payload_kg = 1.0;
    let heavy = run_episode(
        &mut c,
        &Plant::new(s.plant_dynamics(&p.dynamics()), p.limits(), 1),
        &s,
        &names,
        &mut (),
    );
    // steady state: m_model (kp e) = -m_p g  =>  e = -m_p g / (m_lift kp)
    let expect = -p.gravity_m_s2 / (p.dynamics().m_lift * kp[1]);
    assert!(
        (heavy.joints[1].final_error - expect).abs() < 1e-4,
        "{} vs {expect}",
        heavy.joints[1].final_error
    );
    assert_ne!(heavy.joints[0].iae, nominal.joints[0].iae);
    // seeded noise: same seed same result, other seed other result
    s.plant_payload_kg = 0.0;
    s.noise_position_std = [1e-3; 3];
    s.noise_seed = 7;
    let plant = Plant::new(p.dynamics(), p.limits(), 1);
    let n1 = run_episode(&mut c, &plant, &s, &names, &mut ());
    let n2 = run_episode(&mut c, &plant, &s, &names, &mut ());
    s.noise_seed = 8;
    let n3 = run_episode(&mut c, &plant, &s, &names, &mut ());
    assert_eq!(n1, n2);
    assert_ne!(n1, n3);
}

#[test]
fn end_stops_hold_the_arm_inside_its_limits() {
    let p = physical();
    let plant = Plant::new(p.dynamics(), p.limits(), 1);
    let mut x = rpp_control::model::JointState::new(Vector3::new(0.0, 0.9, 1.1), Vector3::new(0.0, 1.0, 1.0));
    for _ in 0..1000 {
        x = plant.step(&x, &Vector3::new(0.0, 200.0, 50.0), 1e-3);
        assert!(p.limits().contains_position(&x.position));
    }
    assert_eq!(x.position[1], 1.0);
    assert_eq!(x.position[2], 1.2);
    assert_eq!(plant.at_end_stop(&x), [false, true, true]);
}
