//! The nodes' parameter schemas and the parameter protocol, without DDS: the schema and
//! the defaults agree; the README's tables are the schema's (`RPP_BLESS=1 cargo test
//! --test ros param_schema::` rewrites them); the store accepts the node's own
//! declarations and write-backs once each, validates every other change as a whole,
//! applies it into a fresh view and names what a gain file brought with it.

use crate::common::tmpdir;
use rpp_control::gains::{ParamMap, ParamValue};
use rpp_control::params::{ParamDefault, Schema, CONTROLLER, SIM};
use rpp_control::ros::node_params::{
    complete_controller_params, controller_defaults, expand_gains_file, sim_defaults, ControllerParams, ParamSources,
    SimParams,
};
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
        if p.per_joint() {
            // declared once per joint of the start-up model (theta1, d2, d3)
            let n = defaults.keys().filter(|k| schema.get(k) == Some(p)).count();
            assert_eq!(n, if schema.node == "rpp_controller" { 3 } else { 0 }, "{}", p.name);
            continue;
        }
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
fn readme_table(readme: &str, schema: &Schema) -> Option<(usize, usize)> {
    let open = format!("<!-- params: {} (generated from {}) -->\n", schema.node, schema.source);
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
        let (a, b) = readme_table(&readme, schema).unwrap_or_else(|| panic!("README has no table for {}", schema.node));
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
        t.contains("| `rate_hz` | double | 1000.0 | control loop rate (Hz); > 0, <= 20000 (read-only) |"),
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

#[test]
fn io_priority_is_below_the_loops_in_both_nodes() {
    let ctl = |pairs: &[(&str, i64)]| {
        let mut m = controller_defaults();
        for (k, v) in pairs {
            m.insert(k.to_string(), ParamValue::Integer(*v));
        }
        ControllerParams::from_map(&m).map(|p| (p.realtime_priority, p.realtime_io_priority))
    };
    let sim = |pairs: &[(&str, i64)]| {
        let mut m = sim_defaults();
        for (k, v) in pairs {
            m.insert(k.to_string(), ParamValue::Integer(*v));
        }
        SimParams::from_map(&m).map(|p| (p.realtime_priority, p.realtime_io_priority))
    };
    // automatic: priority - 10, 0 below 11
    assert_eq!(ctl(&[]).unwrap(), (50, 40));
    assert_eq!(sim(&[]).unwrap(), (50, 40));
    assert_eq!(ctl(&[("realtime.priority", 20)]).unwrap(), (20, 10));
    assert_eq!(sim(&[("realtime.priority", 5)]).unwrap(), (5, 0));
    assert_eq!(ctl(&[("realtime.priority", 0)]).unwrap(), (0, 0));
    // explicit: 0, or below the loop's
    assert_eq!(ctl(&[("realtime.io_priority", 0)]).unwrap(), (50, 0));
    assert_eq!(sim(&[("realtime.io_priority", 49)]).unwrap(), (50, 49));
    for (p, io) in [(50, 50), (50, 70), (0, 10)] {
        let pairs = [("realtime.priority", p), ("realtime.io_priority", io)];
        for e in [
            ctl(&pairs).unwrap_err().to_string(),
            sim(&pairs).unwrap_err().to_string(),
        ] {
            assert!(
                e.contains("realtime.io_priority")
                    && e.contains(&format!("{io} must be below realtime.priority ({p})")),
                "{e}"
            );
        }
    }
    // the declaration's bounds
    assert!(ctl(&[("realtime.io_priority", -2)])
        .unwrap_err()
        .to_string()
        .contains("realtime.io_priority"));
}

/// What the generated reading refuses, with the message naming the parameter and the rule
/// of the declaration (`src/params/*.yaml`).
fn refusal(schema: &str, name: &str, value: ParamValue) -> String {
    let mut map = if schema == "sim" {
        sim_defaults()
    } else {
        controller_defaults()
    };
    map.insert(name.to_string(), value);
    let e = if schema == "sim" {
        SimParams::from_map(&map).map(|_| ()).unwrap_err().to_string()
    } else {
        ControllerParams::from_map(&map).map(|_| ()).unwrap_err().to_string()
    };
    assert!(e.contains(&format!("`{name}`")), "{e}");
    e
}

#[test]
fn the_declared_rules_refuse_with_messages_that_name_them() {
    use ParamValue::*;
    let cases: [(&str, &str, ParamValue, &str); 18] = [
        ("ctl", "rate_hz", Double(0.0), "0 must be > 0"),
        ("ctl", "rate_hz", Double(20000.5), "20000.5 must be <= 20000"),
        ("ctl", "rate_hz", Integer(20001), "20001 must be <= 20000"),
        ("ctl", "state_timeout", Double(f64::INFINITY), "inf is not finite"),
        ("ctl", "realtime.priority", Integer(100), "100 must be in 0..=99"),
        ("ctl", "realtime.cpu", Integer(-2), "-2 must be in -1..=4095"),
        ("ctl", "state_publish_every", Integer(0), "0 must be in 1..=10000"),
        (
            "ctl",
            "mode",
            String("sliding".into()),
            "unknown mode `sliding` (one of pd, fuzzy_pd",
        ),
        ("ctl", "pd.kp", DoubleArray(vec![1.0, 2.0]), "needs 3 values, got 2"),
        (
            "ctl",
            "pd.kd",
            DoubleArray(vec![1.0, -2.0, 3.0]),
            "pd.kd[1] = -2 must be >= 0",
        ),
        (
            "ctl",
            "robust.lambda",
            DoubleArray(vec![1.0, 0.0, 3.0]),
            "robust.lambda[1] = 0 must be > 0",
        ),
        (
            "ctl",
            "realtime.spin",
            Double(0.0005),
            "must be -1 (automatic) or in [0, half the period = 0.0005 s)",
        ),
        (
            "sim",
            "joint_names",
            StringArray(vec!["a".into(), "b".into(), "a".into()]),
            "`a` is listed twice",
        ),
        (
            "sim",
            "joint_names",
            StringArray(vec!["a".into(), " ".into(), "c".into()]),
            "names must not be empty",
        ),
        ("sim", "noise.seed", Integer(-1), "-1 must be >= 0"),
        (
            "sim",
            "friction.coulomb",
            DoubleArray(vec![0.3, -8.0, 4.0]),
            "friction.coulomb[1] = -8 must be >= 0",
        ),
        (
            "sim",
            "friction.epsilon",
            DoubleArray(vec![0.01, 0.0, 0.01]),
            "friction.epsilon[1] = 0 must be > 0",
        ),
        (
            "sim",
            "timeout_action",
            String("coast".into()),
            "unknown timeout_action `coast` (one of brake, zero_effort)",
        ),
    ];
    for (schema, name, value, want) in cases {
        let e = refusal(schema, name, value.clone());
        assert!(e.contains(want), "{name} = {value:?}: {e}");
    }
    // a rule across parameters: lockstep needs stamped commands
    let mut map = sim_defaults();
    for (k, v) in [
        ("use_sim_time", Bool(true)),
        ("command_interface", String("float64_multi_array".into())),
    ] {
        map.insert(k.into(), v);
    }
    let e = SimParams::from_map(&map).unwrap_err().to_string();
    assert!(e.contains("`command_interface`") && e.contains("carry no stamp"), "{e}");
    map.insert("lockstep".into(), Bool(false));
    assert!(SimParams::from_map(&map).is_ok());
    // and the rule's edges are where the declaration puts them
    for (name, ok) in [
        ("rate_hz", Double(20000.0)),
        ("realtime.priority", Integer(0)),
        ("realtime.priority", Integer(99)),
        ("realtime.spin", Double(0.000499)),
        ("realtime.spin", Double(-1.0)),
    ] {
        let mut m = controller_defaults();
        m.insert(name.into(), ok.clone());
        ControllerParams::from_map(&m).unwrap_or_else(|e| panic!("{name} = {ok:?}: {e}"));
    }
}

#[test]
fn per_joint_parameters_follow_the_joint_names() {
    use rpp_control::ros::args::RosArgs;
    use rpp_control::ros::node_params::collect_with_sources;
    let d = controller_defaults();
    assert_eq!(d["constraints.d2.goal"], ParamValue::Double(0.0));
    assert_eq!(
        CONTROLLER.get("constraints.theta1.trajectory").unwrap().name,
        "constraints.<joint>.trajectory"
    );
    assert!(CONTROLLER.get("constraints.goal_time").is_some());
    assert!(CONTROLLER.get("constraints.a.b.goal").is_none());
    // renamed joints: their parameters, and a value given for one of them is read
    let argv = [
        "exe",
        "--ros-args",
        "-p",
        "joint_names:=[base, lift, reach]",
        "-p",
        "constraints.lift.goal:=0.02",
        "-p",
        "constraints.goal_time:=1.5",
    ];
    let args = RosArgs::parse(argv.iter().map(|s| s.to_string())).unwrap();
    let (mut map, sources) = collect_with_sources(controller_defaults(), &args, FQN).unwrap();
    complete_controller_params(&mut map, &sources);
    assert!(!map.contains_key("constraints.d2.goal"), "the defaults' names go");
    assert_eq!(map["constraints.reach.trajectory"], ParamValue::Double(0.0));
    let p = ControllerParams::from_map(&map).unwrap();
    assert_eq!(p.tolerances.goal[1].position, 0.02);
    assert_eq!(p.tolerances.goal[0].velocity, 0.01, "stopped_velocity_tolerance");
    assert_eq!(p.tolerances.goal_time_s, 1.5);
    map.insert("constraints.base.trajectory".into(), ParamValue::Double(-0.1));
    let e = ControllerParams::from_map(&map).unwrap_err().to_string();
    assert!(
        e.contains("`constraints.base.trajectory`") && e.contains("must be >= 0"),
        "{e}"
    );
}

#[test]
fn describe_ranges_come_from_the_bounding_rules() {
    use rpp_control::params::NumericRange;
    let range = |s: &Schema, n: &str| s.get(n).unwrap().range();
    assert_eq!(
        range(&CONTROLLER, "realtime.priority"),
        Some(NumericRange::Integer { from: 0, to: 99 })
    );
    assert_eq!(
        range(&CONTROLLER, "rate_hz"),
        Some(NumericRange::FloatingPoint { from: 0.0, to: 20000.0 })
    );
    assert_eq!(
        range(&SIM, "noise.seed"),
        Some(NumericRange::Integer { from: 0, to: i64::MAX })
    );
    assert_eq!(
        range(&SIM, "payload_kg"),
        Some(NumericRange::FloatingPoint {
            from: 0.0,
            to: f64::MAX
        })
    );
    // no range: arrays, strings and rules that are not bounds
    for n in ["pd.kp", "mode", "realtime.spin", "saturate"] {
        assert_eq!(range(&CONTROLLER, n), None, "{n}");
    }
    assert_eq!(
        CONTROLLER.get("pd.kp").unwrap().constraints(),
        "3 doubles, finite, >= 0"
    );
    assert_eq!(
        CONTROLLER.get("realtime.priority").unwrap().constraints(),
        "0..=99, 0 = the default scheduler"
    );
}

#[test]
fn every_custom_validator_named_exists_and_mode_lists_the_laws() {
    use rpp_control::params::{validators, Validation};
    for schema in [&CONTROLLER, &SIM] {
        for p in schema.params {
            for v in p.validations {
                if let Validation::Custom(id) = v {
                    assert!(
                        validators::get(id).is_some(),
                        "{}: {} uses unknown {id}",
                        schema.node,
                        p.name
                    );
                }
            }
            // every constant default passes its own rules
            if let Some(v) = p.default_value() {
                p.validate(&v, &controller_defaults())
                    .unwrap_or_else(|e| panic!("{}: default of {}: {e}", schema.node, p.name));
            }
        }
    }
    let modes = CONTROLLER.get("mode").unwrap().validations;
    assert_eq!(
        modes,
        &[Validation::OneOf(&rpp_control::control::MODE_NAMES)],
        "the declared modes are the laws of control::MODE_NAMES"
    );
}

#[test]
fn a_bad_gain_file_at_start_waits_for_configure_only_when_not_autostarting() {
    use rpp_control::ros::args::RosArgs;
    use rpp_control::ros::node_params::collect_with_sources;
    let dir = tmpdir("deferred_gains");
    let bad = dir.join("bad.yaml");
    std::fs::write(
        &bad,
        "rpp_controller:\n  ros__parameters:\n    mode: pd\n    pd: {kp: [1.0, 2.0]}\n",
    )
    .unwrap();
    let gains = format!("gains_file:={}", bad.display());
    let args = |extra: &[&str]| {
        let mut a = vec!["exe".to_string(), "--ros-args".into(), "-p".into(), gains.clone()];
        for e in extra {
            a.push("-p".into());
            a.push(e.to_string());
        }
        RosArgs::parse(a).unwrap()
    };
    // autostart (the default): the start fails, naming the file and the parameter
    let e = collect_with_sources(controller_defaults(), &args(&[]), FQN)
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.yaml") && e.contains("pd.kp"), "{e}");
    // waiting unconfigured: the set is the defaults with gains_file as given ...
    let (mut map, sources) =
        collect_with_sources(controller_defaults(), &args(&["lifecycle.autostart:=false"]), FQN).unwrap();
    complete_controller_params(&mut map, &sources);
    assert_eq!(map["mode"], ParamValue::String("fuzzy_pd".into()));
    let store = ParamStore::new(
        &CONTROLLER,
        FQN,
        map,
        ControllerParams::from_map,
        Some(expand_gains_file),
    )
    .unwrap();
    // ... and configure (the set read again, the gain file loaded) fails with the reason
    let e = store.revalidate("gains_file").unwrap_err();
    assert!(
        e.contains("bad.yaml") && e.contains("pd.kp") && e.contains("needs 3 values"),
        "{e}"
    );
    // once the file is fixed, configure succeeds with its gains
    std::fs::write(
        &bad,
        "rpp_controller:\n  ros__parameters:\n    mode: pd\n    pd: {kp: [1.0, 2.0, 3.0], kd: [4.0, 5.0, 6.0]}\n",
    )
    .unwrap();
    assert_eq!(store.revalidate("gains_file").unwrap().mode(), "pd");
}
