//! Speed of the core, printed as figures (run: `cargo bench --bench core`).
//!
//! * controller step (PD and fuzzy PD, computed torque), ns/step
//! * controller step of the modes for a wrong model (fuzzy PID, robust, adaptive, fuzzy direct), ns/step
//! * plant step (RK4), ns/step
//! * one 5 s episode at 1 kHz (fuzzy PD + computed torque + RK4), µs/episode
//! * the paper preset's two tuning stages (2 × 10 × 101 episodes), wall time on all cores
//! * identification of a 20 s recording at 1 kHz (filters, regressor, bounded fit), ms
//!   (issue 20's target: a 20 s bag in under 1 s; `rpp_tune identify` prints the time with
//!   the bag's reading too), and the excitation design, s

use std::hint::black_box;
use std::time::Instant;

use nalgebra::Vector3;
use rpp_control::control::{
    AdaptiveGains, Controller, ControllerConfig, FuzzyPdGains, FuzzyPidGains, Gains, PdGains, Reference, RobustGains,
    RobustParams, SchedulerConfig, Theta, ThetaBounds,
};
use rpp_control::model::ModelParams;
use rpp_control::sim::{run_episode, Plant, Scenario};
use rpp_control::tune::job::run_stage;
use rpp_control::tune::objective::Stage;
use rpp_control::tune::presets::TuneSettings;

fn best_of<F: FnMut() -> f64>(reps: usize, mut f: F) -> f64 {
    (0..reps).map(|_| f()).fold(f64::INFINITY, f64::min)
}

fn main() {
    let p = ModelParams::preset("physical").unwrap();
    let fz = Gains::FuzzyPd(FuzzyPdGains {
        kp_base: Vector3::new(50.0, 27.92, 35.69),
        kp_reg: Vector3::new(50.0, 27.79, 35.03),
        kd_base: Vector3::new(10.99, 10.61, 12.0),
        kd_reg: Vector3::new(14.0, 10.0, 12.0),
    });
    let pd = Gains::Pd(PdGains {
        kp: Vector3::new(50.0, 30.0, 40.0),
        kd: Vector3::new(14.0, 10.0, 12.0),
    });
    let cfg = |g| ControllerConfig {
        model: p.dynamics(),
        gains: g,
        scheduler: SchedulerConfig::default(),
        effort_limit: Some(p.limits().effort_max),
    };
    let s = Scenario::table4();
    let x = s.initial_state();
    let r = Reference::hold(s.target_vector());
    let n = 2_000_000;
    for (label, g) in [("PD", pd), ("fuzzy PD", fz)] {
        let mut c = Controller::new(cfg(g)).unwrap();
        let ns = best_of(5, || {
            let t0 = Instant::now();
            let mut xs = x;
            for k in 0..n {
                xs.position[0] = 0.3 + (k & 255) as f64 * 1e-3;
                black_box(c.update(black_box(&xs), black_box(&r), 1e-3));
            }
            t0.elapsed().as_secs_f64() * 1e9 / n as f64
        });
        println!("controller step ({label} + computed torque): {ns:.1} ns/step");
    }
    let d = p.dynamics();
    let Gains::FuzzyPd(fzg) = fz else { unreachable!() };
    let new_modes = [
        Gains::FuzzyPid(FuzzyPidGains {
            pd: fzg,
            ki: Vector3::repeat(500.0),
            integral_limit: Vector3::repeat(0.1),
        }),
        Gains::Robust(RobustGains {
            pd: fzg,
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
    for g in new_modes {
        let mut c = Controller::new(cfg(g)).unwrap();
        let ns = best_of(5, || {
            c.reset();
            let t0 = Instant::now();
            let mut xs = x;
            for k in 0..n {
                xs.position[0] = 0.3 + (k & 255) as f64 * 1e-3;
                black_box(c.update(black_box(&xs), black_box(&r), 1e-3));
            }
            t0.elapsed().as_secs_f64() * 1e9 / n as f64
        });
        println!("controller step ({}): {ns:.1} ns/step", g.mode_name());
    }
    let plant = Plant::new(p.dynamics(), p.limits(), 1);
    let ns = best_of(5, || {
        let t0 = Instant::now();
        let mut xs = x;
        for _ in 0..n {
            xs = plant.step(black_box(&xs), black_box(&Vector3::new(1.0, 60.0, 1.0)), 1e-6);
        }
        black_box(xs);
        t0.elapsed().as_secs_f64() * 1e9 / n as f64
    });
    println!("plant step (RK4, 1 substep, end stops): {ns:.1} ns/step");
    let names = p.joint_names();
    let mut fuzzy_episode_us = 0.0;
    for (label, g) in [("PD", pd), ("fuzzy PD", fz)] {
        let mut c = Controller::new(cfg(g)).unwrap();
        let us = best_of(5, || {
            let reps = 400;
            let t0 = Instant::now();
            for _ in 0..reps {
                black_box(run_episode(&mut c, &plant, black_box(&s), &names, &mut ()));
            }
            t0.elapsed().as_secs_f64() * 1e6 / reps as f64
        });
        println!("episode (5 s at 1 kHz, {label}, computed torque, RK4): {us:.1} µs/episode");
        fuzzy_episode_us = us;
    }
    // the same sampled-data loop in plain numpy (benches/numpy_episode.py), same run
    let d = p.dynamics();
    let params = format!("{},{},{},{},{},{}", d.j0, d.mu, d.m_lift, d.m_rad, d.c3, d.g);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/numpy_episode.py");
    match std::process::Command::new("python3")
        .args([script, "--reps", "3", "--params", &params])
        .output()
    {
        Ok(o) if o.status.success() => {
            let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_default();
            let np_s = v["seconds_per_episode"].as_f64().unwrap_or(f64::NAN);
            println!(
                "numpy episode (same loop, numpy {}): {:.1} ms/episode -> Rust is {:.0}x faster",
                v["numpy"].as_str().unwrap_or("?"),
                np_s * 1e3,
                np_s * 1e6 / fuzzy_episode_us
            );
        }
        Ok(o) => println!(
            "numpy comparison skipped: {}",
            String::from_utf8_lossy(&o.stderr).lines().last().unwrap_or("")
        ),
        Err(e) => println!("numpy comparison skipped: python3 not runnable: {e}"),
    }
    let settings = TuneSettings::paper(1);
    let pp = ModelParams::preset("paper").unwrap();
    let wall = best_of(3, || {
        let t0 = Instant::now();
        let a = run_stage(&settings, &pp, Stage::Pd, &mut ()).unwrap();
        let b = run_stage(&settings, &pp, Stage::FuzzyPd, &mut ()).unwrap();
        black_box((a.cost, b.cost));
        t0.elapsed().as_secs_f64()
    });
    println!(
        "paper preset, both stages ({} episodes, {} rayon threads): {wall:.3} s wall",
        2 * settings.pso.particles * (settings.pso.max_iterations + 1),
        rayon::current_num_threads()
    );
    // identification: a closed loop following an excitation on a plant with payload and
    // friction, 20 s at 1 kHz with the bus tests' noise, then identify() on it
    use rpp_control::ident::excite::{design, ExciteConfig};
    use rpp_control::ident::identify::{identify, IdentifyConfig, Segment};
    let t0 = Instant::now();
    let e = design(&p.dynamics(), &p.limits(), &ExciteConfig::default()).unwrap();
    let design_s = t0.elapsed().as_secs_f64();
    let truth = p
        .dynamics()
        .with_payload(5.0)
        .with_friction(rpp_control::model::Friction {
            viscous: [0.5, 20.0, 10.0],
            coulomb: [0.3, 8.0, 4.0],
            ..rpp_control::model::Friction::NONE
        });
    let mut c = Controller::new(cfg(pd)).unwrap();
    let mut s = Scenario::table4();
    s.duration_s = e.duration_s;
    s.initial_position = e.sample(0.0).0.into();
    s.noise_position_std = [1e-5; 3];
    s.noise_velocity_std = [1e-4; 3];
    let mut trace = rpp_control::sim::Trace::default();
    rpp_control::sim::run_episode_observed(
        &mut c,
        &Plant::new(truth, p.limits(), 1),
        &s,
        &e,
        &p.joint_names(),
        &mut trace,
        |_, _| {},
    );
    let seg = Segment {
        q: trace.samples.iter().map(|x| x.measured.position).collect(),
        qd: trace.samples.iter().map(|x| x.measured.velocity).collect(),
        tau: trace.samples.iter().map(|x| x.command.effort).collect(),
    };
    let cfg_id = IdentifyConfig::new(1000.0, p.gravity_m_s2, &p.limits());
    let ms = best_of(5, || {
        let t0 = Instant::now();
        black_box(identify(std::slice::from_ref(&seg), &cfg_id).unwrap());
        t0.elapsed().as_secs_f64() * 1e3
    });
    println!("identify, 20 s at 1 kHz ({} samples, 11 parameters): {ms:.1} ms; excitation design (30 × 150 PSO): {design_s:.2} s", seg.q.len());
}
