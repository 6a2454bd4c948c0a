//! The shipped launch_scripts/config/tuned_<mode>.yaml meet issue 9's targets, measured the
//! way `rpp_tune evaluate` measures them (the same library call: physical model, actuator
//! saturation on, Table 4's step or the path), so a regression in the gains, the controller
//! or the episode fails here.

use crate::common::{physical, MODES};
use rpp_control::gains::GainSet;
use rpp_control::sim::Scenario;
use rpp_control::tune::eval::{evaluate_gain_set, Evaluation, ScenarioSpec};

/// Σ IAE of today's tuned fuzzy PD on the nominal step (the reference).
const FUZZY_PD_NOMINAL_IAE: f64 = 0.1417;

fn shipped(mode: &str) -> GainSet {
    let f = format!("launch_scripts/config/tuned_{mode}.yaml");
    let set = GainSet::from_file(f.as_ref(), "/rpp_controller").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(set.gains.mode_name(), mode, "{f}");
    set
}

fn eval(mode: &str, spec: ScenarioSpec) -> Evaluation {
    let p = physical();
    let e = evaluate_gain_set(&p, &shipped(mode), &Scenario::table4(), &spec, true, &mut (), 0).unwrap();
    assert!(!e.metrics.diverged, "{mode} diverged in {}", e.scenario.name);
    e
}

fn payload5() -> ScenarioSpec {
    ScenarioSpec {
        payload_kg: 5.0,
        ..Default::default()
    }
}

fn final_errors(e: &Evaluation) -> Vec<f64> {
    e.metrics.joints.iter().map(|j| j.final_error).collect()
}

#[test]
fn unknown_5kg_payload_on_the_step() {
    for (mode, tol, settle) in [
        ("fuzzy_pid", 1e-4, Some(1.5)),
        ("adaptive", 1e-4, Some(1.5)),
        ("robust", 1e-3, None),
    ] {
        let e = eval(mode, payload5());
        println!("{mode}: final error {:?}", final_errors(&e));
        for j in &e.metrics.joints {
            assert!(
                j.final_error.abs() < tol,
                "{mode} {}: final error {}",
                j.name,
                j.final_error
            );
            if let Some(ts) = settle {
                let t = j.settling_time_s.unwrap_or(f64::INFINITY);
                assert!(t <= ts, "{mode} {}: 2 % settling {t} s > {ts} s", j.name);
            }
        }
    }
}

#[test]
fn constant_disturbance_from_1_s_is_rejected() {
    let spec = ScenarioSpec {
        disturbance: [5.0, 20.0, 10.0],
        disturbance_start_s: 1.0,
        ..Default::default()
    };
    for mode in ["fuzzy_pid", "adaptive"] {
        let e = eval(mode, spec.clone());
        println!("{mode}: final error {:?}", final_errors(&e));
        for j in &e.metrics.joints {
            assert!(
                j.final_error.abs() < 1e-4,
                "{mode} {}: final error {}",
                j.name,
                j.final_error
            );
        }
    }
}

/// The modes for a wrong model (and fuzzy PD itself); PD is printed, not asserted.
#[test]
fn nominal_iae_of_every_mode_within_15_percent_of_tuned_fuzzy_pd() {
    let reference = eval("fuzzy_pd", ScenarioSpec::default()).metrics.iae_sum_si;
    assert!(
        (reference - FUZZY_PD_NOMINAL_IAE).abs() < 1e-3,
        "tuned fuzzy PD's Σ IAE moved: {reference}"
    );
    for mode in MODES {
        let iae = eval(mode, ScenarioSpec::default()).metrics.iae_sum_si;
        println!(
            "{mode}: nominal Σ IAE {iae:.5} ({:+.1} % vs fuzzy PD)",
            100.0 * (iae / reference - 1.0)
        );
        if mode == "pd" {
            // today's tuned PD (not retuned by issue 9) is about 20 % above: its K_P sit on 150
            continue;
        }
        assert!(
            iae <= 1.15 * FUZZY_PD_NOMINAL_IAE,
            "{mode}: Σ IAE {iae} > 1.15 x {FUZZY_PD_NOMINAL_IAE}"
        );
    }
}

#[test]
fn adaptive_payload_estimate_on_the_path_within_5_percent() {
    let e = eval(
        "adaptive",
        ScenarioSpec {
            path: true,
            ..payload5()
        },
    );
    let est = e.estimates.expect("the adaptive mode reports its estimates");
    println!(
        "payload estimate (kg): m_lift {:.4}, m_rad {:.4}, mu {:.4}; errors {:?}",
        est.payload_estimate_kg.m_lift,
        est.payload_estimate_kg.m_rad,
        est.payload_estimate_kg.mu,
        est.payload_error_pct
    );
    assert_eq!(est.payload_truth_kg.m_lift, 5.0);
    assert_eq!(est.payload_truth_kg.m_rad, 5.0);
    for (what, v) in [
        ("m_lift", est.payload_error_pct.m_lift),
        ("m_rad", est.payload_error_pct.m_rad),
    ] {
        let v = v.unwrap();
        assert!(v < 5.0, "{what}: payload estimate {v:.2} % off the truth");
    }
    // the estimates stay inside the projection box
    for k in 0..est.estimate.len() {
        assert!(est.estimate[k] >= est.lower[k] && est.estimate[k] <= est.upper[k]);
    }
}

#[test]
fn shipped_pso_winners_reproduce_their_recorded_objective() {
    use rpp_control::tune::job::build_problem;
    use rpp_control::tune::objective::Stage;
    use rpp_control::tune::presets::TuneSettings;
    let p = physical();
    for mode in MODES {
        let g = shipped(mode);
        if g.provenance.contains_key("hand_adjusted") {
            continue; // its recorded objective is the PSO winner's, before the adjustment
        }
        let stage = Stage::from_mode_name(mode).unwrap();
        let seed: u64 = g.provenance["seed"].parse().unwrap();
        let recorded: f64 = g.provenance["objective"].parse().unwrap();
        let settings = TuneSettings::default_robust(seed, p.links[2].mass_kg);
        let problem = build_problem(&settings, &p, stage);
        let (cost, _) = problem.evaluate(&stage.encode(&g.gains).unwrap());
        assert_eq!(
            cost.to_bits(),
            recorded.to_bits(),
            "{mode}: {cost} vs recorded {recorded}"
        );
    }
}
