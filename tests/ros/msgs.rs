//! The Rust message structs against the vendored `.msg` definitions they mirror.
//!
//! CDR is positional, so a field out of order or of the wrong type is a silent wire
//! corruption: every struct is checked, field by field, against its `.msg` file.

use rpp_control::ros::msgs::*;
use serde::Serialize;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------------------------------
// A small .msg parser (independent of the crate's code)
// ---------------------------------------------------------------------------------------

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "string", "wstring",
];

#[derive(Debug, Default, PartialEq)]
struct ParsedMsg {
    /// (name, normalised type)
    fields: Vec<(String, String)>,
    /// (type, name, value)
    constants: Vec<(String, String, String)>,
    /// (name, default text) for fields that have one
    defaults: Vec<(String, String)>,
}

/// Drop a `#` comment that is not inside a quoted string.
fn strip_comment(line: &str) -> &str {
    let mut quote: Option<char> = None;
    let mut escaped = false;
    for (i, c) in line.char_indices() {
        if escaped {
            escaped = false;
            continue;
        }
        match (quote, c) {
            (Some(_), '\\') => escaped = true,
            (Some(q), c) if c == q => quote = None,
            (None, '"') | (None, '\'') => quote = Some(c),
            (None, '#') => return &line[..i],
            _ => {}
        }
    }
    line
}

/// `float64[]` → ("float64", "[]"); `string<=5[<=3]` → ("string<=5", "[<=3]").
fn split_array(ty: &str) -> (&str, &str) {
    match ty.find('[') {
        Some(i) => (&ty[..i], &ty[i..]),
        None => (ty, ""),
    }
}

fn is_primitive(base: &str) -> bool {
    let unbounded = base.split("<=").next().unwrap();
    PRIMITIVES.contains(&unbounded)
}

/// Package-qualify a nested type the way rosidl resolves it.
fn normalise_type(ty: &str, package: &str) -> String {
    let (base, array) = split_array(ty);
    if let Some(bound) = array.strip_prefix('[').and_then(|a| a.strip_suffix(']')) {
        let n = bound.strip_prefix("<=").unwrap_or(bound);
        assert!(
            bound.is_empty() || n.parse::<u64>().is_ok(),
            "bad array bound in `{ty}`"
        );
    } else {
        assert!(array.is_empty(), "bad array suffix in `{ty}`");
    }
    let base = if is_primitive(base) {
        base.to_string()
    } else if let Some((pkg, name)) = base.split_once("/msg/") {
        format!("{pkg}/{name}")
    } else if base.contains('/') {
        base.to_string()
    } else if base == "Header" {
        "std_msgs/Header".to_string()
    } else {
        format!("{package}/{base}")
    };
    format!("{base}{array}")
}

fn parse_msg(text: &str, package: &str) -> ParsedMsg {
    let mut out = ParsedMsg::default();
    for raw in text.lines() {
        let line = strip_comment(raw).trim();
        if line.is_empty() {
            continue;
        }
        let (ty, rest) = line
            .split_once(char::is_whitespace)
            .unwrap_or_else(|| panic!("line `{raw}` has a type but no name"));
        let rest = rest.trim_start();
        let ty = normalise_type(ty, package);
        if let Some(eq) = rest.find('=') {
            // A constant `TYPE NAME=VALUE` (spaces around `=` allowed, as rosidl does).
            let name = rest[..eq].trim_end().to_string();
            let value = rest[eq + 1..].trim().to_string();
            assert!(!name.is_empty() && !value.is_empty(), "bad constant `{raw}`");
            assert!(
                name.chars()
                    .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_'),
                "constant names are upper case: `{raw}`"
            );
            out.constants.push((ty, name, value));
        } else {
            let (name, default) = match rest.split_once(char::is_whitespace) {
                Some((n, d)) => (n, Some(d.trim())),
                None => (rest, None),
            };
            assert!(
                name.chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
                    && name.starts_with(|c: char| c.is_ascii_lowercase()),
                "field name `{name}` in `{raw}` is not a valid ROS 2 field name"
            );
            if let Some(d) = default {
                out.defaults.push((name.to_string(), d.to_string()));
            }
            out.fields.push((name.to_string(), ty));
        }
    }
    out
}

#[test]
fn parser_handles_bounded_arrays_defaults_constants_and_comments() {
    let text = "# leading comment\n\
        \n\
        int32[<=5] small   # a bounded array\n\
        float64[3] fixed\n\
        string<=10 label \"a # not a comment\"\n\
        string<=4[<=2] tags\n\
        float64 w 1\n\
        byte OK=0\n\
        int32 ANSWER = 42 # spaces round = are allowed\n\
        string GREETING=\"hi\"\n\
        Header header\n\
        Other nested\n\
        geometry_msgs/Twist[] twists\n\
        geometry_msgs/msg/Vector3 v\n";
    let p = parse_msg(text, "my_pkg");
    let fields: Vec<(&str, &str)> = p.fields.iter().map(|(n, t)| (n.as_str(), t.as_str())).collect();
    assert_eq!(
        fields,
        vec![
            ("small", "int32[<=5]"),
            ("fixed", "float64[3]"),
            ("label", "string<=10"),
            ("tags", "string<=4[<=2]"),
            ("w", "float64"),
            ("header", "std_msgs/Header"),
            ("nested", "my_pkg/Other"),
            ("twists", "geometry_msgs/Twist[]"),
            ("v", "geometry_msgs/Vector3"),
        ]
    );
    assert_eq!(
        p.constants,
        vec![
            ("byte".into(), "OK".into(), "0".into()),
            ("int32".into(), "ANSWER".into(), "42".into()),
            ("string".into(), "GREETING".into(), "\"hi\"".into()),
        ]
    );
    assert_eq!(
        p.defaults,
        vec![
            ("label".into(), "\"a # not a comment\"".into()),
            ("w".into(), "1".into())
        ]
    );
}

// ---------------------------------------------------------------------------------------
// Struct field names, in order, as serde sees them
// ---------------------------------------------------------------------------------------

/// Top-level field names of a struct, in serialization (= wire) order. serde_yaml's
/// `Mapping` keeps insertion order, so this is the order `Serialize` emits.
fn serde_field_names<T: Serialize>(value: &T) -> Vec<String> {
    match serde_yaml::to_value(value).expect("serializes") {
        serde_yaml::Value::Mapping(m) => m.keys().map(|k| k.as_str().expect("string key").to_string()).collect(),
        other => panic!("not a struct: {other:?}"),
    }
}

#[test]
fn serde_yaml_mapping_preserves_field_order() {
    #[derive(Serialize)]
    struct Z {
        zeta: u8,
        alpha: u8,
        mid: u8,
    }
    assert_eq!(
        serde_field_names(&Z {
            zeta: 0,
            alpha: 0,
            mid: 0
        }),
        ["zeta", "alpha", "mid"]
    );
}

// ---------------------------------------------------------------------------------------
// Every message type against its file
// ---------------------------------------------------------------------------------------

fn msgs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("msgs")
}

fn check<T: RosMessage + PartialEq>() {
    let ty = T::ros_type();
    let path = msgs_dir().join(T::definition_path());
    let on_disk =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{ty}: cannot read {}: {e}", path.display()));
    assert_eq!(
        on_disk,
        T::DEFINITION,
        "{ty}: embedded definition differs from {}",
        path.display()
    );

    // The definition path follows <pkg>/msg/<Name>.msg.
    let expected_tail = format!("{}/msg/{}.msg", T::PACKAGE, T::NAME);
    let expected_tail = if T::PACKAGE == "rpp_msgs" {
        format!("msg/{}.msg", T::NAME)
    } else {
        format!("ros2_std/{expected_tail}")
    };
    assert_eq!(T::definition_path(), expected_tail, "{ty}: definition path");

    // Fields and constants of the file = FIELDS and CONSTANTS.
    let parsed = parse_msg(&on_disk, T::PACKAGE);
    let fields: Vec<(&str, &str)> = parsed.fields.iter().map(|(n, t)| (n.as_str(), t.as_str())).collect();
    assert_eq!(
        fields,
        T::FIELDS.to_vec(),
        "{ty}: FIELDS differ from {}",
        path.display()
    );
    let constants: Vec<(&str, &str, &str)> = parsed
        .constants
        .iter()
        .map(|(t, n, v)| (t.as_str(), n.as_str(), v.as_str()))
        .collect();
    assert_eq!(constants, T::CONSTANTS.to_vec(), "{ty}: CONSTANTS");

    // FIELDS = the Rust struct's fields, in order.
    let names = serde_field_names(&T::default());
    let field_names: Vec<&str> = T::FIELDS.iter().map(|(n, _)| *n).collect();
    assert_eq!(names, field_names, "{ty}: struct fields vs FIELDS");

    // Every nested type is one we define, and rosbag2's dependency scan finds exactly
    // the nested types the parser found.
    let mut nested = BTreeSet::new();
    for (name, t) in T::FIELDS {
        let (base, _) = split_array(t);
        if !is_primitive(base) {
            assert!(
                find_message(base).is_some(),
                "{ty}: field `{name}` has type {base}, which has no struct here"
            );
            nested.insert(base.to_string());
        }
    }
    assert_eq!(
        msg_dependencies(T::DEFINITION, T::PACKAGE),
        nested,
        "{ty}: dependencies"
    );

    // Registry, names.
    let info = find_message(&ty).unwrap_or_else(|| panic!("{ty} not in ALL_MESSAGES"));
    assert_eq!(*info, T::TYPE_INFO);
    assert_eq!(ty, format!("{}/msg/{}", T::PACKAGE, T::NAME));
    assert_eq!(T::dds_type_name(), format!("{}::msg::dds_::{}_", T::PACKAGE, T::NAME));

    // Serde round trips.
    let v = T::default();
    let json = serde_json::to_string(&v).unwrap();
    let back: T = serde_json::from_str(&json).unwrap();
    assert!(back == v, "{ty}: JSON round trip");
    let yaml = serde_yaml::to_string(&v).unwrap();
    let back: T = serde_yaml::from_str(&yaml).unwrap();
    assert!(back == v, "{ty}: YAML round trip");
}

#[test]
fn every_struct_matches_its_msg_file() {
    check::<Time>();
    check::<Duration>();
    check::<Header>();
    check::<Clock>();
    check::<Log>();
    check::<JointState>();
    check::<Vector3>();
    check::<Quaternion>();
    check::<Transform>();
    check::<Twist>();
    check::<TransformStamped>();
    check::<TfMessage>();
    check::<StringMsg>();
    check::<MultiArrayDimension>();
    check::<MultiArrayLayout>();
    check::<Float64MultiArray>();
    check::<JointTrajectoryPoint>();
    check::<JointTrajectory>();
    check::<MultiDOFJointTrajectoryPoint>();
    check::<MultiDOFJointTrajectory>();
    check::<Uuid>();
    check::<GoalInfo>();
    check::<GoalStatus>();
    check::<GoalStatusArray>();
    check::<JointTolerance>();
    check::<JointComponentTolerance>();
    check::<JointTrajectoryControllerState>();
    check::<KeyValue>();
    check::<DiagnosticStatus>();
    check::<DiagnosticArray>();
    check::<FuzzyPdState>();
    check::<AdaptiveState>();
}

#[test]
fn registry_and_files_agree() {
    // Every .msg under msgs/ has a struct, and every struct has a file.
    fn walk(dir: &Path, out: &mut Vec<String>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "msg") {
                let rel = p.strip_prefix(msgs_dir()).unwrap();
                out.push(rel.to_string_lossy().replace('\\', "/"));
            }
        }
    }
    let mut files = Vec::new();
    walk(&msgs_dir(), &mut files);
    files.sort();
    // messages with a struct, plus the ones only hashed for USER_DATA (type_hashes.rs)
    let mut registered: Vec<String> = ALL_MESSAGES.iter().map(|m| m.definition_path.to_string()).collect();
    registered.extend(rpp_control::ros::type_hashes::hashed_message_paths());
    registered.sort();
    assert_eq!(files, registered);
    let unique: BTreeSet<_> = ALL_MESSAGES.iter().map(|m| m.short_type()).collect();
    assert_eq!(unique.len(), ALL_MESSAGES.len(), "duplicate registry entry");

    // The provenance README names every vendored file.
    let readme = std::fs::read_to_string(msgs_dir().join("ros2_std/README.md")).unwrap();
    for f in files.iter().filter(|f| f.starts_with("ros2_std/")) {
        let rel = f.trim_start_matches("ros2_std/");
        assert!(readme.contains(rel), "README.md does not list {rel}");
    }
}

#[test]
fn type_names() {
    assert_eq!(JointState::ros_type(), "sensor_msgs/msg/JointState");
    assert_eq!(JointState::dds_type_name(), "sensor_msgs::msg::dds_::JointState_");
    assert_eq!(
        JointTrajectoryControllerState::dds_type_name(),
        "control_msgs::msg::dds_::JointTrajectoryControllerState_"
    );
    assert_eq!(FuzzyPdState::ros_type(), "rpp_msgs/msg/FuzzyPdState");
    assert_eq!(FuzzyPdState::dds_type_name(), "rpp_msgs::msg::dds_::FuzzyPdState_");
    assert_eq!(Clock::ros_type(), "rosgraph_msgs/msg/Clock");
    assert_eq!(Time::dds_type_name(), "builtin_interfaces::msg::dds_::Time_");
    assert_eq!(JointState::definition_path(), "ros2_std/sensor_msgs/msg/JointState.msg");
    assert_eq!(FuzzyPdState::definition_path(), "msg/FuzzyPdState.msg");
    assert_eq!(AdaptiveState::ros_type(), "rpp_msgs/msg/AdaptiveState");
    assert_eq!(AdaptiveState::dds_type_name(), "rpp_msgs::msg::dds_::AdaptiveState_");
    assert_eq!(AdaptiveState::definition_path(), "msg/AdaptiveState.msg");
    assert_eq!(
        find_message("diagnostic_msgs/DiagnosticArray").map(|m| m.name),
        Some("DiagnosticArray")
    );
    assert!(find_message("nope/msg/Nope").is_none());
    assert!(find_message("JointState").is_none());
}

#[test]
fn jazzy_controller_state_layout() {
    // Jazzy's control_msgs (5.x): no deprecated desired/actual, trailing speed scaling.
    let names: Vec<&str> = JointTrajectoryControllerState::FIELDS.iter().map(|(n, _)| *n).collect();
    assert!(!names.contains(&"desired") && !names.contains(&"actual"));
    assert_eq!(names.last(), Some(&"speed_scaling_factor"));
    assert_eq!(names.len(), 12);
}

#[test]
fn constants_and_defaults_follow_the_definitions() {
    assert_eq!(
        (
            DiagnosticStatus::OK,
            DiagnosticStatus::WARN,
            DiagnosticStatus::ERROR,
            DiagnosticStatus::STALE
        ),
        (0, 1, 2, 3)
    );
    for (_, name, value) in DiagnosticStatus::CONSTANTS {
        let rust = match *name {
            "OK" => DiagnosticStatus::OK,
            "WARN" => DiagnosticStatus::WARN,
            "ERROR" => DiagnosticStatus::ERROR,
            "STALE" => DiagnosticStatus::STALE,
            other => panic!("unexpected constant {other}"),
        };
        assert_eq!(rust.to_string(), *value);
    }
    assert_eq!((Log::DEBUG, Log::INFO, Log::FATAL), (10, 20, 50));
    assert_eq!(FuzzyPdState::MODE_PD, "pd");
    assert_eq!(FuzzyPdState::MODE_FUZZY_PD, "fuzzy_pd");
    for (_, name, value) in FuzzyPdState::CONSTANTS {
        let rust = match *name {
            "MODE_PD" => FuzzyPdState::MODE_PD,
            "MODE_FUZZY_PD" => FuzzyPdState::MODE_FUZZY_PD,
            other => panic!("unexpected constant {other}"),
        };
        assert_eq!(format!("\"{rust}\""), *value);
    }

    // Quaternion.msg gives `w 1`: the default is the identity, as in rclcpp.
    let parsed = parse_msg(Quaternion::DEFINITION, "geometry_msgs");
    for (name, default) in &parsed.defaults {
        let d: f64 = default.parse().unwrap();
        let q = Quaternion::default();
        let v = match name.as_str() {
            "x" => q.x,
            "y" => q.y,
            "z" => q.z,
            "w" => q.w,
            _ => unreachable!(),
        };
        assert_eq!(v, d, "Quaternion default {name}");
    }
    assert_eq!(parsed.defaults.len(), 4);
    // No other vendored type declares defaults (the derived Defaults are then right).
    for m in ALL_MESSAGES.iter().filter(|m| m.name != "Quaternion") {
        assert!(
            parse_msg(m.definition, m.package).defaults.is_empty(),
            "{} declares defaults; its Default impl must follow them",
            m.short_type()
        );
    }
}

// ---------------------------------------------------------------------------------------
// rpp_msgs package
// ---------------------------------------------------------------------------------------

#[test]
fn rpp_msgs_package_is_a_colcon_interface_package() {
    let xml = std::fs::read_to_string(msgs_dir().join("package.xml")).unwrap();
    let doc = roxmltree::Document::parse(&xml).unwrap();
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "package");
    assert_eq!(root.attribute("format"), Some("3"));
    let texts = |tag: &str| -> Vec<String> {
        root.children()
            .filter(|n| n.has_tag_name(tag))
            .map(|n| n.text().unwrap_or("").trim().to_string())
            .collect()
    };
    assert_eq!(texts("name"), ["rpp_msgs"]);
    assert_eq!(texts("buildtool_depend"), ["ament_cmake"]);
    assert_eq!(texts("build_depend"), ["rosidl_default_generators"]);
    assert_eq!(texts("depend"), ["std_msgs"]);
    assert_eq!(texts("exec_depend"), ["rosidl_default_runtime"]);
    assert_eq!(texts("member_of_group"), ["rosidl_interface_packages"]);
    for tag in ["version", "description", "maintainer", "license"] {
        assert_eq!(texts(tag).len(), 1, "package.xml needs one <{tag}>");
    }

    let cmake = std::fs::read_to_string(msgs_dir().join("CMakeLists.txt")).unwrap();
    assert!(cmake.contains("project(rpp_msgs)"));
    assert!(cmake.contains("rosidl_generate_interfaces(${PROJECT_NAME}"));
    assert!(cmake.contains("\"msg/FuzzyPdState.msg\""));
    assert!(cmake.contains("\"msg/AdaptiveState.msg\""));
    assert!(cmake.contains("DEPENDENCIES std_msgs"));
    assert!(cmake.contains("ament_package()"));
    assert!(msgs_dir().join("ros2_std/COLCON_IGNORE").exists());

    // Every type FuzzyPdState uses comes from a package it depends on.
    for (_, t) in FuzzyPdState::FIELDS {
        let (base, _) = split_array(t);
        if let Some((pkg, _)) = base.split_once('/') {
            assert_eq!(pkg, "std_msgs", "FuzzyPdState uses {base}: add the dependency");
        }
    }
    for (_, t) in AdaptiveState::FIELDS {
        let (base, _) = split_array(t);
        if let Some((pkg, _)) = base.split_once('/') {
            assert_eq!(pkg, "std_msgs", "AdaptiveState uses {base}: add the dependency");
        }
    }
    // rosidl reads .msg files as UTF-8 but keep the custom ones ASCII to be safe.
    assert!(FuzzyPdState::DEFINITION.is_ascii());
    assert!(AdaptiveState::DEFINITION.is_ascii());
}

// ---------------------------------------------------------------------------------------
// rosbag2 schema text
// ---------------------------------------------------------------------------------------

fn delimiter(t: &str) -> String {
    format!("\n{}\nMSG: {t}\n", "=".repeat(80))
}

#[test]
fn ros2msg_full_text_matches_rosbag2_layout() {
    let js = ros2msg_full_text("sensor_msgs/msg/JointState").unwrap();
    let expected = format!(
        "{}{}{}{}{}",
        JointState::DEFINITION,
        delimiter("std_msgs/Header"),
        Header::DEFINITION,
        delimiter("builtin_interfaces/Time"),
        Time::DEFINITION
    );
    assert_eq!(js, expected);

    // Depth first, each level sorted, each dependency once.
    let jtcs = ros2msg_full_text("control_msgs/msg/JointTrajectoryControllerState").unwrap();
    let order: Vec<&str> = jtcs.lines().filter_map(|l| l.strip_prefix("MSG: ")).collect();
    assert_eq!(
        order,
        [
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "trajectory_msgs/JointTrajectoryPoint",
            "builtin_interfaces/Duration",
            "trajectory_msgs/MultiDOFJointTrajectoryPoint",
            "geometry_msgs/Transform",
            "geometry_msgs/Quaternion",
            "geometry_msgs/Vector3",
            "geometry_msgs/Twist",
        ]
    );
    assert!(jtcs.starts_with(JointTrajectoryControllerState::DEFINITION));

    let fz = ros2msg_full_text("rpp_msgs/FuzzyPdState").unwrap();
    assert!(fz.starts_with(FuzzyPdState::DEFINITION));
    assert!(fz.contains(&delimiter("std_msgs/Header")));

    let leaf = ros2msg_full_text("builtin_interfaces/msg/Time").unwrap();
    assert_eq!(leaf, Time::DEFINITION);
    assert!(ros2msg_full_text("foo_msgs/msg/Bar").is_err());
}

#[test]
fn dependency_scan_ignores_comments_and_primitives() {
    let text = "# geometry_msgs/Pose not_a_field\n\
        float64 x\n\
        \n\
        Vector3  linear\n\
          other_pkg/Thing[<=3] things # trailing\n\
        byte OK=0\n";
    let deps: Vec<String> = msg_dependencies(text, "geometry_msgs").into_iter().collect();
    assert_eq!(deps, ["geometry_msgs/Vector3", "other_pkg/Thing"]);
}

// ---------------------------------------------------------------------------------------
// Time and Duration helpers
// ---------------------------------------------------------------------------------------

#[test]
fn time_from_and_to_seconds() {
    assert_eq!(
        Time::from_secs_f64(1.7),
        Time {
            sec: 1,
            nanosec: 700_000_000
        }
    );
    assert_eq!(
        Time::from_secs_f64(-1.7),
        Time {
            sec: -2,
            nanosec: 300_000_000
        }
    );
    assert_eq!(
        Duration::from_secs_f64(-1.7),
        Duration {
            sec: -2,
            nanosec: 300_000_000
        }
    );
    assert_eq!(Time::from_secs_f64(0.0), Time::ZERO);
    assert_eq!(Time::from_secs_f64(-0.0), Time::ZERO);
    // Rounding to the next second carries.
    assert_eq!(Time::from_secs_f64(2.999_999_999_9), Time { sec: 3, nanosec: 0 });
    assert_eq!(Time::from_secs_f64(-1e-10), Time::ZERO);
    // Non-finite and out of range never panic.
    assert_eq!(Time::from_secs_f64(f64::NAN), Time::ZERO);
    assert_eq!(
        Time::from_secs_f64(f64::INFINITY),
        Time {
            sec: i32::MAX,
            nanosec: 999_999_999
        }
    );
    assert_eq!(
        Time::from_secs_f64(f64::NEG_INFINITY),
        Time {
            sec: i32::MIN,
            nanosec: 0
        }
    );
    assert_eq!(Duration::from_secs_f64(1e300).sec, i32::MAX);
    assert_eq!(
        Duration::from_secs_f64(-1e300),
        Duration {
            sec: i32::MIN,
            nanosec: 0
        }
    );
    assert_eq!(Time::from_secs_f64(2_147_483_647.999_999_999_9).sec, i32::MAX);

    for s in [0.0, 0.5, 1.25, -0.25, -3.5, 12_345.678_901, 1.7e9] {
        let t = Time::from_secs_f64(s);
        assert!(t.nanosec < 1_000_000_000);
        assert!((t.to_secs_f64() - s).abs() < 1e-6, "{s} → {t:?}");
        let d = Duration::from_secs_f64(s);
        assert!((d.to_secs_f64() - s).abs() < 1e-6, "{s} → {d:?}");
    }
}

#[test]
fn time_nanos_std_and_normalisation() {
    assert_eq!(
        Time::from_nanos(-1),
        Time {
            sec: -1,
            nanosec: 999_999_999
        }
    );
    assert_eq!(Time::from_nanos(1_500_000_000).to_nanos(), 1_500_000_000);
    assert_eq!(Time::from_nanos(i64::MAX).sec, i32::MAX);
    assert_eq!(
        Time::from_nanos(i64::MIN),
        Time {
            sec: i32::MIN,
            nanosec: 0
        }
    );
    assert_eq!(
        Time::new(1, 2_500_000_000),
        Time {
            sec: 3,
            nanosec: 500_000_000
        }
    );
    assert_eq!(
        Time::new(i32::MAX, u32::MAX),
        Time {
            sec: i32::MAX,
            nanosec: 999_999_999
        }
    );
    assert_eq!(
        Time {
            sec: i32::MIN,
            nanosec: u32::MAX
        }
        .to_nanos(),
        i32::MIN as i64 * 1_000_000_000 + u32::MAX as i64
    );

    let d = Duration::from_std(std::time::Duration::from_millis(2500));
    assert_eq!(
        d,
        Duration {
            sec: 2,
            nanosec: 500_000_000
        }
    );
    assert_eq!(d.to_std(), Some(std::time::Duration::from_millis(2500)));
    assert_eq!(Duration::from_secs_f64(-0.5).to_std(), None);
    assert_eq!(Duration::from_std(std::time::Duration::MAX).sec, i32::MAX);

    let epoch = std::time::UNIX_EPOCH;
    assert_eq!(Time::from_system_time(epoch), Time::ZERO);
    assert_eq!(
        Time::from_system_time(epoch + std::time::Duration::from_nanos(1_700_000_000_123_456_789)),
        Time {
            sec: 1_700_000_000,
            nanosec: 123_456_789
        }
    );
    assert_eq!(
        Time::from_system_time(epoch - std::time::Duration::from_millis(1700)),
        Time {
            sec: -2,
            nanosec: 300_000_000
        }
    );
    assert!(Time { sec: 1, nanosec: 0 } < Time { sec: 1, nanosec: 1 });
}

#[test]
fn populated_messages_round_trip() {
    let js = JointState {
        header: Header {
            stamp: Time::from_secs_f64(12.25),
            frame_id: String::new(),
        },
        name: vec!["a".into(), "b".into(), "c".into()],
        position: vec![0.1, 0.2, 0.3],
        velocity: vec![],
        effort: vec![1.0, -2.0, 3.5],
    };
    let back: JointState = serde_json::from_str(&serde_json::to_string(&js).unwrap()).unwrap();
    assert_eq!(back, js);

    let diag = DiagnosticArray {
        header: Header::default(),
        status: vec![DiagnosticStatus {
            level: DiagnosticStatus::WARN,
            name: "rpp_controller: loop".into(),
            message: "overruns".into(),
            hardware_id: String::new(),
            values: vec![KeyValue::new("overruns", "3")],
        }],
    };
    let back: DiagnosticArray = serde_yaml::from_str(&serde_yaml::to_string(&diag).unwrap()).unwrap();
    assert_eq!(back, diag);

    let traj = JointTrajectory {
        header: Header::default(),
        joint_names: vec!["a".into()],
        points: vec![JointTrajectoryPoint {
            positions: vec![1.0],
            time_from_start: Duration::from_secs_f64(0.5),
            ..Default::default()
        }],
    };
    let back: JointTrajectory = serde_json::from_str(&serde_json::to_string(&traj).unwrap()).unwrap();
    assert_eq!(back, traj);
}
