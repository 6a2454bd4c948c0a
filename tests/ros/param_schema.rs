//! The nodes' parameter schemas and the parameter protocol, without DDS: the schema and
//! the defaults agree; the README's tables are the schema's (`RPP_BLESS=1 cargo test
//! --test ros param_schema::` rewrites them); the store accepts the node's own
//! declarations and write-backs once each, validates every other change as a whole,
//! applies it into a fresh view and names what a gain file brought with it.

use crate::common::tmpdir;
use rpp_control::gains::{ParamMap, ParamValue};
use rpp_control::ros::node_params::{
    complete_controller_params, controller_defaults, expand_gains_file, sim_defaults, ControllerParams, ParamSources,
    SimParams,
};
use rpp_control::ros::param_schema::{ParamDefault, Schema, CONTROLLER, SIM};
use rpp_control::ros::param_store::ParamStore;

const FQN: &str = "/rpp_controller";

fn controller_store() -> ParamStore<ControllerParams> {
    let mut map = controller_defaults();
    complete_controller_params(&mut map, &ParamSources::new());
    ParamStore::new(
        &CONTROLLER,
        FQN,
        map,
        ControllerParams::from_map,
        Some(expand_gains_file),
    )
    .unwrap()
}

fn sim_store() -> ParamStore<SimParams> {
    ParamStore::new(&SIM, "/rpp_sim", sim_defaults(), SimParams::from_map, None).unwrap()
}

/// Every declared default is in the schema with the right type, and every schema entry
/// that is not `Absent` has a default.
fn schema_matches_defaults(schema: &Schema, defaults: &ParamMap) {
    for (k, v) in defaults {
        let spec = schema
            .get(k)
            .unwrap_or_else(|| panic!("{}: default {k} is not in the schema", schema.node));
        assert!(
            spec.kind.accepts(v),
            "{}: {k} = {v:?} is not a {}",
            schema.node,
            spec.kind.name()
        );
    }
    for p in schema.params {
        let declared = defaults.contains_key(p.name);
        let absent = matches!(p.default, ParamDefault::Absent(_));
        assert_eq!(
            declared, !absent,
            "{}: {} declared {declared}, absent {absent}",
            schema.node, p.name
        );
        assert!(!p.description.is_empty(), "{} has no description", p.name);
    }
    let mut names: Vec<_> = schema.params.iter().map(|p| p.name).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), schema.params.len(), "{}: a name twice", schema.node);
}

#[test]
fn schemas_and_defaults_agree() {
    schema_matches_defaults(&CONTROLLER, &controller_defaults());
    schema_matches_defaults(&SIM, &sim_defaults());
    // the constants of the schema are the values the modes were tuned and tested with
    let d = controller_defaults();
    assert_eq!(
        d["fuzzy_direct.kd_base"],
        ParamValue::DoubleArray(vec![30.0, 150.0, 80.0])
    );
    assert_eq!(d["mode"], ParamValue::String("fuzzy_pd".into()));
    assert_eq!(
        sim_defaults()["initial_position"],
        ParamValue::DoubleArray(vec![30f64.to_radians(), 0.1, 0.5])
    );
    // the sim's parameters are all read-only
    assert!(SIM.params.iter().all(|p| p.read_only));
}

/// The README's table between `<!-- params: NODE -->` and `<!-- /params -->`.
fn readme_table(readme: &str, node: &str) -> Option<(usize, usize)> {
    let open = format!("<!-- params: {node} (generated from src/ros/param_schema.rs) -->\n");
    let a = readme.find(&open)? + open.len();
    let b = a + readme[a..].find("<!-- /params -->")?;
    Some((a, b))
}

#[test]
fn readme_tables_are_the_schemas() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    let mut readme = std::fs::read_to_string(&path).unwrap();
    let bless = std::env::var_os("RPP_BLESS").is_some();
    for schema in [&CONTROLLER, &SIM] {
        let (a, b) =
            readme_table(&readme, schema.node).unwrap_or_else(|| panic!("README has no table for {}", schema.node));
        let want = schema.markdown_table();
        if bless {
            readme.replace_range(a..b, &want);
        } else {
            assert_eq!(
                readme[a..b],
                want,
                "README's {} table differs from the schema: RPP_BLESS=1 cargo test --test ros param_schema::",
                schema.node
            );
        }
    }
    if bless {
        std::fs::write(&path, readme).unwrap();
    }
}

#[test]
fn declarations_are_taken_once_then_read_only_is_refused() {
    let mut s = controller_store();
    let decl = s.declarations();
    assert_eq!(decl.len(), s.map().len());
    // ros2-client validates and applies every declared value: taken as is, nothing applied
    for (k, v) in &decl {
        s.propose(k, v).unwrap_or_else(|e| panic!("declaration {k}: {e}"));
        assert!(s.commit(k, v).is_none(), "declaration {k} applied as a change");
    }
    // after start-up the same value of a read-only parameter is refused
    let e = s.propose("rate_hz", &ParamValue::Double(1000.0)).unwrap_err();
    assert!(e.contains("rate_hz") && e.contains("read-only"), "{e}");
    let e = s.propose("no_such", &ParamValue::Double(1.0)).unwrap_err();
    assert!(
        e.contains("no_such") && e.contains("not a parameter of rpp_controller"),
        "{e}"
    );
    let e = s.propose("state_timeout", &ParamValue::String("x".into())).unwrap_err();
    assert!(e.contains("state_timeout") && e.contains("must be a double"), "{e}");
}

#[test]
fn a_change_is_validated_as_a_whole_and_applied_into_a_fresh_view() {
    let mut s = controller_store();
    let before = s.map().clone();
    // refused: the set and the view stay, and nothing is pending
    let e = s.propose("state_timeout", &ParamValue::Double(-1.0)).unwrap_err();
    assert!(e.contains("state_timeout") && e.contains("> 0"), "{e}");
    assert_eq!(s.map(), &before);
    assert!(s.commit("state_timeout", &ParamValue::Double(-1.0)).is_none());
    // a mode whose gains are refused by the whole-set rules (robust needs θ inside its bounds)
    let v = ParamValue::DoubleArray(vec![0.0; 8]);
    let e = s.propose("robust.theta_max", &v).unwrap_err();
    assert!(e.contains("robust.theta_m") && e.contains("theta_max = 0"), "{e}");
    // accepted (an integer where a double is declared, as `ros2 param set … 1` sends)
    s.propose("state_timeout", &ParamValue::Integer(1)).unwrap();
    let a = s.commit("state_timeout", &ParamValue::Integer(1)).unwrap();
    assert_eq!(a.view.state_timeout_s, 1.0);
    assert_eq!(s.view().state_timeout_s, 1.0);
    assert_eq!(a.previous["state_timeout"], ParamValue::Double(0.2));
    assert!(a.mirror.is_empty(), "{:?}", a.mirror);
    // a commit for another name than the proposal applies nothing
    s.propose("saturate", &ParamValue::Bool(false)).unwrap();
    assert!(s.commit("diagnostics_period", &ParamValue::Double(2.0)).is_none());
    assert!(s.view().saturate);
}

#[test]
fn a_gain_file_brings_its_values_to_mirror_back_once() {
    let dir = tmpdir("param_store");
    let f = dir.join("pd.yaml");
    std::fs::write(
        &f,
        "rpp_controller:\n  ros__parameters:\n    mode: pd\n    pd:\n      kp: [100.0, 110.0, 120.0]\n      kd: [20.0, 21.0, 22.0]\n",
    )
    .unwrap();
    let mut s = controller_store();
    let path = ParamValue::String(f.display().to_string());
    s.propose("gains_file", &path).unwrap();
    let a = s.commit("gains_file", &path).unwrap();
    assert_eq!(a.view.mode(), "pd");
    let mirror: ParamMap = a.mirror.iter().cloned().collect();
    assert_eq!(mirror.get("mode"), Some(&ParamValue::String("pd".into())));
    assert_eq!(
        mirror.get("pd.kp"),
        Some(&ParamValue::DoubleArray(vec![100.0, 110.0, 120.0]))
    );
    assert!(!mirror.contains_key("gains_file"), "the set value is not mirrored");
    assert!(
        !mirror.contains_key("state_timeout"),
        "unchanged values are not mirrored"
    );
    // the write-backs are taken as they are, once each
    for (k, v) in &a.mirror {
        s.propose(k, v).unwrap();
        assert!(s.commit(k, v).is_none());
    }
    // later, the same value is an ordinary change again (validated, applied)
    let kp = ParamValue::DoubleArray(vec![100.0, 110.0, 120.0]);
    s.propose("pd.kp", &kp).unwrap();
    assert!(s.commit("pd.kp", &kp).is_some());
    // a broken file is refused naming it, and the set stays
    std::fs::write(
        &f,
        "rpp_controller:\n  ros__parameters:\n    mode: pd\n    pd:\n      kp: [1.0]\n",
    )
    .unwrap();
    let before = s.map().clone();
    let e = s.propose("gains_file", &path).unwrap_err();
    assert!(e.contains("pd.kp"), "{e}");
    assert_eq!(s.map(), &before);
}

#[test]
fn the_sim_refuses_every_change_but_takes_its_declarations() {
    let mut s = sim_store();
    for (k, v) in s.declarations() {
        s.propose(&k, &v).unwrap();
        assert!(s.commit(&k, &v).is_none());
    }
    for p in SIM.params {
        let v = s.map().get(p.name).cloned().unwrap_or(ParamValue::StringArray(vec![]));
        let e = s.propose(p.name, &v).unwrap_err();
        assert!(
            e.contains(p.name) && e.contains("read-only") && e.contains("rpp_sim"),
            "{e}"
        );
    }
}

#[test]
fn the_tables_show_types_defaults_and_read_only() {
    let t = CONTROLLER.markdown_table();
    assert!(
        t.contains("| `rate_hz` | double | 1000.0 | control loop rate (Hz); finite, > 0, <= 20000 (read-only) |"),
        "{t}"
    );
    assert!(t.contains("| `fuzzy_pid.ki` | double array | [1000]×3 |"), "{t}");
    assert!(t.contains("| `adaptive.kd` | double array | [60, 250, 150] |"), "{t}");
    assert!(t.contains("| `gains_file` | string | `\"\"` |"), "{t}");
    // a | inside a cell is escaped
    assert!(t.contains("\\|∫e\\|"), "{t}");
    assert_eq!(t.lines().count(), CONTROLLER.params.len() + 2);
}

#[test]
fn state_grace_and_spin_are_bounded_by_the_period() {
    let with = |pairs: &[(&str, ParamValue)]| {
        let mut m = controller_defaults();
        for (k, v) in pairs {
            m.insert(k.to_string(), v.clone());
        }
        ControllerParams::from_map(&m)
    };
    // default: automatic grace min(250 µs, T/4), automatic spin min(20 µs, T/20)
    let p = with(&[]).unwrap();
    assert_eq!((p.state_grace_s, p.realtime_spin_s), (2.5e-4, 2e-5));
    let spin_at = |rate: f64| with(&[("rate_hz", ParamValue::Double(rate))]).unwrap().realtime_spin_s;
    assert_eq!((spin_at(2000.0), spin_at(5000.0), spin_at(10000.0)), (2e-5, 1e-5, 5e-6));
    assert_eq!(
        with(&[("realtime.spin", ParamValue::Double(0.0))])
            .unwrap()
            .realtime_spin_s,
        0.0
    );
    assert_eq!(
        with(&[("state_grace", ParamValue::Double(0.0))]).unwrap().state_grace_s,
        0.0
    );
    let g = |rate: f64| {
        with(&[
            ("rate_hz", ParamValue::Double(rate)),
            ("state_grace", ParamValue::Double(-1.0)),
        ])
    };
    assert_eq!(g(1000.0).unwrap().state_grace_s, 2.5e-4);
    assert_eq!(g(5000.0).unwrap().state_grace_s, 5e-5);
    for (name, v) in [
        ("state_grace", 6e-4),
        ("state_grace", -0.5),
        ("realtime.spin", 5e-4),
        ("realtime.spin", f64::NAN),
        ("realtime.spin", -0.5),
    ] {
        let e = with(&[(name, ParamValue::Double(v))]).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains("half the period"), "{e}");
    }
    assert_eq!(
        with(&[("realtime.spin", ParamValue::Double(3e-5))])
            .unwrap()
            .realtime_spin_s,
        3e-5
    );
}
