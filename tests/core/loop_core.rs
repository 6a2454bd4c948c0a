//! The daemon's cycle logic without threads or a bus: staleness, older states, holding,
//! setpoints; and the sim's command validation and brake.

use crate::common::{joints, physical};
use nalgebra::Vector3;
use rpp_control::control::trajectory::{Knot, Trajectory};
use rpp_control::control::{Controller, ControllerConfig, Gains, PdGains, SchedulerConfig};
use rpp_control::model::JointState;
use rpp_control::node::loop_core::{CycleEvents, CycleOutput, LoopCore, SetpointCmd};
use rpp_control::node::sim::{command_from_msg, timeout_force};
use rpp_control::ros::msgs as m;
use rpp_control::ros::node_params::TimeoutAction;
use rpp_control::ros::setpoint::StateSample;
use rpp_control::sim::Plant;

const MS: i64 = 1_000_000;

fn core() -> LoopCore {
    let p = physical();
    let cfg = ControllerConfig {
        model: p.dynamics(),
        gains: Gains::Pd(PdGains {
            kp: Vector3::repeat(50.0),
            kd: Vector3::repeat(14.0),
        }),
        scheduler: SchedulerConfig::default(),
        effort_limit: Some(p.limits().effort_max),
    };
    LoopCore::new(Controller::new(cfg).unwrap(), 0.05, false)
}

fn state(q: [f64; 3], stamp_ms: i64, recv_ms: i64) -> StateSample {
    StateSample {
        position: Vector3::from(q),
        velocity: Vector3::zeros(),
        stamp_ns: stamp_ms * MS,
        recv_ns: recv_ms * MS,
    }
}

#[test]
fn holds_the_first_state_then_follows_a_setpoint() {
    let mut c = core();
    let mut ev = CycleEvents::default();
    assert!(
        matches!(c.cycle(0, 1e-3, None, None, &mut ev), CycleOutput::Stale),
        "no state yet: no command"
    );
    let s0 = state([0.5, 0.1, 0.5], 1, 1);
    let CycleOutput::Command { reference, command, .. } = c.cycle(MS, 1e-3, Some(s0), None, &mut ev) else {
        panic!()
    };
    assert!(ev.resumed);
    assert_eq!(reference.position, s0.position, "holds the first state's position");
    // holding at rest: only gravity compensation on d2
    let g = physical().dynamics().gravity(&s0.position);
    assert!((command.effort - g).norm() < 1e-9);
    let target = Knot {
        time_s: 0.0,
        position: Vector3::new(0.2, 0.5, 1.0),
        velocity: Vector3::repeat(f64::NAN),
        acceleration: Vector3::zeros(),
    };
    let sp = SetpointCmd::Run(Trajectory::from_points(&[target]).unwrap());
    let CycleOutput::Command { reference, .. } = c.cycle(2 * MS, 1e-3, None, Some(sp), &mut ev) else {
        panic!()
    };
    assert_eq!(reference.position, target.position);
}

#[test]
fn stale_states_stop_commands_and_resume_holds_the_current_position() {
    let mut c = core();
    let mut ev = CycleEvents::default();
    let target = Knot {
        time_s: 0.0,
        position: Vector3::new(0.2, 0.5, 1.0),
        velocity: Vector3::repeat(f64::NAN),
        acceleration: Vector3::zeros(),
    };
    c.cycle(
        0,
        1e-3,
        Some(state([0.5, 0.1, 0.5], 0, 0)),
        Some(SetpointCmd::Run(Trajectory::from_points(&[target]).unwrap())),
        &mut ev,
    );
    // 50 ms after the last state it is still fresh (timeout 0.05 s here), 51 ms after it is stale
    assert!(matches!(
        c.cycle(50 * MS, 1e-3, None, None, &mut ev),
        CycleOutput::Command { .. }
    ));
    assert!(matches!(
        c.cycle(51 * MS, 1e-3, None, None, &mut ev),
        CycleOutput::Stale
    ));
    assert!(ev.became_stale && c.is_stale());
    assert!(matches!(
        c.cycle(52 * MS, 1e-3, None, None, &mut ev),
        CycleOutput::Stale
    ));
    assert!(!ev.became_stale, "reported once");
    // fresh states return: hold where the arm is now, not the old target
    let back = state([0.3, 0.2, 0.7], 100, 100);
    let CycleOutput::Command { reference, .. } = c.cycle(100 * MS, 1e-3, Some(back), None, &mut ev) else {
        panic!()
    };
    assert!(ev.resumed);
    assert_eq!(reference.position, back.position);
}

#[test]
fn an_older_state_is_never_used() {
    let mut c = core();
    let mut ev = CycleEvents::default();
    let newer = state([0.5, 0.1, 0.5], 10, 10);
    c.cycle(10 * MS, 1e-3, Some(newer), None, &mut ev);
    let older = state([0.9, 0.9, 0.9], 5, 11);
    let CycleOutput::Command { state: used, .. } = c.cycle(11 * MS, 1e-3, Some(older), None, &mut ev) else {
        panic!()
    };
    assert!(ev.older_state);
    assert_eq!(used, newer);
    // within the timeout an older state cannot refresh the watchdog either
    let CycleOutput::Command { state: used, .. } =
        c.cycle(40 * MS, 1e-3, Some(state([0.9, 0.9, 0.9], 6, 40)), None, &mut ev)
    else {
        panic!()
    };
    assert_eq!(used, newer);
    assert!(matches!(
        c.cycle(61 * MS, 1e-3, None, None, &mut ev),
        CycleOutput::Stale
    ));
    // in wall-clock time an older stamp stays refused even after a silence
    assert!(matches!(
        c.cycle(200 * MS, 1e-3, Some(state([0.4, 0.3, 0.6], 0, 200)), None, &mut ev),
        CycleOutput::Stale
    ));
    // in simulated time, after a silence longer than the timeout, an older stamp is a
    // restarted plant clock: the loop starts over from it, holding its position
    let p = physical();
    let cfg = ControllerConfig {
        model: p.dynamics(),
        gains: Gains::Pd(PdGains {
            kp: Vector3::repeat(50.0),
            kd: Vector3::repeat(14.0),
        }),
        scheduler: SchedulerConfig::default(),
        effort_limit: Some(p.limits().effort_max),
    };
    let mut c = LoopCore::new(Controller::new(cfg).unwrap(), 0.05, true);
    c.cycle(10 * MS, 1e-3, Some(newer), None, &mut ev);
    let restart = state([0.4, 0.3, 0.6], 0, 200);
    let CycleOutput::Command {
        state: used, reference, ..
    } = c.cycle(200 * MS, 1e-3, Some(restart), None, &mut ev)
    else {
        panic!()
    };
    assert_eq!(used, restart);
    assert_eq!(reference.position, restart.position);
}

#[test]
fn sim_commands_are_matched_by_name_and_checked() {
    let joints = joints();
    let msg = m::JointState {
        name: vec!["d3".into(), "theta1".into(), "d2".into()],
        effort: vec![3.0, 1.0, 2.0],
        ..Default::default()
    };
    let c = command_from_msg(&msg, &joints, 0).unwrap();
    assert_eq!(c.effort, Vector3::new(1.0, 2.0, 3.0));
    let bad = m::JointState {
        effort: vec![f64::NAN, 1.0, 2.0],
        ..msg.clone()
    };
    assert!(command_from_msg(&bad, &joints, 0).unwrap_err().contains("`d3`"));
    let short = m::JointState {
        effort: vec![1.0],
        ..msg.clone()
    };
    assert!(command_from_msg(&short, &joints, 0)
        .unwrap_err()
        .contains("effort has 1 values"));
    let missing = m::JointState {
        name: vec!["a".into(), "b".into(), "c".into()],
        ..msg
    };
    assert!(command_from_msg(&missing, &joints, 0).unwrap_err().contains("missing"));
}

#[test]
fn the_brake_stops_the_arm_and_holds_it_against_gravity() {
    let p = physical();
    let plant = Plant::new(p.dynamics(), p.limits(), 1);
    let mut x = JointState::new(Vector3::new(0.0, 0.5, 0.8), Vector3::new(1.0, 0.5, -0.4));
    for _ in 0..500 {
        let f = timeout_force(&plant, TimeoutAction::Brake, 30.0, &x);
        x = plant.step(&x, &f, 1e-3);
    }
    assert!(x.velocity.norm() < 1e-4, "stopped: {}", x.velocity);
    let d2 = x.position[1];
    for _ in 0..500 {
        let f = timeout_force(&plant, TimeoutAction::Brake, 30.0, &x);
        x = plant.step(&x, &f, 1e-3);
    }
    assert!((x.position[1] - d2).abs() < 1e-6, "holds against gravity");
    // zero effort: d2 falls to its lower end stop
    for _ in 0..2000 {
        let f = timeout_force(&plant, TimeoutAction::ZeroEffort, 30.0, &x);
        x = plant.step(&x, &f, 1e-3);
    }
    assert_eq!(x.position[1], p.limits().position_min[1]);
}

#[test]
fn iae_monitor_integrates_every_state_from_the_applied_setpoint_on() {
    use rpp_control::node::iae::IaeMonitor;
    use rpp_control::node::loop_core::Activation;
    let mut m = IaeMonitor::new();
    let target = Vector3::new(1.0, 0.0, 0.0);
    // e(t) = 1 - t on joint 0, states every 1 ms; the setpoint is applied on the state at t = 0.1 s
    let q = |t: f64| Vector3::new(t, 0.0, 0.0);
    for k in 0..=300 {
        let t = k as f64 * 1e-3;
        if k == 150 {
            // the I/O side learns of the activation late: the history fills the gap
            m.on_activation(Activation {
                seq: 1,
                stamp_ns: 100 * MS,
                target,
            });
        }
        m.on_state(k * MS, &q(t));
    }
    // ∫_{0.1}^{0.3} (1 - t) dt = 0.2 - (0.09 - 0.01)/2 = 0.16 (exact for the trapezoid rule)
    assert!((m.iae()[0] - 0.16).abs() < 1e-12, "{}", m.iae()[0]);
    assert_eq!(m.iae()[1], 0.0);
    // the same activation again changes nothing; a new one restarts
    m.on_activation(Activation {
        seq: 1,
        stamp_ns: 100 * MS,
        target,
    });
    assert!((m.iae()[0] - 0.16).abs() < 1e-12);
    m.on_activation(Activation {
        seq: 2,
        stamp_ns: 300 * MS,
        target,
    });
    assert_eq!(m.iae()[0], 0.0);
}

/// A goal judged by the loop (the action's `Follow`): runs the trajectory, ends with one
/// verdict; an abort or a cancel holds the measured position from the next cycle; a topic
/// trajectory during the goal keeps it judged; deactivation drops it.
#[test]
fn an_action_goal_is_judged_every_cycle_and_ends_once() {
    use rpp_control::action::tolerance::{GoalJudge, Tolerances, Verdict};
    let plant = Plant::new(physical().dynamics(), physical().limits(), 1);
    let run = |c: &mut LoopCore, x: &mut JointState, from: i64, n: i64, sp: Option<SetpointCmd>| {
        let mut verdicts = Vec::new();
        let mut ev = CycleEvents::default();
        let mut sp = sp;
        for k in from..from + n {
            let s = StateSample {
                position: x.position,
                velocity: x.velocity,
                stamp_ns: k * MS,
                recv_ns: k * MS,
            };
            if let CycleOutput::Command { command, reference, .. } = c.cycle(k * MS, 1e-3, Some(s), sp.take(), &mut ev)
            {
                *x = plant.step(x, &command.effort, 1e-3);
                if let Some((_, v)) = ev.verdict {
                    verdicts.push((k, v, reference.position));
                }
            }
        }
        verdicts
    };
    let target = Vector3::new(0.6, 0.3, 0.7);
    let traj = || {
        Trajectory::from_points(&[Knot {
            time_s: 0.5,
            position: target,
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
        }])
        .unwrap()
    };
    let judge = |token, path: f64, goal: f64, goal_time: f64| GoalJudge {
        token,
        tol: Tolerances::defaults([path; 3], [goal; 3], 0.05, goal_time),
    };
    let mut c = core();
    let mut x = JointState::new(Vector3::new(0.5, 0.1, 0.5), Vector3::zeros());
    run(&mut c, &mut x, 1, 10, None);
    // success: within 1 mm and at rest after the last point, once
    let v = run(
        &mut c,
        &mut x,
        11,
        3000,
        Some(SetpointCmd::Follow(traj(), judge(1, 0.0, 1e-3, 0.0))),
    );
    assert_eq!(v.len(), 1, "{v:?}");
    assert_eq!(v[0].1, Verdict::Succeeded);
    assert!(v[0].0 >= 11 + 500, "not before the last point: cycle {}", v[0].0);
    assert!((x.position - target).norm() < 2e-3);
    assert_eq!(c.goal_progress(), None);
    // a path tolerance no real arm keeps: aborted while running, then holds where it was
    let back = Trajectory::from_points(&[Knot {
        time_s: 0.5,
        position: Vector3::new(0.5, 0.1, 0.5),
        velocity: Vector3::zeros(),
        acceleration: Vector3::zeros(),
    }])
    .unwrap();
    let v = run(
        &mut c,
        &mut x,
        3100,
        600,
        Some(SetpointCmd::Follow(back, judge(2, 1e-9, 0.0, 0.0))),
    );
    assert!(matches!(v.as_slice(), [(_, Verdict::PathViolated { .. }, _)]), "{v:?}");
    let held = x.position;
    run(&mut c, &mut x, 3700, 500, None);
    assert!(
        (x.position - held).norm() < 1e-3,
        "holds after the abort: {:?} vs {held:?}",
        x.position
    );
    // an unreachable goal tolerance with a goal time: aborted that long after the last point
    let v = run(
        &mut c,
        &mut x,
        4300,
        2000,
        Some(SetpointCmd::Follow(traj(), judge(3, 0.0, 1e-12, 0.2))),
    );
    let [(k, Verdict::GoalTimeViolated { late_s }, _)] = v.as_slice() else {
        panic!("{v:?}")
    };
    assert!(*late_s > 0.2 && *late_s < 0.202 && *k >= 4300 + 700, "{v:?}");
    // cancel: no verdict, holds the measured position
    let far = Trajectory::from_points(&[Knot {
        time_s: 2.0,
        position: Vector3::new(0.5, 0.8, 0.9),
        velocity: Vector3::zeros(),
        acceleration: Vector3::zeros(),
    }])
    .unwrap();
    assert!(run(
        &mut c,
        &mut x,
        6400,
        300,
        Some(SetpointCmd::Follow(far, judge(4, 0.0, 1e-3, 0.0)))
    )
    .is_empty());
    assert_eq!(c.goal_progress().map(|(t, _)| t), Some(4));
    assert!(run(&mut c, &mut x, 6700, 5, Some(SetpointCmd::Cancel)).is_empty());
    assert_eq!(c.goal_progress(), None);
    let held = x.position;
    run(&mut c, &mut x, 6705, 500, None);
    assert!((x.position - held).norm() < 2e-3, "holds after cancel");
    // a topic trajectory during a goal: judged against it; deactivation drops the goal
    run(
        &mut c,
        &mut x,
        7300,
        10,
        Some(SetpointCmd::Follow(far, judge(5, 0.0, 1e-3, 0.0))),
    );
    let v = run(&mut c, &mut x, 7310, 2500, Some(SetpointCmd::Run(traj())));
    assert_eq!(v.len(), 1, "{v:?}");
    assert_eq!(
        (v[0].1, (v[0].2 - target).norm() < 1e-12),
        (Verdict::Succeeded, true),
        "{v:?}"
    );
    run(
        &mut c,
        &mut x,
        9900,
        10,
        Some(SetpointCmd::Follow(far, judge(6, 0.0, 1e-3, 0.0))),
    );
    c.set_active(false);
    assert_eq!(c.goal_progress(), None, "deactivation ends the goal");
}
