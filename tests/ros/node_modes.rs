//! The node side of issue 9 without a bus: the controller daemon's parameters of the modes
//! for a wrong model (`fuzzy_pid.*`, `robust.*`, `adaptive.*`, `fuzzy_direct.*`) are
//! declared with the gain files' names, validated as a whole with the reason naming the
//! parameter; gain files of any mode load; the sim's `disturbance.*`; the descriptions;
//! and `rpp_msgs/AdaptiveState`'s CDR bytes against a hand-written layout.

use crate::common::{physical, tmpdir};
use nalgebra::Vector3;
use ros2_client::dds::rustdds::serialization::{deserialize_from_cdr_with_rep_id, to_writer_with_rep_id};
use ros2_client::dds::rustdds::RepresentationIdentifier;
use ros2_client::ParameterValue as Rv;
use rpp_control::control::regressor::theta_of;
use rpp_control::control::{Gains, MODE_NAMES, THETA_NAMES};
use rpp_control::gains::{GainSet, ParamMap, ParamValue};
use rpp_control::node::controller::candidate;
use rpp_control::node::sim::disturbance_at;
use rpp_control::ros::args::RosArgs;
use rpp_control::ros::msgs::{AdaptiveState, Header, Time};
use rpp_control::ros::node_params::{
    collect_with_sources, complete_controller_params, controller_defaults, controller_description, sim_defaults,
    sim_description, ControllerParams, SimParams,
};

const FQN: &str = "/rpp_controller";

/// The map the daemon starts with for `-p` overrides `ps` (defaults, then
/// `complete_controller_params`, as `NodeStart` does).
fn startup(ps: &[&str]) -> ParamMap {
    let mut argv = vec!["rpp_controller".to_string(), "--ros-args".to_string()];
    for p in ps {
        argv.push("-p".into());
        argv.push(p.to_string());
    }
    let args = RosArgs::parse(argv).unwrap();
    let (mut map, sources) = collect_with_sources(controller_defaults(), &args, FQN).unwrap();
    complete_controller_params(&mut map, &sources);
    map
}

fn dvec(v: &[f64]) -> Rv {
    Rv::DoubleArray(v.to_vec())
}

fn theta_param(map: &ParamMap, key: &str) -> Vec<f64> {
    match map.get(key) {
        Some(ParamValue::DoubleArray(v)) => v.clone(),
        other => panic!("{key}: {other:?}"),
    }
}

/// Refused, and the reason names `param` and contains every `words`.
fn refused(map: &ParamMap, param: &str, value: Rv, words: &[&str]) -> String {
    let e = match candidate(map, param, &value, FQN) {
        Ok((_, p)) => panic!("{param} = {value:?} was accepted (mode {})", p.mode()),
        Err(e) => e,
    };
    assert!(e.contains(param), "reason `{e}` does not name `{param}`");
    for w in words {
        assert!(e.contains(w), "reason `{e}` for {param} lacks `{w}`");
    }
    e
}

#[test]
fn every_mode_is_declared_and_can_be_switched_to() {
    let map = startup(&[]);
    for key in [
        "fuzzy_pid.ki",
        "fuzzy_pid.integral_limit",
        "robust.lambda",
        "robust.boundary_layer",
        "robust.margin",
        "robust.theta_min",
        "robust.theta_max",
        "adaptive.lambda",
        "adaptive.kd",
        "adaptive.gamma",
        "adaptive.theta_min",
        "adaptive.theta_max",
        "fuzzy_direct.kp_base",
        "fuzzy_direct.kp_reg",
        "fuzzy_direct.kd_base",
        "fuzzy_direct.kd_reg",
    ] {
        assert!(map.contains_key(key), "{key} not declared");
    }
    assert_eq!(theta_param(&map, "adaptive.gamma").len(), 8);
    let p0 = ControllerParams::from_map(&map).unwrap();
    assert_eq!(p0.mode(), "fuzzy_pd");
    for mode in MODE_NAMES {
        let (_, p) = candidate(&map, "mode", &Rv::String(mode.into()), FQN)
            .unwrap_or_else(|e| panic!("mode {mode} refused: {e}"));
        assert_eq!(p.mode(), mode);
        assert_eq!(p.controller.gains.mode_name(), mode);
    }
    // the adaptive mode runs with the declared values
    let (_, p) = candidate(&map, "mode", &Rv::String("adaptive".into()), FQN).unwrap();
    let Gains::Adaptive(g) = p.controller.gains else {
        unreachable!()
    };
    assert_eq!(g.lambda, Vector3::new(15.0, 15.0, 15.0));
    assert_eq!(
        g.bounds.lower.as_slice(),
        theta_param(&map, "adaptive.theta_min").as_slice()
    );
    // the model's θ (the initial estimates) lies inside the default bounds
    let theta = theta_of(&p.controller.model);
    g.bounds.check_contains(&theta, "adaptive").unwrap();
}

#[test]
fn default_bounds_follow_the_startup_model_unless_given() {
    let phys = startup(&[]);
    let paper = startup(&["model:=paper"]);
    assert_ne!(
        theta_param(&phys, "adaptive.theta_max"),
        theta_param(&paper, "adaptive.theta_max")
    );
    for mode in ["robust", "adaptive"] {
        let mut m = paper.clone();
        m.insert("mode".into(), ParamValue::String(mode.into()));
        let p = ControllerParams::from_map(&m).unwrap_or_else(|e| panic!("paper model, {mode}: {e}"));
        assert_eq!(p.mode(), mode);
    }
    // an explicit value is kept
    let given = startup(&["adaptive.theta_max:=[1.0,1.0,10.0,20.0,10.0,5.0,5.0,5.0]"]);
    assert_eq!(
        theta_param(&given, "adaptive.theta_max"),
        vec![1.0, 1.0, 10.0, 20.0, 10.0, 5.0, 5.0, 5.0]
    );
}

#[test]
#[allow(clippy::vec_init_then_push)] // one refusal per statement reads better
fn bad_values_of_the_new_modes_are_refused_naming_the_parameter() {
    let map = startup(&[]);
    let theta0: Vec<f64> = theta_of(&physical().dynamics()).iter().copied().collect();
    let mut seen = Vec::new();
    // wrong type, wrong length, non-finite, out of range — in an inactive mode too
    seen.push(refused(
        &map,
        "fuzzy_pid.ki",
        Rv::String("high".into()),
        &["must be a double array"],
    ));
    seen.push(refused(
        &map,
        "fuzzy_pid.ki",
        dvec(&[1.0, -2.0, 3.0]),
        &["fuzzy_pid.ki[1] = -2", ">= 0"],
    ));
    seen.push(refused(
        &map,
        "fuzzy_pid.integral_limit",
        dvec(&[1.0, 2.0]),
        &["needs 3 values"],
    ));
    seen.push(refused(
        &map,
        "fuzzy_pid.integral_limit",
        dvec(&[f64::INFINITY, 1.0, 1.0]),
        &["not finite"],
    ));
    seen.push(refused(
        &map,
        "robust.lambda",
        dvec(&[0.0, 1.0, 1.0]),
        &["robust.lambda[0]", "> 0"],
    ));
    seen.push(refused(
        &map,
        "robust.boundary_layer",
        dvec(&[1.0, f64::NAN, 1.0]),
        &["not finite"],
    ));
    seen.push(refused(
        &map,
        "robust.margin",
        dvec(&[1.0, 1.0, -1.0]),
        &["robust.margin[2] = -1", ">= 0"],
    ));
    seen.push(refused(&map, "robust.theta_min", dvec(&[0.0; 3]), &["needs 8 values"]));
    seen.push(refused(
        &map,
        "adaptive.kd",
        dvec(&[1.0, 0.0, 1.0]),
        &["adaptive.kd[1]", "> 0"],
    ));
    seen.push(refused(
        &map,
        "adaptive.lambda",
        Rv::Integer(3),
        &["must be a double array"],
    ));
    let mut g = theta_param(&map, "adaptive.gamma");
    g[2] = -1.0;
    seen.push(refused(
        &map,
        "adaptive.gamma",
        dvec(&g),
        &["adaptive.gamma[2]", "mu_kg", ">= 0"],
    ));
    g[2] = f64::NAN;
    seen.push(refused(&map, "adaptive.gamma", dvec(&g), &["not finite"]));
    // bounds that do not contain the model's θ (the initial estimate)
    let mut hi = theta_param(&map, "adaptive.theta_max");
    hi[3] = theta0[3] * 0.5;
    seen.push(refused(
        &map,
        "adaptive.theta_max",
        dvec(&hi),
        &["adaptive.theta_max[3]", "m_lift_kg", "model"],
    ));
    let mut lo = theta_param(&map, "robust.theta_min");
    lo[0] = theta0[0] * 1.1; // still below theta_max (1.3 θ), but above the model's θ
    seen.push(refused(
        &map,
        "robust.theta_min",
        dvec(&lo),
        &["robust.theta_min[0]", "j_a_kg_m2", "model"],
    ));
    // a negative lower bound of a mass, lower above upper
    let mut lo = theta_param(&map, "adaptive.theta_min");
    lo[4] = -1.0;
    seen.push(refused(
        &map,
        "adaptive.theta_min",
        dvec(&lo),
        &["m_rad_kg", "negative"],
    ));
    let mut lo = theta_param(&map, "adaptive.theta_min");
    lo[6] = 1e6;
    seen.push(refused(&map, "adaptive.theta_min", dvec(&lo), &["above theta_max"]));
    seen.push(refused(
        &map,
        "fuzzy_direct.kd_reg",
        dvec(&[1.0, -1.0, 1.0]),
        &["fuzzy_direct.kd_reg[1]"],
    ));
    seen.push(refused(
        &map,
        "mode",
        Rv::String("sliding".into()),
        &["unknown mode", "adaptive"],
    ));
    // the same refusals while the mode is active
    let (active, _) = candidate(&map, "mode", &Rv::String("adaptive".into()), FQN).unwrap();
    seen.push(refused(
        &active,
        "adaptive.kd",
        dvec(&[1.0, -1.0, 1.0]),
        &["adaptive.kd[1]"],
    ));
    for r in &seen {
        println!("refused: {r}");
    }
}

#[test]
fn bad_values_at_startup_name_the_parameter_and_source() {
    let args = RosArgs::parse([
        "rpp_controller",
        "--ros-args",
        "-p",
        "mode:=adaptive",
        "-p",
        "adaptive.kd:=[1.0,0.0,1.0]",
    ])
    .unwrap();
    let (mut map, sources) = collect_with_sources(controller_defaults(), &args, FQN).unwrap();
    complete_controller_params(&mut map, &sources);
    let e = ControllerParams::from_map(&map).unwrap_err();
    let text = rpp_control::ros::node_params::explain(&e, &sources);
    assert!(text.contains("adaptive.kd") && text.contains("-p"), "{text}");
}

#[test]
fn gain_files_of_every_mode_load() {
    let dir = tmpdir("node_modes");
    let map = startup(&[]);
    for mode in MODE_NAMES {
        let mut m = map.clone();
        m.insert("mode".into(), ParamValue::String(mode.into()));
        // change one gain so the file's values are seen to arrive
        if mode == "adaptive" {
            m.insert("adaptive.lambda".into(), ParamValue::DoubleArray(vec![7.0, 8.0, 9.0]));
        }
        let set = GainSet::from_params(&m, "test").unwrap();
        let f = dir.join(format!("{mode}.yaml"));
        std::fs::write(&f, set.to_yaml("rpp_controller", "test")).unwrap();
        let (new, p) = candidate(&map, "gains_file", &Rv::String(f.display().to_string()), FQN)
            .unwrap_or_else(|e| panic!("{mode} gain file refused: {e}"));
        assert_eq!(p.mode(), mode);
        if mode == "adaptive" {
            assert_eq!(
                new.get("adaptive.lambda"),
                Some(&ParamValue::DoubleArray(vec![7.0, 8.0, 9.0]))
            );
        }
    }
    // a gain file whose bounds miss the model is refused with the file and parameter named
    let mut m = map.clone();
    m.insert("mode".into(), ParamValue::String("adaptive".into()));
    let mut hi = theta_param(&m, "adaptive.theta_max");
    let mu = theta_of(&physical().dynamics())[2];
    hi[2] = 0.9 * mu; // above theta_min (0.5 μ), below the model's μ
    m.insert("adaptive.theta_max".into(), ParamValue::DoubleArray(hi));
    let set = GainSet::from_params(&m, "test").unwrap();
    let f = dir.join("bad_bounds.yaml");
    std::fs::write(&f, set.to_yaml("rpp_controller", "")).unwrap();
    let e = candidate(&map, "gains_file", &Rv::String(f.display().to_string()), FQN).unwrap_err();
    assert!(e.contains("adaptive.theta_max") && e.contains("mu_kg"), "{e}");
}

#[test]
fn every_declared_parameter_is_described() {
    for k in startup(&[]).keys() {
        let d = controller_description(k).unwrap_or_else(|| panic!("controller parameter {k} has no description"));
        assert!(!d.0.is_empty());
    }
    for k in sim_defaults().keys() {
        assert!(sim_description(k).is_some(), "sim parameter {k} has no description");
    }
}

#[test]
fn sim_disturbance_parameters() {
    let p = SimParams::from_map(&sim_defaults()).unwrap();
    assert_eq!(p.disturbance_effort, Vector3::zeros());
    assert_eq!(p.disturbance_start_s, 0.0);
    let with = |k: &str, v: ParamValue| {
        let mut m = sim_defaults();
        m.insert(k.into(), v);
        SimParams::from_map(&m)
    };
    let p = with("disturbance.effort", ParamValue::DoubleArray(vec![1.0, -2.0, 3.0])).unwrap();
    assert_eq!(p.disturbance_effort, Vector3::new(1.0, -2.0, 3.0));
    let mut m = sim_defaults();
    m.insert(
        "disturbance.effort".into(),
        ParamValue::DoubleArray(vec![1.0, -2.0, 3.0]),
    );
    m.insert("disturbance.start".into(), ParamValue::Double(0.5));
    let p = SimParams::from_map(&m).unwrap();
    assert_eq!(disturbance_at(&p, 0.499), Vector3::zeros());
    assert_eq!(disturbance_at(&p, 0.5), Vector3::new(1.0, -2.0, 3.0));
    let bad = |k: &str, v: ParamValue, needle: &str| {
        let e = with(k, v).unwrap_err().to_string();
        assert!(e.contains(k) && e.contains(needle), "{e}");
    };
    bad(
        "disturbance.effort",
        ParamValue::DoubleArray(vec![1.0, 2.0]),
        "needs 3 values",
    );
    bad(
        "disturbance.effort",
        ParamValue::DoubleArray(vec![1.0, f64::NAN, 2.0]),
        "not finite",
    );
    bad("disturbance.effort", ParamValue::String("x".into()), "double array");
    bad("disturbance.start", ParamValue::Double(-1.0), ">= 0");
    bad("disturbance.start", ParamValue::Double(f64::INFINITY), "finite");
    bad(
        "disturbance.start",
        ParamValue::String("soon".into()),
        "must be a double",
    );
}

// ---------------------------------------------------------------------------------------
// AdaptiveState CDR

fn sample() -> AdaptiveState {
    AdaptiveState {
        header: Header {
            stamp: Time::new(7, 500),
            frame_id: "ab".into(),
        },
        names: THETA_NAMES[..2].iter().map(|s| s.to_string()).collect(),
        estimates: vec![1.5, -0.25],
        lower: vec![0.0, -1.0],
        upper: vec![3.0, 1.0],
        initial: vec![1.0, 0.0],
        joint_names: vec!["d2".into()],
        sliding: vec![0.125],
    }
}

/// CDR (little endian, XCDR1 alignment relative to the body) written by hand.
struct Cdr(Vec<u8>);

impl Cdr {
    fn align(&mut self, n: usize) {
        while self.0.len() % n != 0 {
            self.0.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn i32(&mut self, v: i32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.align(8);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }
    fn strings(&mut self, v: &[&str]) {
        self.u32(v.len() as u32);
        for s in v {
            self.string(s);
        }
    }
    fn doubles(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        for x in v {
            self.f64(*x);
        }
    }
}

#[test]
fn adaptive_state_cdr_matches_the_idl_layout() {
    let mut want = Cdr(Vec::new());
    want.i32(7);
    want.u32(500);
    want.string("ab");
    want.strings(&["j_a_kg_m2", "h_kg_m"]);
    want.doubles(&[1.5, -0.25]);
    want.doubles(&[0.0, -1.0]);
    want.doubles(&[3.0, 1.0]);
    want.doubles(&[1.0, 0.0]);
    want.strings(&["d2"]);
    want.doubles(&[0.125]);
    let mut got = Vec::new();
    to_writer_with_rep_id(&mut got, &sample(), RepresentationIdentifier::CDR_LE).unwrap();
    assert_eq!(got, want.0, "AdaptiveState CDR bytes");
    let (back, _) =
        deserialize_from_cdr_with_rep_id::<AdaptiveState>(&want.0, RepresentationIdentifier::CDR_LE).unwrap();
    assert_eq!(back, sample());
}
