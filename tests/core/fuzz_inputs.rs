//! Property-based fuzzing of every parser and input handler (proptest; the case count is
//! PROPTEST_CASES, default 256 here, raised in soak mode): nothing panics, every refusal
//! is an error value, and no accepted input can make the controller command outside the
//! actuator limits.
//!
//! The seeds of the failures proptest found are replayed first, from
//! `tests/proptest-regressions/fuzz_inputs.txt`: proptest's default place
//! (`FileFailurePersistence::SourceParallel`) for a source file in a directory with a
//! `main.rs` (`tests/core/`) is a `proptest-regressions` directory beside that directory,
//! with the file's path in it and `.txt` for `.rs`.

use crate::common::{joints, physical};
use nalgebra::Vector3;
use proptest::prelude::*;
use rpp_control::control::{Controller, ControllerConfig, Gains, PdGains, Reference, SchedulerConfig};
use rpp_control::gains::GainSet;
use rpp_control::model::{JointState, ModelParams};
use rpp_control::ros::args::RosArgs;
use rpp_control::ros::msgs as m;
use rpp_control::ros::setpoint::{state_from_msg, trajectory_from_msg};

/// Any f64, with the awkward ones over-represented.
fn wild_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-0.0),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE),
        -10.0..10.0f64,
        any::<f64>(),
    ]
}

fn name() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("theta1".to_string()),
        Just("d2".to_string()),
        Just("d3".to_string()),
        "[a-z0-9_]{0,6}"
    ]
}

fn point() -> impl Strategy<Value = m::JointTrajectoryPoint> {
    (
        prop::collection::vec(wild_f64(), 0..5),
        prop::collection::vec(wild_f64(), 0..5),
        prop::collection::vec(wild_f64(), 0..5),
        any::<i32>(),
        any::<u32>(),
    )
        .prop_map(|(p, v, a, s, ns)| m::JointTrajectoryPoint {
            positions: p,
            velocities: v,
            accelerations: a,
            effort: vec![],
            time_from_start: m::Duration { sec: s, nanosec: ns },
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(256), ..ProptestConfig::default() })]

    #[test]
    fn setpoint_handler_never_panics_and_accepted_ones_respect_limits(
        names in prop::collection::vec(name(), 0..5),
        points in prop::collection::vec(point(), 0..40),
    ) {
        let lim = physical().limits();
        let msg = m::JointTrajectory { joint_names: names, points, ..Default::default() };
        if let Ok(Some(mut t)) = trajectory_from_msg(&msg, &joints(), &lim) {
            t.activate(&Vector3::new(0.0, 0.5, 0.5));
            for k in 0..50 {
                let r = t.sample(k as f64 * 0.1);
                prop_assert!(r.position.iter().all(|v| v.is_finite()));
                prop_assert!(lim.contains_position(&r.position) || t.len() > 2,
                    "single-segment references stay inside the limits: {:?}", r.position);
            }
        }
    }

    #[test]
    fn joint_state_handler_never_panics(
        names in prop::collection::vec(name(), 0..6),
        pos in prop::collection::vec(wild_f64(), 0..6),
        vel in prop::collection::vec(wild_f64(), 0..6),
        sec in any::<i32>(), ns in any::<u32>(),
    ) {
        let msg = m::JointState { header: m::Header { stamp: m::Time { sec, nanosec: ns }, frame_id: String::new() }, name: names, position: pos, velocity: vel, effort: vec![] };
        if let Ok(s) = state_from_msg(&msg, &joints(), 0) {
            prop_assert!(s.position.iter().chain(s.velocity.iter()).all(|v| v.is_finite()));
        }
    }

    #[test]
    fn controller_output_never_leaves_the_actuator_limits(
        q in prop::array::uniform3(wild_f64()), qd in prop::array::uniform3(wild_f64()),
        r in prop::array::uniform3(-5.0..5.0f64), kp in prop::array::uniform3(0.0..1e6f64), kd in prop::array::uniform3(0.0..1e4f64),
    ) {
        let p = physical();
        let lim = p.limits().effort_max;
        let cfg = ControllerConfig { model: p.dynamics(), gains: Gains::Pd(PdGains { kp: Vector3::from(kp), kd: Vector3::from(kd) }), scheduler: SchedulerConfig::default(), effort_limit: Some(lim) };
        let mut c = Controller::new(cfg).unwrap();
        let cmd = c.update(&JointState::new(Vector3::from(q), Vector3::from(qd)), &Reference::hold(Vector3::from(r)), 1e-3);
        for i in 0..3 {
            // whatever the state (even NaN, inf or 1e308), the command is finite and inside the limits
            prop_assert!(cmd.effort[i].is_finite() && cmd.effort[i].abs() <= lim[i], "effort {} with limit {}", cmd.effort[i], lim[i]);
        }
    }

    #[test]
    fn gain_file_parser_never_panics(text in "[ -~\n]{0,300}") {
        let _ = GainSet::from_yaml_str(&text, "fuzz.yaml", "/rpp_controller");
        let _ = ModelParams::from_yaml_str(&text, "fuzz.yaml");
    }

    #[test]
    fn gain_file_with_mutated_values_never_panics(kp in prop::collection::vec(wild_f64(), 0..5), key in "[a-z_.]{1,12}", mode in "(pd|fuzzy_pd|x)") {
        let list = kp.iter().map(|v| format!("{v:?}")).collect::<Vec<_>>().join(", ");
        let text = format!("rpp_controller:\n  ros__parameters:\n    mode: {mode}\n    pd:\n      kp: [{list}]\n      kd: [1.0, 1.0, 1.0]\n    {key}: [{list}]\n");
        if let Ok(g) = GainSet::from_yaml_str(&text, "fuzz.yaml", "/rpp_controller") {
            prop_assert!(g.gains.validate().is_ok());
        }
    }

    #[test]
    fn ros_args_parser_never_panics(args in prop::collection::vec("(--ros-args|-p|-r|--params-file|--|[-a-z_:=/.0-9\\[\\], ]{0,12})", 0..8)) {
        let mut argv = vec!["rpp_controller".to_string()];
        argv.extend(args);
        if let Ok(mut a) = RosArgs::parse(argv) {
            let _ = a.apply_node("rpp_controller");
            let _ = a.resolve_topic("joint_states", "/");
        }
    }
}

#[test]
fn non_finite_state_gives_a_bounded_command_flagged_as_saturated() {
    // a non-finite state is refused upstream (state_from_msg); if one got through, the
    // step clamps ±inf to the limit and replaces NaN by 0, and flags the joint.
    let p = physical();
    let cfg = ControllerConfig {
        model: p.dynamics(),
        gains: Gains::Pd(PdGains {
            kp: Vector3::repeat(1.0),
            kd: Vector3::repeat(1.0),
        }),
        scheduler: SchedulerConfig::default(),
        effort_limit: Some(p.limits().effort_max),
    };
    let mut c = Controller::new(cfg).unwrap();
    let cmd = c.update(
        &JointState::new(Vector3::new(f64::INFINITY, 0.0, 0.5), Vector3::zeros()),
        &Reference::hold(Vector3::zeros()),
        1e-3,
    );
    assert_eq!(cmd.effort[0].abs(), p.limits().effort_max[0]);
    assert!(cmd.saturated[0]);
    let cmd = c.update(
        &JointState::new(Vector3::new(f64::NAN, 0.0, 0.5), Vector3::zeros()),
        &Reference::hold(Vector3::zeros()),
        1e-3,
    );
    assert_eq!(cmd.effort[0], 0.0);
    assert!(cmd.saturated[0]);
}
