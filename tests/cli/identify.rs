//! `rpp_tune excite` → `rpp_tune evaluate --reference --trace` → `rpp_tune identify --trace`
//! end to end (issue 20): the identified parameters against the plant the trace came from,
//! the model file it writes loaded back, and the refusals with their reasons.

use std::path::Path;
use std::process::{Command, Output};

use rpp_control::control::regressor::{id_theta_of, N_ID};
use rpp_control::model::{Friction, ModelParams};

use crate::common::{fixture_dir, physical, tmpdir};

fn tune(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rpp_tune"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn p(d: &Path, f: &str) -> String {
    d.join(f).to_str().unwrap().to_string()
}

#[test]
fn excitation_evaluate_trace_and_identify_give_the_plant_within_0_1_percent() {
    let d = tmpdir("identify_cli");
    let out = ok(&tune(&["excite", "--out", &p(&d, "exc.yaml")]));
    assert!(
        out.contains("condition number") && out.contains("margin to position limits"),
        "{out}"
    );
    // the file is a JointTrajectory the controller takes: 201 knots after a lead-in, at rest at both ends
    let text = std::fs::read_to_string(d.join("exc.yaml")).unwrap();
    let msg: rpp_control::ros::msgs::JointTrajectory = serde_yaml::from_str(&text).unwrap();
    assert_eq!(msg.points.len(), 201);
    assert_eq!(msg.points[0].time_from_start.sec, 3);
    for k in [0, 200] {
        assert!(msg.points[k]
            .velocities
            .iter()
            .chain(&msg.points[k].accelerations)
            .all(|v| *v == 0.0));
    }
    let limits = physical().limits();
    for pt in &msg.points {
        for i in 0..3 {
            assert!(pt.positions[i] > limits.position_min[i] && pt.positions[i] < limits.position_max[i]);
            assert!(pt.velocities[i].abs() <= 0.8 * limits.velocity_max[i] + 1e-12);
        }
    }
    ok(&tune(&[
        "evaluate",
        "--gains",
        "launch_scripts/config/tuned_pd.yaml",
        "--reference",
        &p(&d, "exc.yaml"),
        "--payload",
        "5",
        "--friction-viscous",
        "0.5,20,10",
        "--friction-coulomb",
        "0.3,8,4",
        "--trace",
        &p(&d, "trace.csv"),
    ]));
    let out = ok(&tune(&[
        "identify",
        "--trace",
        &p(&d, "trace.csv"),
        "--out",
        &p(&d, "id.yaml"),
        "--json",
        &p(&d, "id.json"),
    ]));
    assert!(out.contains("R²") && out.contains("std err"), "{out}");
    let truth = physical().dynamics().with_payload(5.0).with_friction(Friction {
        viscous: [0.5, 20.0, 10.0],
        coulomb: [0.3, 8.0, 4.0],
        ..Friction::NONE
    });
    let t = id_theta_of(&truth);
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("id.json")).unwrap()).unwrap();
    for k in 0..N_ID {
        let est = v["theta"][k].as_f64().unwrap();
        assert!((est - t[k]).abs() < 1e-3 * t[k].abs(), "θ[{k}] = {est}, truth {}", t[k]);
    }
    // the model file loads, and its dynamics are the identified ones, friction included
    let m = ModelParams::from_file(&d.join("id.yaml")).unwrap();
    let dm = m.dynamics();
    assert!((dm.m_lift - 10.0).abs() < 1e-2 && (dm.mu - 7.0).abs() < 1e-2, "{dm:?}");
    assert!((dm.friction.coulomb[1] - 8.0).abs() < 1e-2, "{:?}", dm.friction);
    assert_eq!(m.links, physical().links);
}

#[test]
fn identify_refuses_a_bag_without_motion_or_topics_and_names_why() {
    // the rosbag2 fixture holds a short hold: too little excitation, the weak parameters named
    let o = tune(&["identify", "--bag", fixture_dir().to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("too little excitation") || err.contains("not enough data"),
        "{err}"
    );
    let d = tmpdir("identify_cli_bad");
    let o = tune(&["identify", "--bag", d.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("no .mcap file"));
    let o = tune(&["identify", "--bag", &p(&d, "missing")]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("no such bag"));
    let o = tune(&["identify", "--trace", &p(&d, "missing.csv")]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("cannot read"));
    let o = tune(&["excite", "--out", &p(&d, "x.yaml"), "--harmonics", "1"]);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("at least 2"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
