//! Setpoint, joint-state and parameter validation of the nodes (pure parts).

use crate::common::{joints, physical, tmpdir};
use rpp_control::gains::ParamValue;
use rpp_control::ros::args::RosArgs;
use rpp_control::ros::msgs as m;
use rpp_control::ros::node_params::{collect, controller_defaults, sim_defaults, ControllerParams, SimParams};
use rpp_control::ros::setpoint::{state_from_msg, trajectory_from_msg};

fn traj(names: &[&str], pos: Vec<f64>, t: i32) -> m::JointTrajectory {
    m::JointTrajectory {
        joint_names: names.iter().map(|s| s.to_string()).collect(),
        points: vec![m::JointTrajectoryPoint {
            positions: pos,
            time_from_start: m::Duration { sec: t, nanosec: 0 },
            ..Default::default()
        }],
        ..Default::default()
    }
}

#[test]
fn setpoints_are_matched_by_name_and_refused_with_a_reason() {
    let lim = physical().limits();
    let j = joints();
    let ok = trajectory_from_msg(&traj(&["d3", "theta1"], vec![1.0, 0.2], 2), &j, &lim)
        .unwrap()
        .unwrap();
    assert_eq!(ok.final_position()[0], 0.2);
    assert!(ok.final_position()[1].is_nan(), "d2 not named: filled at activation");
    assert_eq!(ok.final_position()[2], 1.0);
    let refuse = |t: m::JointTrajectory, needle: &str| {
        let e = trajectory_from_msg(&t, &j, &lim).unwrap_err();
        assert!(e.contains(needle), "`{needle}` not in `{e}`");
    };
    refuse(traj(&["theta1", "d2", "d3"], vec![f64::NAN, 0.5, 1.0], 0), "not finite");
    refuse(
        traj(&["theta1", "d2", "d3"], vec![f64::INFINITY, 0.5, 1.0], 0),
        "not finite",
    );
    refuse(traj(&["theta1", "elbow"], vec![0.1, 0.5], 0), "unknown joint `elbow`");
    refuse(
        traj(&["theta1", "d2", "d3"], vec![0.1, 0.5], 0),
        "positions has 2 values for 3 joint_names",
    );
    refuse(
        traj(&["theta1", "d2", "d3"], vec![0.1, 0.5, 2.0], 0),
        "`d3` = 2 is outside its limits",
    );
    refuse(traj(&["d2", "d2"], vec![0.1, 0.5], 0), "named twice");
    refuse(traj(&[], vec![], 0), "joint_names is empty");
    let mut two = traj(&["d2"], vec![0.5], 2);
    two.points.push(m::JointTrajectoryPoint {
        positions: vec![0.6],
        time_from_start: m::Duration { sec: 1, nanosec: 0 },
        ..Default::default()
    });
    refuse(two, "increasing");
    // an empty point list means: stop and hold
    let empty = m::JointTrajectory {
        joint_names: vec!["d2".into()],
        ..Default::default()
    };
    assert!(trajectory_from_msg(&empty, &j, &lim).unwrap().is_none());
}

#[test]
fn joint_states_need_our_joints_with_finite_values() {
    let j = joints();
    let msg = m::JointState {
        name: vec!["extra".into(), "d3".into(), "d2".into(), "theta1".into()],
        position: vec![9.0, 3.0, 2.0, 1.0],
        velocity: vec![9.0, 0.3, 0.2, 0.1],
        ..Default::default()
    };
    let s = state_from_msg(&msg, &j, 5).unwrap();
    assert_eq!(s.position.as_slice(), &[1.0, 2.0, 3.0]);
    assert_eq!(s.velocity.as_slice(), &[0.1, 0.2, 0.3]);
    let mut bad = msg.clone();
    bad.position[1] = f64::NAN;
    assert!(state_from_msg(&bad, &j, 5).unwrap_err().contains("`d3`"));
    let mut short = msg.clone();
    short.velocity.clear();
    assert!(state_from_msg(&short, &j, 5).unwrap_err().contains("needs velocities"));
    let mut missing = msg;
    missing.name[3] = "x".into();
    assert!(state_from_msg(&missing, &j, 5)
        .unwrap_err()
        .contains("joint `theta1` missing"));
}

#[test]
fn defaults_load_the_tuned_gains_and_bad_parameters_are_named() {
    let p = ControllerParams::from_map(&controller_defaults()).unwrap();
    assert_eq!(p.mode(), "fuzzy_pd");
    assert_eq!(p.rate_hz, 1000.0);
    SimParams::from_map(&sim_defaults()).unwrap();
    let bad = |k: &str, v: ParamValue, needle: &str| {
        let mut map = controller_defaults();
        map.insert(k.into(), v);
        let e = ControllerParams::from_map(&map).unwrap_err().to_string();
        assert!(e.contains(k) && e.contains(needle), "{e}");
    };
    bad("rate_hz", ParamValue::Double(-5.0), "> 0");
    bad("state_timeout", ParamValue::String("x".into()), "must be a double");
    bad("pd.kp", ParamValue::DoubleArray(vec![1.0, 2.0]), "needs 3 values");
    bad(
        "fuzzy_pd.kp_base",
        ParamValue::DoubleArray(vec![1.0, f64::NAN, 2.0]),
        "not finite",
    );
    bad("mode", ParamValue::String("pid".into()), "unknown mode");
    // the phase lock is on by default, 70 µs after the state (automatic: at most T/4);
    // an explicit offset must stay below T/2
    assert!(p.phase_lock);
    assert_eq!(p.phase_lock_offset_s, 7e-5);
    for (rate, want) in [(5000.0, 5e-5), (20_000.0, 1.25e-5)] {
        let mut map = controller_defaults();
        map.insert("rate_hz".into(), ParamValue::Double(rate));
        assert_eq!(ControllerParams::from_map(&map).unwrap().phase_lock_offset_s, want);
    }
    let mut map = controller_defaults();
    map.insert("phase_lock.offset".into(), ParamValue::Double(3e-4));
    assert_eq!(ControllerParams::from_map(&map).unwrap().phase_lock_offset_s, 3e-4);
    bad("phase_lock.offset", ParamValue::Double(5e-4), "half the period");
    bad("phase_lock.offset", ParamValue::Double(-1e-6), "half the period");
    bad("phase_lock.offset", ParamValue::Double(-2.0), "-1 (automatic)");
    bad("phase_lock.offset", ParamValue::Double(f64::NAN), "half the period");
    bad("phase_lock.enabled", ParamValue::Integer(1), "must be a bool");
    bad(
        "model",
        ParamValue::String("/no/such/file.yaml".into()),
        "/no/such/file.yaml",
    );
    // -p overrides a params file, which overrides the defaults
    let dir = tmpdir("node_inputs");
    let f = dir.join("p.yaml");
    std::fs::write(&f, "/**:\n  ros__parameters:\n    mode: pd\n    state_timeout: 0.2\n").unwrap();
    let args = RosArgs::parse([
        "rpp_controller",
        "--ros-args",
        "--params-file",
        f.to_str().unwrap(),
        "-p",
        "state_timeout:=0.3",
    ])
    .unwrap();
    let map = collect(controller_defaults(), &args, "/rpp_controller").unwrap();
    let p = ControllerParams::from_map(&map).unwrap();
    assert_eq!(p.mode(), "pd");
    assert_eq!(p.state_timeout_s, 0.3);
}
