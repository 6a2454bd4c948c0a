//! The real-time path allocates nothing: a counting global allocator around the
//! controller step, the plant step and the metrics accumulator, and around the node's whole
//! cycle (`LoopCore::cycle` taking states and setpoints, config swaps, the phase lock).
//!
//! Its own test binary, not a module of `tests/core/`: a binary has one
//! `#[global_allocator]`, so in a shared one every other test would allocate through the
//! counter too (counted per thread, so still right, but no longer on the allocator the
//! code runs on); here the allocator under test is the one unusual thing in the process.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use nalgebra::Vector3;
use rpp_control::action::tolerance::{GoalJudge, Tolerances, Verdict};
use rpp_control::control::trajectory::{Knot, Trajectory};
use rpp_control::control::{
    AdaptiveGains, Controller, ControllerConfig, Dw2Input, FuzzyPdGains, FuzzyPidGains, Gains, PdGains, Reference,
    RobustGains, RobustParams, SchedulerConfig, Theta, ThetaBounds,
};
use rpp_control::model::JointState;
use rpp_control::node::loop_core::{CycleEvents, CycleOutput, LoopCore, SetpointCmd};
use rpp_control::ros::setpoint::StateSample;
use rpp_control::rt::phase::PhaseLock;
use rpp_control::sim::metrics::MetricsAccumulator;
use rpp_control::sim::{run_episode, Plant, Scenario};

mod common;
use common::physical;

struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCS.with(|c| c.get())
}

#[test]
fn controller_and_plant_steps_allocate_nothing() {
    let p = physical();
    let g = FuzzyPdGains {
        kp_base: Vector3::new(40.0, 25.0, 30.0),
        kp_reg: Vector3::new(40.0, 25.0, 30.0),
        kd_base: Vector3::new(10.0, 8.0, 9.0),
        kd_reg: Vector3::new(10.0, 8.0, 9.0),
    };
    let sched = SchedulerConfig {
        dw2_input: Dw2Input::ErrorRate,
        ..SchedulerConfig::default()
    };
    let cfg = ControllerConfig {
        model: p.dynamics(),
        gains: Gains::FuzzyPd(g),
        scheduler: sched,
        effort_limit: Some(p.limits().effort_max),
    };
    let mut c = Controller::new(cfg).unwrap();
    let plant = Plant::new(p.dynamics(), p.limits(), 2);
    let s = Scenario::table4();
    let mut x = s.initial_state();
    let r = Reference::hold(s.target_vector());
    let mut acc = MetricsAccumulator::new(1e-3, &x.position, &s.target_vector());
    // warm up (lazy statics, if any)
    let _ = c.update(&x, &r, 1e-3);
    let before = allocations();
    let mut sum = 0.0;
    for k in 0..5000 {
        let cmd = c.update(&x, &r, 1e-3);
        acc.add(
            k as f64 * 1e-3,
            &(x.position - r.position),
            Some((&cmd.effort, &cmd.saturated)),
        );
        x = plant.step(&x, &cmd.effort, 1e-3);
        sum += cmd.effort[0];
    }
    let after = allocations();
    assert_eq!(
        after - before,
        0,
        "the real-time path allocated {} times",
        after - before
    );
    // the loop did real work (and is not optimised away)
    assert!(sum.is_finite() && (x.position - s.target_vector()).norm() < 1e-3);
    // a whole episode without a recorder allocates only for its result (names, joint vec)
    let names = p.joint_names();
    let before = allocations();
    let _m = run_episode(&mut c, &plant, &s, &names, &mut ());
    let per_episode = allocations() - before;
    assert!(
        per_episode <= 8,
        "episode allocated {per_episode} times (only its result may allocate)"
    );
    let _ = JointState::default();
}

#[test]
fn the_nodes_loop_cycle_allocates_nothing() {
    let p = physical();
    let cfg = |kp: f64| ControllerConfig {
        model: p.dynamics(),
        gains: Gains::FuzzyPd(FuzzyPdGains {
            kp_base: Vector3::repeat(kp),
            kp_reg: Vector3::repeat(kp),
            kd_base: Vector3::repeat(10.0),
            kd_reg: Vector3::repeat(10.0),
        }),
        scheduler: SchedulerConfig::default(),
        effort_limit: Some(p.limits().effort_max),
    };
    let mut core = LoopCore::new(Controller::new(cfg(40.0)).unwrap(), 0.2, false);
    let plant = Plant::new(p.dynamics(), p.limits(), 1);
    let mut phase = PhaseLock::new(1_000_000, 100_000);
    let s = Scenario::table4();
    let mut x = s.initial_state();
    // everything the I/O side hands over is built before counting (as the node does)
    let step = Trajectory::from_points(&[Knot {
        time_s: 0.0,
        position: s.target_vector(),
        velocity: Vector3::zeros(),
        acceleration: Vector3::zeros(),
    }])
    .unwrap();
    let path = Trajectory::from_points(&[
        Knot {
            time_s: 0.5,
            position: Vector3::new(0.3, 0.4, 0.8),
            velocity: Vector3::new(0.1, 0.1, 0.1),
            acceleration: Vector3::zeros(),
        },
        Knot {
            time_s: 1.0,
            position: s.target_vector(),
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
        },
    ])
    .unwrap();
    let (cfg_a, cfg_b) = (cfg(60.0), cfg(45.0));
    // an action goal, judged every cycle (generous tolerances: it succeeds)
    let judge = GoalJudge {
        token: 9,
        tol: Tolerances::defaults([0.5; 3], [0.01; 3], 0.05, 0.0),
    };
    let mut verdicts = 0;
    let mut ev = CycleEvents::default();
    let sample = |x: &JointState, k: i64| StateSample {
        position: x.position,
        velocity: x.velocity,
        stamp_ns: k * 1_000_000,
        recv_ns: k * 1_000_000 + 20_000,
    };
    let _ = core.cycle(0, 1e-3, Some(sample(&x, 0)), None, &mut ev);
    let before = allocations();
    let (mut commands, mut next) = (0, 0i64);
    for k in 1..4000i64 {
        let sp = match k {
            100 => Some(SetpointCmd::Run(step)),
            1500 => Some(SetpointCmd::Follow(path, judge)),
            3000 => Some(SetpointCmd::Cancel),
            _ => None,
        };
        match k {
            700 => assert!(core.apply_config(cfg_a)),
            2200 => assert!(core.apply_config(cfg_b)),
            _ => {}
        }
        // a duplicate (refused as older) every 50th cycle, a state every other cycle
        let st = match k % 50 {
            0 => Some(sample(&x, k - 1)),
            _ if k % 2 == 0 => Some(sample(&x, k)),
            _ => None,
        };
        let now = k * 1_000_000 + 170_000; // 150 µs after each state: the lock pulls in
        if let Some(st) = st.as_ref() {
            next += phase.correction(now - st.recv_ns);
        }
        if let CycleOutput::Command { command, .. } = core.cycle(now, 1e-3, st, sp, &mut ev) {
            x = plant.step(&x, &command.effort, 1e-3);
            commands += 1;
        }
        let _ = core.activation();
        let _ = core.goal_progress();
        if let Some((9, Verdict::Succeeded)) = ev.verdict {
            verdicts += 1;
        }
    }
    let after = allocations();
    assert_eq!(after - before, 0, "the node's cycle allocated {} times", after - before);
    assert_eq!(verdicts, 1, "the goal was judged and succeeded once");
    // it did the work: commanded every cycle, ended holding at the target
    assert_eq!(commands, 3999);
    assert!((x.position - s.target_vector()).norm() < 1e-3, "{:?}", x.position);
    assert!(next != 0, "the phase lock moved the deadline");
}

#[test]
fn every_mode_allocates_nothing_including_switches_and_resets() {
    let p = physical();
    let d = p.dynamics();
    let fz = FuzzyPdGains {
        kp_base: Vector3::repeat(100.0),
        kp_reg: Vector3::repeat(100.0),
        kd_base: Vector3::repeat(20.0),
        kd_reg: Vector3::repeat(2.0),
    };
    let modes = [
        Gains::Pd(PdGains {
            kp: Vector3::new(50.0, 30.0, 40.0),
            kd: Vector3::new(14.0, 10.0, 12.0),
        }),
        Gains::FuzzyPd(fz),
        Gains::FuzzyPid(FuzzyPidGains {
            pd: fz,
            ki: Vector3::repeat(500.0),
            integral_limit: Vector3::repeat(0.1),
        }),
        Gains::Robust(RobustGains {
            pd: fz,
            robust: RobustParams {
                lambda: Vector3::repeat(20.0),
                boundary_layer: Vector3::repeat(0.02),
                margin: Vector3::repeat(0.5),
                bounds: ThetaBounds::around(&d, 0.3, 6.0, Vector3::new(10.0, 30.0, 20.0)),
            },
        }),
        Gains::Adaptive(AdaptiveGains {
            lambda: Vector3::repeat(15.0),
            kd: Vector3::new(60.0, 250.0, 150.0),
            gamma: Theta::from([0.5, 0.5, 5.0, 5.0, 5.0, 100.0, 500.0, 500.0]),
            bounds: ThetaBounds::around(&d, 0.5, 10.0, Vector3::new(20.0, 50.0, 30.0)),
        }),
        Gains::FuzzyDirect(FuzzyPdGains {
            kp_base: Vector3::new(150.0, 1000.0, 500.0),
            kp_reg: Vector3::new(150.0, 1000.0, 500.0),
            kd_base: Vector3::new(30.0, 150.0, 80.0),
            kd_reg: Vector3::new(5.0, 10.0, 10.0),
        }),
    ];
    let cfgs = modes.map(|g| ControllerConfig {
        model: d,
        gains: g,
        scheduler: SchedulerConfig::default(),
        effort_limit: Some(p.limits().effort_max),
    });
    let plant = Plant::new(d.with_payload(2.0), p.limits(), 1);
    let s = Scenario::table4();
    let r = Reference::hold(s.target_vector());
    for (m, cfg) in cfgs.iter().enumerate() {
        let mut c = Controller::new(*cfg).unwrap();
        let other = cfgs[(m + 1) % cfgs.len()];
        let mut x = s.initial_state();
        let _ = c.update(&x, &r, 1e-3);
        let before = allocations();
        let mut sum = 0.0;
        for k in 0..6000 {
            match k {
                2000 => assert!(c.update_config(other).is_ok()),
                3000 => assert!(c.update_config(*cfg).is_ok()),
                4000 => c.reset(),
                _ => {}
            }
            let cmd = c.update(&x, &r, 1e-3);
            if let Some(e) = c.estimates() {
                sum += e.values[0];
            }
            x = plant.step(&x, &cmd.effort, 1e-3);
            sum += cmd.effort[0] + c.integral()[1];
        }
        let n = allocations() - before;
        assert_eq!(n, 0, "mode {} allocated {n} times", cfg.gains.mode_name());
        assert!(sum.is_finite());
    }
}

/// The node's loop in `adaptive` mode: cycles (with a stale phase and the reset on resume),
/// the estimates taken on every state-topic step and handed to the publisher through a
/// bounded channel of `Copy` values, as `node::controller` does.
#[test]
fn adaptive_node_cycle_and_estimates_hand_off_allocate_nothing() {
    use rpp_control::control::Estimates;
    // the node's hand-off to its publisher thread (rt::ring::Ring, as rt_loop uses it)
    use rpp_control::rt::ring::Ring;
    let p = physical();
    let d = p.dynamics();
    let cfg = ControllerConfig {
        model: d,
        gains: Gains::Adaptive(AdaptiveGains {
            lambda: Vector3::repeat(15.0),
            kd: Vector3::new(60.0, 250.0, 150.0),
            gamma: Theta::from([0.5, 0.5, 5.0, 5.0, 5.0, 100.0, 500.0, 500.0]),
            bounds: ThetaBounds::around(&d, 0.5, 10.0, Vector3::new(20.0, 50.0, 30.0)),
        }),
        scheduler: SchedulerConfig::default(),
        effort_limit: Some(p.limits().effort_max),
    };
    #[derive(Clone, Copy)]
    #[allow(dead_code)]
    struct Out {
        command: rpp_control::control::Command,
        estimates: Option<Estimates>,
    }
    let ring = Ring::<Out>::new(256);
    let mut core = LoopCore::new(Controller::new(cfg).unwrap(), 0.2, false);
    let plant = Plant::new(d.with_payload(1.0), p.limits(), 1);
    let s = Scenario::table4();
    let mut x = s.initial_state();
    let step = Trajectory::from_points(&[Knot {
        time_s: 0.0,
        position: s.target_vector(),
        velocity: Vector3::zeros(),
        acceleration: Vector3::zeros(),
    }])
    .unwrap();
    let mut ev = CycleEvents::default();
    let sample = |x: &JointState, k: i64| StateSample {
        position: x.position,
        velocity: x.velocity,
        stamp_ns: k * 1_000_000,
        recv_ns: k * 1_000_000,
    };
    let _ = core.cycle(0, 1e-3, Some(sample(&x, 0)), None, &mut ev);
    let before = allocations();
    let (mut sent, mut resumed) = (0, 0);
    for k in 1..3000i64 {
        let sp = (k == 10).then_some(SetpointCmd::Run(step));
        // states stop for 0.3 s (stale: the loop stops commanding), then resume
        let st = (!(1000..1300).contains(&k)).then(|| sample(&x, k));
        if let CycleOutput::Command { command, .. } = core.cycle(k * 1_000_000, 1e-3, st, sp, &mut ev) {
            x = plant.step(&x, &command.effort, 1e-3);
            let estimates = if k % 10 == 0 {
                core.controller().estimates()
            } else {
                None
            };
            if ring.push(Out { command, estimates }) {
                sent += 1;
            }
        }
        if ev.resumed {
            resumed += 1;
        }
        if k % 200 == 0 {
            // the publisher side (not counted as the loop's, but allocation-free too)
            while ring.pop().is_some() {}
        }
    }
    let n = allocations() - before;
    assert_eq!(n, 0, "adaptive node cycle allocated {n} times");
    assert!(sent > 2000 && resumed == 1, "sent {sent}, resumed {resumed}");
    // after the resume the estimates started again from the model's θ and stayed in the box
    let e = core.controller().estimates().unwrap();
    for k in 0..8 {
        assert!(e.lower[k] <= e.values[k] && e.values[k] <= e.upper[k]);
    }
}
