//! Identification (issue 20), end to end without the bus: the same plant, controller and
//! episode as `rpp_tune` and the nodes, an excitation designed by `ident::excite`, and the
//! recovered θ_id against the plant's truth (payload 5 kg, the friction).

use nalgebra::Vector3;
use rpp_control::control::regressor::{id_theta_of, ID_NAMES, N_ID};
use rpp_control::control::{Controller, ControllerConfig};
use rpp_control::gains::GainSet;
use rpp_control::ident::excite::{design, Excitation, ExciteConfig};
use rpp_control::ident::identify::{identify, identify_exact, IdentifyConfig, Segment};
use rpp_control::ident::IdentError;
use rpp_control::model::{Dynamics, Friction};
use rpp_control::sim::{run_episode_observed, Plant, Scenario, Trace};

use crate::common::physical;

fn friction() -> Friction {
    Friction {
        viscous: [0.5, 20.0, 10.0],
        coulomb: [0.3, 8.0, 4.0],
        ..Friction::NONE
    }
}

fn truth() -> Dynamics {
    physical().dynamics().with_payload(5.0).with_friction(friction())
}

fn excitation() -> Excitation {
    let p = physical();
    let cfg = ExciteConfig {
        particles: 16,
        iterations: 40,
        eval_points: 150,
        ..Default::default()
    };
    design(&p.dynamics(), &p.limits(), &cfg).unwrap()
}

/// The relative error of each entry of θ̂ against the truth.
fn rel_errors(est: &[f64], truth: &Dynamics) -> Vec<(String, f64)> {
    let t = id_theta_of(truth);
    (0..N_ID)
        .map(|k| (ID_NAMES[k].to_string(), (est[k] - t[k]).abs() / t[k].abs()))
        .collect()
}

#[test]
fn exact_samples_give_the_truth_to_1e_9() {
    let e = excitation();
    let d = truth();
    let samples = (0..4000).map(|k| {
        let (q, qd, qdd) = e.sample(k as f64 * 5e-3);
        (q, qd, qdd, d.inverse(&q, &qd, &qdd))
    });
    let id = identify_exact(samples, d.g, d.friction.epsilon, 1e3).unwrap();
    for (n, r) in rel_errors(id.fit.theta.as_slice(), &d) {
        assert!(r < 1e-9, "{n}: relative error {r:e}");
    }
    assert!((id.dynamics.j0 - d.j0).abs() < 1e-9 && (id.dynamics.c3 - d.c3).abs() < 1e-9);
}

/// A closed-loop episode following the excitation on the true plant, the controller with
/// the nominal model (shipped PD gains); the measured states and applied efforts as a
/// recording would hold them.
fn closed_loop(noise: Option<(f64, f64)>) -> Segment {
    let p = physical();
    let e = excitation();
    let set = GainSet::from_file("launch_scripts/config/tuned_pd.yaml".as_ref(), "/rpp_controller").unwrap();
    let mut c = Controller::new(ControllerConfig {
        model: p.dynamics(),
        gains: set.gains,
        scheduler: set.scheduler,
        effort_limit: Some(p.limits().effort_max),
    })
    .unwrap();
    let mut s = Scenario::table4();
    s.duration_s = e.duration_s;
    s.initial_position = e.sample(0.0).0.into();
    if let Some((pos, vel)) = noise {
        s.noise_position_std = [pos; 3];
        s.noise_velocity_std = [vel; 3];
        s.noise_seed = 7;
    }
    let plant = Plant::new(truth(), p.limits(), 1);
    let mut trace = Trace::default();
    run_episode_observed(&mut c, &plant, &s, &e, &p.joint_names(), &mut trace, |_, _| {});
    let seg = Segment {
        q: trace.samples.iter().map(|x| x.measured.position).collect(),
        qd: trace.samples.iter().map(|x| x.measured.velocity).collect(),
        tau: trace.samples.iter().map(|x| x.command.effort).collect(),
    };
    seg
}

#[test]
fn a_noise_free_closed_loop_recording_gives_every_parameter_within_0_1_percent() {
    let seg = closed_loop(None);
    let d = truth();
    let cfg = IdentifyConfig::new(1000.0, d.g, &physical().limits());
    let id = identify(&[seg], &cfg).unwrap();
    for (n, r) in rel_errors(id.fit.theta.as_slice(), &d) {
        assert!(r < 1e-3, "{n}: relative error {r:e} (θ̂ {:?})", id.fit.theta);
    }
    assert!(id.fit.r2.iter().all(|r| *r > 0.9999), "R² {:?}", id.fit.r2);
}

#[test]
fn with_the_bus_tests_noise_base_parameters_are_within_2_and_friction_within_5_percent() {
    let seg = closed_loop(Some((1e-5, 1e-4)));
    let d = truth();
    let id = identify(&[seg], &IdentifyConfig::new(1000.0, d.g, &physical().limits())).unwrap();
    for (k, (n, r)) in rel_errors(id.fit.theta.as_slice(), &d).into_iter().enumerate() {
        let tol = if k < 5 { 0.02 } else { 0.05 };
        assert!(
            r < tol,
            "{n}: relative error {r:.4} (θ̂ {:?}, se {:?})",
            id.fit.theta,
            id.fit.std_err
        );
        // the reported standard error is an honest scale of the error
        assert!(
            (id.fit.theta[k] - id_theta_of(&d)[k]).abs() < 6.0 * id.fit.std_err[k] + 1e-9,
            "{n}"
        );
    }
}

#[test]
fn a_recording_without_motion_or_with_saturated_commands_is_refused() {
    let d = truth();
    let limit = physical().limits().effort_max;
    let n = 5000;
    // at rest: only gravity excited
    let rest = Segment {
        q: vec![Vector3::new(0.0, 0.5, 0.6); n],
        qd: vec![Vector3::zeros(); n],
        tau: vec![Vector3::new(0.0, d.m_lift * d.g, 0.0); n],
    };
    match identify(&[rest], &IdentifyConfig::new(1000.0, d.g, &physical().limits())) {
        Err(IdentError::TooLittleExcitation { condition, .. }) => assert!(condition > 1e3),
        other => panic!("{other:?}"),
    }
    let mut seg = closed_loop(None);
    for k in (0..seg.tau.len()).step_by(20) {
        seg.tau[k][1] = limit[1];
    }
    match identify(&[seg], &IdentifyConfig::new(1000.0, d.g, &physical().limits())) {
        Err(IdentError::Saturated(m)) => assert!(m.contains("joint 2") && m.contains("±200"), "{m}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn errors_grow_gracefully_with_the_measurement_noise() {
    // max relative error of the base parameters and of friction at four noise levels
    // (position std; velocity std = 10 × it): shown, and bounded level by level
    let d = truth();
    let mut rows = vec![];
    for pos in [0.0, 1e-6, 1e-5, 1e-4] {
        let seg = closed_loop((pos > 0.0).then_some((pos, 10.0 * pos)));
        let id = identify(&[seg], &IdentifyConfig::new(1000.0, d.g, &physical().limits())).unwrap();
        let e = rel_errors(id.fit.theta.as_slice(), &d);
        let base = e[..5].iter().map(|x| x.1).fold(0.0, f64::max);
        let fric = e[5..].iter().map(|x| x.1).fold(0.0, f64::max);
        eprintln!(
            "noise {pos:e} m / {:e} m/s: base max error {:.3} %, friction {:.3} %, condition {:.2}",
            10.0 * pos,
            100.0 * base,
            100.0 * fric,
            id.fit.condition
        );
        rows.push((pos, base, fric));
    }
    // noise-free: the pipeline's own error; then at most ~linear growth in the noise
    assert!(rows[0].1 < 1e-3 && rows[0].2 < 1e-3, "{rows:?}");
    for (pos, base, fric) in &rows[1..] {
        // measured (2026-12-23): 0.045/0.054, 0.041/0.046, 0.335/0.105 % at 1e-6, 1e-5, 1e-4 m
        let bound = 1e-3 + 50.0 * pos; // 1e-5 → 0.15 %, 1e-4 → 0.6 %
        assert!(
            *base < bound && *fric < bound,
            "noise {pos}: {base} {fric} (bound {bound})"
        );
    }
}
