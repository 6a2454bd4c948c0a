//! The real-time path allocates nothing: a counting global allocator around the
//! controller step, the plant step and the metrics accumulator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use nalgebra::Vector3;
use rpp_control::control::{Controller, ControllerConfig, Dw2Input, FuzzyPdGains, Gains, Reference, SchedulerConfig};
use rpp_control::model::{JointState, ModelParams};
use rpp_control::sim::metrics::MetricsAccumulator;
use rpp_control::sim::{run_episode, Plant, Scenario};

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
    let p = ModelParams::preset("physical").unwrap();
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
