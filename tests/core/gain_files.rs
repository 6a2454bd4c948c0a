//! Gain files are ROS 2 parameter YAML: round trip, node-key matching, and refusal of
//! bad files with the file and parameter named.

use nalgebra::Vector3;
use rpp_control::control::{FuzzyPdGains, Gains, PdGains, SchedulerConfig};
use rpp_control::gains::{node_key_matches, parse_params_for_node, GainSet};

#[test]
fn shipped_paper_gain_files_load() {
    let pd = GainSet::from_file("launch_scripts/config/paper_table3_pd.yaml".as_ref(), "/rpp_controller").unwrap();
    assert_eq!(
        pd.gains,
        Gains::Pd(PdGains {
            kp: Vector3::new(50.0, 30.0, 40.0),
            kd: Vector3::new(14.0, 10.0, 12.0)
        })
    );
    let fz = GainSet::from_file(
        "launch_scripts/config/paper_table5_fuzzy_pd.yaml".as_ref(),
        "/rpp_controller",
    )
    .unwrap();
    match fz.gains {
        Gains::FuzzyPd(g) => {
            assert_eq!(g.kp_base, Vector3::new(50.0, 27.92, 35.69));
            assert_eq!(g.kd_reg, Vector3::new(14.0, 10.0, 12.0));
        }
        other => panic!("wrong mode {other:?}"),
    }
    assert!(fz.provenance["source"].contains("Table 5"));
}

#[test]
fn to_yaml_round_trips_bit_for_bit() {
    let g = GainSet {
        gains: Gains::FuzzyPd(FuzzyPdGains {
            kp_base: Vector3::new(1.0 / 3.0, 27.92, 1e-7),
            kp_reg: Vector3::new(50.0, 0.1 + 0.2, 35.03),
            kd_base: Vector3::new(10.99, 10.61, 12.0),
            kd_reg: Vector3::new(14.0, 10.0, 12.0),
        }),
        scheduler: SchedulerConfig::default(),
        provenance: [
            ("seed".to_string(), "42".to_string()),
            ("objective".into(), "0.123456789".into()),
            ("tool".into(), "rpp_tune 0.1".into()),
        ]
        .into_iter()
        .collect(),
    };
    let text = g.to_yaml("rpp_controller", "test file\nsecond line");
    assert!(text.starts_with("# test file\n# second line\n"));
    let back = GainSet::from_yaml_str(&text, "mem.yaml", "/rpp_controller").unwrap();
    assert_eq!(back, g);
}

#[test]
fn node_keys_match_as_ros_does() {
    assert!(node_key_matches("/**", "/rpp_controller"));
    assert!(node_key_matches("/**", "/arm/rpp_controller"));
    assert!(node_key_matches("/*", "/rpp_controller"));
    assert!(!node_key_matches("/*", "/arm/rpp_controller"));
    assert!(node_key_matches("rpp_controller", "/rpp_controller"));
    assert!(node_key_matches("/arm/rpp_controller", "/arm/rpp_controller"));
    assert!(node_key_matches("/arm/*", "/arm/rpp_controller"));
    assert!(node_key_matches("/**/rpp_controller", "/a/b/rpp_controller"));
    assert!(!node_key_matches("rpp_sim", "/rpp_controller"));
    // the launch-generated file: /** applies, a node-specific key later overrides it
    let text = "/**:\n  ros__parameters:\n    mode: pd\n    pd: {kp: [1.0, 2.0, 3.0], kd: [1.0, 1.0, 1.0]}\nrpp_controller:\n  ros__parameters:\n    pd:\n      kp: [5.0, 6.0, 7.0]\nrpp_sim:\n  ros__parameters:\n    pd:\n      kp: [9.0, 9.0, 9.0]\n";
    let g = GainSet::from_yaml_str(text, "launch_params", "/rpp_controller").unwrap();
    assert_eq!(
        g.gains,
        Gains::Pd(PdGains {
            kp: Vector3::new(5.0, 6.0, 7.0),
            kd: Vector3::new(1.0, 1.0, 1.0)
        })
    );
    let map = parse_params_for_node(text, "launch_params", "/rpp_sim").unwrap();
    assert!(map.contains_key("pd.kp"));
}

fn refuse(text: &str, param: &str, problem: &str) {
    let e = GainSet::from_yaml_str(text, "gains.yaml", "/rpp_controller")
        .expect_err("must be refused")
        .to_string();
    assert!(e.contains("gains.yaml"), "names the file: {e}");
    assert!(e.contains(param), "names `{param}`: {e}");
    assert!(e.contains(problem), "says `{problem}`: {e}");
}

const GOOD: &str = "rpp_controller:\n  ros__parameters:\n    mode: pd\n    pd:\n      kp: [50.0, 30.0, 40.0]\n      kd: [14.0, 10.0, 12.0]\n";

#[test]
fn bad_gain_files_are_refused_with_the_parameter_named() {
    refuse(
        &GOOD.replace("[50.0, 30.0, 40.0]", "[50.0, .nan, 40.0]"),
        "pd.kp",
        "not finite",
    );
    refuse(
        &GOOD.replace("[50.0, 30.0, 40.0]", "[50.0, 30.0]"),
        "pd.kp",
        "needs 3 values",
    );
    refuse(
        &GOOD.replace("[14.0, 10.0, 12.0]", "[14.0, -10.0, 12.0]"),
        "pd.kd",
        "negative",
    );
    refuse(&GOOD.replace("[14.0, 10.0, 12.0]", "fast"), "pd.kd", "double array");
    refuse(&GOOD.replace("      kd: [14.0, 10.0, 12.0]\n", ""), "pd.kd", "missing");
    refuse(&GOOD.replace("mode: pd", "mode: pid"), "mode", "unknown mode");
    refuse(&GOOD.replace("    mode: pd\n", ""), "mode", "missing");
    refuse(
        &format!("{GOOD}    fuzzy:\n      error_scale: [0.0, 1.0, 1.0]\n"),
        "fuzzy.error_scale",
        "> 0",
    );
    refuse(
        &format!("{GOOD}    fuzzy:\n      dw2_input: velocity\n"),
        "fuzzy.dw2_input",
        "error_rate",
    );
    refuse("rpp_controller: [1, 2]\n", "gains.yaml", "ros__parameters");
    refuse(
        "rpp_sim:\n  ros__parameters:\n    mode: pd\n",
        "gains.yaml",
        "no entry for node `/rpp_controller`",
    );
    refuse("{{{ not yaml", "gains.yaml", "not a ROS 2 parameter file");
    let e = GainSet::from_file("/nonexistent/g.yaml".as_ref(), "/rpp_controller")
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/g.yaml"), "{e}");
}
