//! ROS 2 command-line arguments, as `ros2 run` and `ros2 launch` pass them.

use rpp_control::params::ParamValue;
use rpp_control::ros::args::*;
use std::path::PathBuf;

fn parse(args: &[&str]) -> RosArgs {
    RosArgs::parse(args.iter().copied()).unwrap_or_else(|e| panic!("{args:?}: {e}"))
}

fn parse_err(args: &[&str]) -> RosArgsError {
    match RosArgs::parse(args.iter().copied()) {
        Ok(a) => panic!("{args:?} should fail, parsed as {a:?}"),
        Err(e) => e,
    }
}

fn value(v: &str) -> ParamValue {
    ParamValue::parse(v).unwrap_or_else(|e| panic!("{v}: {e}"))
}

// ---------------------------------------------------------------------------------------
// The forms launch and run produce
// ---------------------------------------------------------------------------------------

#[test]
fn exact_ros2_launch_form() {
    // launch_ros.actions.Node(executable=PATH, name='x', parameters=[{...}]) runs this.
    let a = parse(&[
        "/opt/rpp/bin/rpp_controller",
        "--ros-args",
        "-r",
        "__node:=x",
        "--params-file",
        "/tmp/launch_params_abcd",
    ]);
    assert_eq!(a.program.as_deref(), Some("/opt/rpp/bin/rpp_controller"));
    assert!(a.user_args.is_empty());
    assert!(a.has_ros_args);
    assert_eq!(a.node_name.as_deref(), Some("x"));
    assert_eq!(a.namespace, None);
    assert_eq!(a.params_files, vec![PathBuf::from("/tmp/launch_params_abcd")]);
    assert!(a.params.is_empty() && a.remaps.is_empty());
    assert_eq!(a.node_name_or("rpp_controller"), "x");
    assert_eq!(a.namespace_or_root(), "/");
    assert_eq!(a.fully_qualified_node_name("rpp_controller"), "/x");
}

#[test]
fn launch_with_namespace_and_several_params_files() {
    let a = parse(&[
        "exe",
        "--ros-args",
        "-r",
        "__node:=rpp_controller",
        "-r",
        "__ns:=/arm1",
        "--params-file",
        "/tmp/launch_params_1",
        "--params-file",
        "/tmp/launch_params_2",
        "-r",
        "joint_states:=/plant/joint_states",
    ]);
    assert_eq!(a.namespace.as_deref(), Some("/arm1"));
    assert_eq!(
        a.params_files,
        vec![
            PathBuf::from("/tmp/launch_params_1"),
            PathBuf::from("/tmp/launch_params_2")
        ]
    );
    assert_eq!(
        a.remaps,
        vec![("joint_states".to_string(), "/plant/joint_states".to_string())]
    );
    assert_eq!(a.fully_qualified_node_name("ignored"), "/arm1/rpp_controller");
}

#[test]
fn ros2_run_with_a_double_parameter() {
    let a = parse(&["rpp_controller", "--ros-args", "-p", "kp:=12.5"]);
    assert_eq!(a.params, vec![("kp".to_string(), ParamValue::Double(12.5))]);
    assert_eq!(a.param("kp"), Some(&ParamValue::Double(12.5)));
    assert_eq!(a.param("kp").and_then(ParamValue::as_f64), Some(12.5));
    assert_eq!(a.param("kd"), None);
    let long = parse(&["exe", "--ros-args", "--param", "kp:=12.5"]);
    assert_eq!(long.params, a.params);
}

#[test]
fn user_args_sections_and_end_token() {
    let a = parse(&[
        "exe",
        "--config",
        "c.yaml",
        "--ros-args",
        "-p",
        "a:=1",
        "--",
        "positional",
        "--ros-args",
        "--ros-args",
        "-p",
        "b:=two",
        "--",
        "--",
        "tail",
    ]);
    // The first `--` after a ROS section ends it; a `--` outside a section is the
    // program's.
    assert_eq!(a.user_args, ["--config", "c.yaml", "positional", "--", "tail"]);
    assert_eq!(
        a.params,
        vec![
            ("a".to_string(), ParamValue::Integer(1)),
            ("b".to_string(), ParamValue::String("two".into()))
        ]
    );
    // Without --ros-args everything is the program's, even ROS-looking flags.
    let plain = parse(&["exe", "-p", "kp:=1", "-r", "__ns:=/x"]);
    assert_eq!(plain.user_args, ["-p", "kp:=1", "-r", "__ns:=/x"]);
    assert!(!plain.has_ros_args && plain.params.is_empty());
    // parse_args takes no program name.
    let b = RosArgs::parse_args(["--ros-args", "-p", "a:=1"]).unwrap();
    assert_eq!(b.program, None);
    assert_eq!(b.param("a"), Some(&ParamValue::Integer(1)));
    assert_eq!(RosArgs::parse(Vec::<String>::new()).unwrap(), RosArgs::default());
}

// ---------------------------------------------------------------------------------------
// Parameter value typing (rcl_yaml_param_parser's rules)
// ---------------------------------------------------------------------------------------

#[test]
fn scalar_typing_follows_rcl() {
    for t in ["true", "True", "TRUE", "yes", "on", "Y", "y"] {
        assert_eq!(value(t), ParamValue::Bool(true), "{t}");
    }
    for f in ["false", "False", "no", "Off", "N", "n"] {
        assert_eq!(value(f), ParamValue::Bool(false), "{f}");
    }
    assert_eq!(value("3"), ParamValue::Integer(3));
    assert_eq!(value("-7"), ParamValue::Integer(-7));
    assert_eq!(value("+7"), ParamValue::Integer(7));
    assert_eq!(value("0x1F"), ParamValue::Integer(31));
    assert_eq!(value("010"), ParamValue::Integer(8)); // strtol base 0: octal
    assert_eq!(value("09"), ParamValue::Double(9.0)); // not octal, but strtod takes it
    assert_eq!(value("-9223372036854775808"), ParamValue::Integer(i64::MIN));
    assert_eq!(value("9223372036854775808"), ParamValue::Double(9.223372036854776e18));
    assert_eq!(value("3.0"), ParamValue::Double(3.0));
    assert_eq!(value("12.5"), ParamValue::Double(12.5));
    assert_eq!(value("1e-3"), ParamValue::Double(1e-3));
    assert_eq!(value(".5"), ParamValue::Double(0.5));
    assert_eq!(value(".inf"), ParamValue::Double(f64::INFINITY));
    assert_eq!(value("-.inf"), ParamValue::Double(f64::NEG_INFINITY));
    assert!(matches!(value(".nan"), ParamValue::Double(d) if d.is_nan()));
    assert!(matches!(value("nan"), ParamValue::Double(d) if d.is_nan()));
    assert_eq!(value("inf"), ParamValue::Double(f64::INFINITY));
    assert_eq!(value("-Infinity"), ParamValue::Double(f64::NEG_INFINITY));
    assert!(matches!(value("NaN"), ParamValue::Double(d) if d.is_nan()));
    assert_eq!(value("hello"), ParamValue::String("hello".into()));
    assert_eq!(value("fuzzy_pd"), ParamValue::String("fuzzy_pd".into()));
    assert_eq!(value("hello world"), ParamValue::String("hello world".into()));
    assert_eq!(value("1_000"), ParamValue::String("1_000".into()));
    assert_eq!(value("0x"), ParamValue::String("0x".into()));
    assert_eq!(value("1.2.3"), ParamValue::String("1.2.3".into()));
    assert_eq!(
        value("/path/to/file.yaml"),
        ParamValue::String("/path/to/file.yaml".into())
    );
    assert_eq!(value("null"), ParamValue::String("null".into()));
    // Quoted → always a string.
    assert_eq!(value("'3'"), ParamValue::String("3".into()));
    assert_eq!(value("\"true\""), ParamValue::String("true".into()));
    assert_eq!(value("''"), ParamValue::String(String::new()));
    assert_eq!(value("'it''s'"), ParamValue::String("it's".into()));
    assert_eq!(value("\"a\\\"b\\n\""), ParamValue::String("a\"b\n".into()));
    // Surrounding spaces and YAML comments go.
    assert_eq!(value("  4  "), ParamValue::Integer(4));
    assert_eq!(value("4 # comment"), ParamValue::Integer(4));
}

#[test]
fn array_typing() {
    assert_eq!(value("[1.0, 2.0]"), ParamValue::DoubleArray(vec![1.0, 2.0]));
    assert_eq!(value("[1, 2, 3]"), ParamValue::IntegerArray(vec![1, 2, 3]));
    assert_eq!(value("[true, off]"), ParamValue::BoolArray(vec![true, false]));
    assert_eq!(
        value("[joint_1, 'joint 2', \"a,b\"]"),
        ParamValue::StringArray(vec!["joint_1".into(), "joint 2".into(), "a,b".into()])
    );
    assert_eq!(value("[1.5,]"), ParamValue::DoubleArray(vec![1.5]));
    assert_eq!(value("[ 0.1 ,0.2 ]"), ParamValue::DoubleArray(vec![0.1, 0.2]));
    assert_eq!(value("[1.0, 2.0]").as_f64_array(), Some(vec![1.0, 2.0]));
    assert_eq!(value("[1, 2]").as_f64_array(), Some(vec![1.0, 2.0]));
    assert_eq!(value("[1, 2]").type_name(), "integer array");
    for bad in [
        "[1, 2.5]", "[]", "[ ]", "[1,,2]", "[1, [2]]", "[1, 2", "{a: 1}", "['x, 1]",
    ] {
        assert!(ParamValue::parse(bad).is_err(), "{bad} should be refused");
    }
    let e = ParamValue::parse("[1, 2.5]").unwrap_err();
    assert!(e.contains("integer") && e.contains("double"), "{e}");
}

#[test]
fn bad_scalar_values() {
    for bad in ["", "   ", "'unterminated", "\"x", "a: b", "'a'b'", "\"\\q\""] {
        assert!(ParamValue::parse(bad).is_err(), "`{bad}` should be refused");
    }
}

#[test]
fn param_helpers() {
    assert_eq!(ParamValue::Integer(12).as_f64(), Some(12.0));
    assert_eq!(ParamValue::Bool(true).as_f64(), None);
    assert_eq!(ParamValue::Bool(true).as_bool(), Some(true));
    assert_eq!(ParamValue::Integer(3).as_i64(), Some(3));
    assert_eq!(ParamValue::String("s".into()).as_str(), Some("s"));
    assert_eq!(
        value("[a, b]").as_string_array(),
        Some(&["a".to_string(), "b".to_string()][..])
    );
    assert_eq!(ParamValue::Double(1.5).to_yaml(), serde_yaml::Value::from(1.5));
    assert_eq!(value("[1, 2]").to_yaml(), serde_yaml::to_value(vec![1i64, 2]).unwrap());
    assert_eq!(ParamValue::Double(3.0).to_string(), "3.0");
    assert_eq!(ParamValue::String("a b".into()).to_string(), "\"a b\"");
    let types: Vec<&str> = ["true", "1", "1.0", "s", "[true]", "[1]", "[1.0]", "[s]"]
        .iter()
        .map(|v| value(v).type_name())
        .collect();
    assert_eq!(
        types,
        [
            "bool",
            "integer",
            "double",
            "string",
            "bool array",
            "integer array",
            "double array",
            "string array"
        ]
    );
}

#[test]
fn params_in_order_last_wins_dotted_names_and_values_with_separators() {
    let a = parse(&[
        "exe",
        "--ros-args",
        "-p",
        "gains.kp:=[1.0, 2.0, 3.0]",
        "-p",
        "use_sim_time:=true",
        "-p",
        "gains.kp:=[4.0, 5.0, 6.0]",
        "-p",
        "note:=a:=b",
        "-p",
        "mode:='pd'",
    ]);
    assert_eq!(a.params.len(), 5);
    assert_eq!(a.param("gains.kp"), Some(&ParamValue::DoubleArray(vec![4.0, 5.0, 6.0])));
    assert_eq!(a.param("use_sim_time"), Some(&ParamValue::Bool(true)));
    assert_eq!(a.param("note"), Some(&ParamValue::String("a:=b".into())));
    assert_eq!(a.param("mode").and_then(ParamValue::as_str), Some("pd"));
}

// ---------------------------------------------------------------------------------------
// Remaps, names, namespaces
// ---------------------------------------------------------------------------------------

#[test]
fn namespace_normalisation() {
    let ns = |v: &str| parse(&["e", "--ros-args", "-r", &format!("__ns:={v}")]).namespace;
    assert_eq!(ns("/arm").as_deref(), Some("/arm"));
    assert_eq!(ns("arm").as_deref(), Some("/arm"));
    assert_eq!(ns("/arm/").as_deref(), Some("/arm"));
    assert_eq!(ns("a/b_2").as_deref(), Some("/a/b_2"));
    assert_eq!(ns("/").as_deref(), Some("/"));
    assert_eq!(normalize_namespace("left_arm").unwrap(), "/left_arm");
    for bad in ["/a//b", "/a-b", "/a b", "/ä", "/1arm", "/arm/2", ""] {
        let e = parse_err(&["e", "--ros-args", "-r", &format!("__ns:={bad}")]);
        assert!(matches!(e, RosArgsError::InvalidNamespace { .. }), "{bad}: {e:?}");
        assert!(
            e.to_string().contains(&format!("__ns:={bad}")),
            "message names the argument: {e}"
        );
    }
}

#[test]
fn node_name_rules() {
    assert_eq!(
        parse(&["e", "--ros-args", "-r", "__name:=alias"]).node_name.as_deref(),
        Some("alias")
    );
    assert_eq!(
        parse(&["e", "--ros-args", "--remap", "__node:=_n2"])
            .node_name
            .as_deref(),
        Some("_n2")
    );
    for bad in ["2fast", "a-b", "a/b", "", "ä"] {
        let e = parse_err(&["e", "--ros-args", "-r", &format!("__node:={bad}")]);
        assert!(matches!(e, RosArgsError::InvalidNodeName { .. }), "{bad}: {e:?}");
    }
    assert!(validate_node_name("rpp_controller").is_ok());
    assert!(validate_node_name(&"a".repeat(256)).is_err());
}

#[test]
fn first_remap_wins_like_rcl() {
    let a = parse(&[
        "e",
        "--ros-args",
        "-r",
        "__ns:=/foo",
        "-r",
        "__ns:=/bar",
        "-r",
        "__node:=one",
        "-r",
        "__node:=two",
        "-r",
        "x:=first",
        "-r",
        "x:=second",
    ]);
    assert_eq!(a.namespace.as_deref(), Some("/foo"));
    assert_eq!(a.node_name.as_deref(), Some("one"));
    assert_eq!(a.resolve_topic("x", "/"), "/first");
}

#[test]
fn node_targeted_rules() {
    let argv = [
        "e",
        "--ros-args",
        "-r",
        "rpp_sim:__ns:=/sim",
        "-r",
        "rpp_controller:__node:=ctrl",
        "-r",
        "ctrl:__ns:=/arm",
        "-r",
        "ctrl:joint_states:=/plant/js",
        "-r",
        "rpp_sim:joint_states:=/other",
        "-p",
        "ctrl:kp:=2.0",
        "-p",
        "rpp_sim:kp:=9.0",
        "-p",
        "kd:=1",
    ];
    // Without the node's name nothing targeted applies; it is all kept.
    let plain = RosArgs::parse(argv).unwrap();
    assert_eq!(plain.node_name, None);
    assert_eq!(plain.namespace, None);
    assert_eq!(plain.params, vec![("kd".to_string(), ParamValue::Integer(1))]);
    assert_eq!(plain.targeted.len(), 7);
    assert!(plain
        .targeted
        .iter()
        .any(|r| r.target() == "rpp_sim" && matches!(r, TargetedRule::Namespace { .. })));

    // For the controller: __node matches its code name, the rest its final name `ctrl`.
    let c = RosArgs::parse_for_node(argv, "rpp_controller").unwrap();
    assert_eq!(c.node_name.as_deref(), Some("ctrl"));
    assert_eq!(c.namespace.as_deref(), Some("/arm"));
    assert_eq!(c.remaps, vec![("joint_states".to_string(), "/plant/js".to_string())]);
    assert_eq!(c.param("kp"), Some(&ParamValue::Double(2.0)));
    assert_eq!(c.param("kd"), Some(&ParamValue::Integer(1)));
    assert_eq!(c.resolve_topic("joint_states", "/arm"), "/plant/js");
    assert!(c.targeted.iter().all(|r| r.target() == "rpp_sim"));
    assert_eq!(c.default_node_name.as_deref(), Some("rpp_controller"));

    // For the sim.
    let s = RosArgs::parse_for_node(argv, "rpp_sim").unwrap();
    assert_eq!(s.node_name, None);
    assert_eq!(s.namespace.as_deref(), Some("/sim"));
    assert_eq!(s.param("kp"), Some(&ParamValue::Double(9.0)));
    assert_eq!(s.resolve_topic("joint_states", "/sim"), "/other");

    // A node prefix is a node-name token, never a path.
    let f = RosArgs::parse_for_node(
        ["e", "--ros-args", "-r", "__ns:=/arm", "-p", "arm/rpp_controller:x:=1"],
        "rpp_controller",
    );
    assert!(matches!(f, Err(RosArgsError::InvalidNodeName { .. })), "{f:?}");
    assert!(RosArgs::parse_for_node(["e"], "bad-name").is_err());
}

#[test]
fn topic_resolution() {
    let a = parse(&[
        "e",
        "--ros-args",
        "-r",
        "__node:=rpp_controller",
        "-r",
        "joint_states:=measured",
        "-r",
        "/abs/in:=/abs/out",
        "-r",
        "~/priv:=~/renamed",
        "-r",
        "rosservice://srv:=other_srv",
        "-r",
        "rostopic://only_topic:=t2",
    ]);
    // No remap.
    assert_eq!(a.resolve_topic("joint_commands", "/arm"), "/arm/joint_commands");
    assert_eq!(a.resolve_topic("joint_commands", "/"), "/joint_commands");
    assert_eq!(a.resolve_topic("joint_commands", "arm"), "/arm/joint_commands");
    assert_eq!(a.resolve_topic("/diagnostics", "/arm"), "/diagnostics");
    assert_eq!(
        a.resolve_topic("rpp_controller/fuzzy_state", "/arm"),
        "/arm/rpp_controller/fuzzy_state"
    );
    assert_eq!(a.resolve_topic("~/x", "/arm"), "/arm/rpp_controller/x");
    assert_eq!(a.resolve_topic("~/x", "/"), "/rpp_controller/x");
    assert_eq!(a.resolve_topic("~", "/arm"), "/arm/rpp_controller");
    assert_eq!(a.resolve_topic("{node}/y", "/arm"), "/arm/rpp_controller/y");
    // Remaps match after expansion, in the node's namespace.
    assert_eq!(a.resolve_topic("joint_states", "/arm"), "/arm/measured");
    assert_eq!(a.resolve_topic("/arm/joint_states", "/arm"), "/arm/measured");
    assert_eq!(a.resolve_topic("/joint_states", "/arm"), "/joint_states");
    assert_eq!(a.resolve_topic("/abs/in", "/arm"), "/abs/out");
    assert_eq!(a.resolve_topic("~/priv", "/arm"), "/arm/rpp_controller/renamed");
    // Typed rules.
    assert_eq!(a.resolve_topic("srv", "/"), "/srv");
    assert_eq!(
        a.try_resolve_service("srv", "rpp_controller", "/").unwrap(),
        "/other_srv"
    );
    assert_eq!(a.resolve_topic("only_topic", "/"), "/t2");
    assert_eq!(
        a.try_resolve_service("only_topic", "rpp_controller", "/").unwrap(),
        "/only_topic"
    );
    // Validation in the fallible form.
    for bad in ["", "a//b", "a b", "1abc", "x/", "~x", "{nope}"] {
        assert!(
            a.try_resolve_topic(bad, "rpp_controller", "/").is_err(),
            "`{bad}` should be refused"
        );
    }
    assert_eq!(
        expand_topic_name("joint_states", "n", "/arm").unwrap(),
        "/arm/joint_states"
    );
    // The infallible form never panics on junk.
    let _ = a.resolve_topic("", "");
    let _ = a.resolve_topic("{", "/");
}

#[test]
fn tilde_uses_the_default_node_name_when_not_remapped() {
    let mut a = parse(&["e", "--ros-args", "-r", "__ns:=/arm"]);
    a.apply_node("rpp_sim").unwrap();
    assert_eq!(
        a.resolve_topic("~/status", a.namespace_or_root()),
        "/arm/rpp_sim/status"
    );
}

#[test]
fn remap_errors() {
    for (rule, want) in [
        ("no_separator", "FROM:=TO"),
        (":=x", "empty"),
        ("x:=", "empty"),
        ("a/*:=b", "wildcard"),
        ("a:=b c", "not allowed"),
        ("__foo:=x", "__foo"),
        ("a:=b//c", "repeated"),
        ("bad-node:a:=b", "bad-node"),
    ] {
        let e = parse_err(&["e", "--ros-args", "-r", rule]);
        let msg = e.to_string();
        assert!(msg.contains(rule), "message names `{rule}`: {msg}");
        assert!(msg.contains(want), "`{rule}`: {msg}");
    }
}

// ---------------------------------------------------------------------------------------
// Errors name the offending argument
// ---------------------------------------------------------------------------------------

#[test]
fn missing_values() {
    for flag in [
        "-p",
        "--param",
        "-r",
        "--remap",
        "--params-file",
        "--log-level",
        "-e",
        "--enclave",
        "--log-config-file",
        "--log-file-name",
    ] {
        let e = parse_err(&["exe", "--ros-args", flag]);
        assert!(
            matches!(&e, RosArgsError::MissingValue { flag: f, .. } if f == flag),
            "{flag}: {e:?}"
        );
        assert!(e.to_string().contains(&format!("`{flag}`")), "{e}");
    }
}

#[test]
fn param_rule_errors() {
    let e = parse_err(&["exe", "--ros-args", "-p", "kp=12.5"]);
    assert!(matches!(e, RosArgsError::MissingSeparator { .. }), "{e:?}");
    assert!(e.to_string().contains("-p kp=12.5"), "{e}");

    let e = parse_err(&["exe", "--ros-args", "-p", ":=1"]);
    assert!(matches!(e, RosArgsError::EmptyName { .. }), "{e:?}");
    assert!(e.to_string().contains("parameter name"), "{e}");

    let e = parse_err(&["exe", "--ros-args", "-p", "kp:="]);
    assert!(matches!(e, RosArgsError::InvalidParamValue { .. }), "{e:?}");
    assert!(e.to_string().contains("-p kp:="), "{e}");

    let e = parse_err(&["exe", "--ros-args", "-p", "k p:=1"]);
    assert!(matches!(e, RosArgsError::InvalidParamName { .. }), "{e:?}");
    let e = parse_err(&["exe", "--ros-args", "-p", "a..b:=1"]);
    assert!(matches!(e, RosArgsError::InvalidParamName { .. }), "{e:?}");
    let e = parse_err(&["exe", "--ros-args", "-p", "gains:=[1, 2.0]"]);
    assert!(e.to_string().contains("gains:=[1, 2.0]"), "{e}");
    let e = parse_err(&["exe", "--ros-args", "-p", "2bad:x:=1"]);
    assert!(matches!(e, RosArgsError::InvalidNodeName { .. }), "{e:?}");
}

#[test]
fn unknown_ros_argument_is_refused() {
    let e = parse_err(&["exe", "--ros-args", "--frobnicate"]);
    assert_eq!(
        e,
        RosArgsError::UnknownRosArg {
            arg: "--frobnicate".into()
        }
    );
    assert!(e.to_string().contains("--frobnicate"));
    // A stray rule without its flag is unknown too.
    let e = parse_err(&["exe", "--ros-args", "kp:=1"]);
    assert!(matches!(e, RosArgsError::UnknownRosArg { .. }));
    // …but fine after the end token.
    assert_eq!(
        parse(&["exe", "--ros-args", "--", "--frobnicate"]).user_args,
        ["--frobnicate"]
    );
}

// ---------------------------------------------------------------------------------------
// Logging, enclave and flags
// ---------------------------------------------------------------------------------------

#[test]
fn log_levels_and_flags() {
    let a = parse(&[
        "exe",
        "--ros-args",
        "--log-level",
        "DEBUG",
        "--log-level",
        "rpp_controller:=Warning",
        "--log-level",
        "info",
        "--log-level",
        "rpp_controller:=error",
        "--log-level",
        "rcl:=fatal",
        "-e",
        "/rpp/controller",
        "--disable-rosout-logs",
        "--disable-stdout-logs",
        "--enable-rosout-logs",
        "--disable-external-lib-logs",
        "--log-config-file",
        "/etc/log.conf",
        "--log-file-name",
        "ctrl_log",
    ]);
    assert_eq!(a.log_level.as_deref(), Some("info"));
    assert_eq!(
        a.logger_levels,
        vec![
            ("rpp_controller".to_string(), "warn".to_string()),
            ("rpp_controller".to_string(), "error".to_string()),
            ("rcl".to_string(), "fatal".to_string()),
        ]
    );
    assert_eq!(
        a.effective_logger_levels(),
        vec![
            ("rpp_controller".to_string(), "error".to_string()),
            ("rcl".to_string(), "fatal".to_string()),
        ]
    );
    assert_eq!(a.enclave.as_deref(), Some("/rpp/controller"));
    assert_eq!(a.rosout_logs, Some(true)); // the last of disable/enable wins
    assert_eq!(a.stdout_logs, Some(false));
    assert_eq!(a.external_lib_logs, Some(false));
    assert_eq!(a.log_config_file, Some(PathBuf::from("/etc/log.conf")));
    assert_eq!(a.log_file_name.as_deref(), Some("ctrl_log"));
    let b = parse(&["exe", "--ros-args", "--enclave", "/e"]);
    assert_eq!(b.enclave.as_deref(), Some("/e"));
    assert_eq!((b.rosout_logs, b.stdout_logs), (None, None));

    for bad in ["loud", "x:=loud", ":=info", "x:="] {
        let e = parse_err(&["exe", "--ros-args", "--log-level", bad]);
        assert!(e.to_string().contains(bad), "{e}");
    }
}

// ---------------------------------------------------------------------------------------
// ROS_DOMAIN_ID
// ---------------------------------------------------------------------------------------

#[test]
fn domain_id() {
    assert_eq!(domain_id_from_env(None).unwrap(), 0);
    assert_eq!(domain_id_from_env(Some("")).unwrap(), 0);
    assert_eq!(domain_id_from_env(Some("  ")).unwrap(), 0);
    assert_eq!(domain_id_from_env(Some("0")).unwrap(), 0);
    assert_eq!(domain_id_from_env(Some("42")).unwrap(), 42);
    assert_eq!(domain_id_from_env(Some(" 7 ")).unwrap(), 7);
    assert_eq!(domain_id_from_env(Some("232")).unwrap(), MAX_DOMAIN_ID);
    for bad in ["233", "-1", "abc", "1.5", "0x10", "99999999999999999999999", "+3"] {
        let e = domain_id_from_env(Some(bad)).unwrap_err();
        assert!(matches!(e, RosArgsError::InvalidDomainId { .. }));
        let msg = e.to_string();
        assert!(msg.contains("ROS_DOMAIN_ID") && msg.contains(bad), "{msg}");
    }
}
