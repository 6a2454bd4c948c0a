use rpp_control::tune::pso::*;

/// Box-bounded test problem backed by a plain function pointer.
struct Fun {
    lower: Vec<f64>,
    upper: Vec<f64>,
    f: fn(&[f64]) -> f64,
}

impl Problem for Fun {
    fn dim(&self) -> usize {
        self.lower.len()
    }
    fn lower(&self) -> &[f64] {
        &self.lower
    }
    fn upper(&self) -> &[f64] {
        &self.upper
    }
    fn cost(&self, x: &[f64]) -> f64 {
        (self.f)(x)
    }
}

const X_STAR: [f64; 5] = [1.0, -2.0, 0.5, 3.0, -1.0];

fn shifted_sphere(x: &[f64]) -> f64 {
    x.iter().zip(X_STAR).map(|(a, b)| (a - b).powi(2)).sum()
}

fn rosenbrock(x: &[f64]) -> f64 {
    (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2)
}

fn rastrigin(x: &[f64]) -> f64 {
    10.0 * x.len() as f64
        + x.iter()
            .map(|a| a * a - 10.0 * (2.0 * std::f64::consts::PI * a).cos())
            .sum::<f64>()
}

fn sphere5() -> Fun {
    Fun {
        lower: vec![-5.0; 5],
        upper: vec![5.0; 5],
        f: shifted_sphere,
    }
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
}

#[test]
fn spso_default_solves_shifted_sphere() {
    for seed in [1, 2, 3] {
        let r = minimize(&sphere5(), &PsoConfig::spso2011(seed), &mut ()).unwrap();
        assert!(r.best_cost < 1e-6, "seed {seed}: cost {}", r.best_cost);
        assert!(dist(&r.best_x, &X_STAR) < 1e-3, "seed {seed}: {:?}", r.best_x);
        assert_eq!(r.stop, StopReason::MaxIterations);
        assert_eq!(r.history.len(), 101);
        assert_eq!(r.evaluations, 20 * 101);
        assert_eq!(r.history.last().unwrap().evaluations, r.evaluations);
        assert_eq!(r.history.last().unwrap().best_cost, r.best_cost);
    }
}

#[test]
fn rosenbrock_2d_reaches_one_one() {
    let p = Fun {
        lower: vec![-2.0; 2],
        upper: vec![2.0; 2],
        f: rosenbrock,
    };
    let cfg = PsoConfig {
        particles: 30,
        max_iterations: 300,
        ..PsoConfig::spso2011(7)
    };
    let r = minimize(&p, &cfg, &mut ()).unwrap();
    assert!(dist(&r.best_x, &[1.0, 1.0]) < 1e-2, "{:?}", r.best_x);
}

#[test]
fn paper_preset_stays_in_bounds_and_is_monotone() {
    let p = sphere5();
    let r = minimize(&p, &PsoConfig::paper(42), &mut ()).unwrap();
    assert_eq!(r.history.len(), 101);
    assert_eq!(r.evaluations, 10 * 101);
    for (t, rec) in r.history.iter().enumerate() {
        assert_eq!(rec.iteration, t);
        assert!(rec.best_cost.is_finite());
        assert!(rec.mean_cost.is_finite());
        assert!(rec.mean_cost >= rec.best_cost);
    }
    for w in r.history.windows(2) {
        assert!(w[1].best_cost <= w[0].best_cost);
    }
    for (d, x) in r.best_x.iter().enumerate() {
        assert!((p.lower[d]..=p.upper[d]).contains(x));
    }
    assert!(r.best_cost < r.history[0].best_cost);
}

/// Observer checks every reported gbest position is inside the box.
#[test]
fn observer_sees_every_iteration_inside_bounds() {
    let p = sphere5();
    let mut seen = Vec::new();
    let mut obs = FnObserver(|rec: &IterationRecord, x: &[f64]| {
        assert!(x.iter().all(|v| (-5.0..=5.0).contains(v)));
        seen.push(rec.clone());
    });
    let r = minimize(&p, &PsoConfig::paper(3), &mut obs).unwrap();
    assert_eq!(seen, r.history);
}

fn run_in_pool(threads: usize, cfg: &PsoConfig) -> PsoResult {
    let p = Fun {
        lower: vec![-5.12; 6],
        upper: vec![5.12; 6],
        f: rastrigin,
    };
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| minimize(&p, cfg, &mut ()).unwrap())
}

/// `(iteration, best_cost bits, mean_cost bits, evaluations)`.
type RecordBits = (usize, u64, u64, usize);

fn bits(r: &PsoResult) -> (Vec<u64>, Vec<RecordBits>) {
    (
        r.best_x.iter().map(|v| v.to_bits()).collect(),
        r.history
            .iter()
            .map(|h| (h.iteration, h.best_cost.to_bits(), h.mean_cost.to_bits(), h.evaluations))
            .collect(),
    )
}

#[test]
fn same_seed_is_bit_identical_across_thread_counts() {
    let cfg = PsoConfig {
        particles: 40,
        max_iterations: 60,
        inertia: Inertia::LinearDecreasing { start: 0.9, end: 0.4 },
        ..PsoConfig::spso2011(12345)
    };
    let one = run_in_pool(1, &cfg);
    let two = run_in_pool(2, &cfg);
    assert_eq!(bits(&one), bits(&two));
    assert_eq!(one.best_cost.to_bits(), two.best_cost.to_bits());
    // And repeatable in the same pool size.
    assert_eq!(bits(&two), bits(&run_in_pool(2, &cfg)));
}

#[test]
fn different_seeds_differ() {
    let a = minimize(&sphere5(), &PsoConfig::paper(1), &mut ()).unwrap();
    let b = minimize(&sphere5(), &PsoConfig::paper(2), &mut ()).unwrap();
    assert_ne!(bits(&a), bits(&b));
    assert_ne!(a.best_x, b.best_x);
}

#[test]
fn stall_stops_early() {
    // Constant cost: gbest never improves, so it stalls after exactly `stall_iterations`.
    let flat = Fun {
        lower: vec![-1.0; 3],
        upper: vec![1.0; 3],
        f: |_| 1.0,
    };
    let cfg = PsoConfig {
        stall_iterations: Some(5),
        ..PsoConfig::spso2011(9)
    };
    let r = minimize(&flat, &cfg, &mut ()).unwrap();
    assert_eq!(r.stop, StopReason::Stalled);
    assert_eq!(r.history.len(), 1 + 5);
    assert_eq!(r.evaluations, 20 * 6);

    // Sphere with a loose relative tolerance also stalls before the iteration limit.
    let cfg = PsoConfig {
        max_iterations: 10_000,
        stall_iterations: Some(10),
        stall_tolerance: 1e-2,
        ..PsoConfig::spso2011(9)
    };
    let r = minimize(&sphere5(), &cfg, &mut ()).unwrap();
    assert_eq!(r.stop, StopReason::Stalled);
    assert!(r.history.len() < 10_001);
}

#[test]
fn target_stops_early() {
    let cfg = PsoConfig {
        max_iterations: 1000,
        target_cost: Some(1e-2),
        ..PsoConfig::spso2011(5)
    };
    let r = minimize(&sphere5(), &cfg, &mut ()).unwrap();
    assert_eq!(r.stop, StopReason::TargetReached);
    assert!(r.best_cost <= 1e-2);
    assert!(r.history.len() < 1001);
    // Previous iteration had not reached the target yet.
    let n = r.history.len();
    assert!(n == 1 || r.history[n - 2].best_cost > 1e-2);
}

#[test]
fn infeasible_costs_are_infinite() {
    // NaN everywhere except x[0] > 0.
    let p = Fun {
        lower: vec![-1.0; 2],
        upper: vec![1.0; 2],
        f: |x| {
            if x[0] > 0.0 {
                x[0] * x[0] + x[1] * x[1]
            } else {
                f64::NAN
            }
        },
    };
    let r = minimize(&p, &PsoConfig::spso2011(4), &mut ()).unwrap();
    assert!(r.best_cost.is_finite());
    assert!(r.best_x[0] > 0.0);
    for h in &r.history {
        assert!(!h.best_cost.is_nan() && !h.mean_cost.is_nan());
    }

    let never = Fun {
        lower: vec![0.0],
        upper: vec![1.0],
        f: |_| f64::NAN,
    };
    let cfg = PsoConfig {
        max_iterations: 3,
        ..PsoConfig::paper(0)
    };
    let r = minimize(&never, &cfg, &mut ()).unwrap();
    assert_eq!(r.best_cost, f64::INFINITY);
    assert_eq!(r.history[0].mean_cost, f64::INFINITY);
    assert!((0.0..=1.0).contains(&r.best_x[0]));
}

#[test]
fn bad_config_and_bounds_are_errors_naming_the_field() {
    let p = sphere5();

    let cfg = PsoConfig {
        particles: 0,
        ..PsoConfig::paper(0)
    };
    let e = minimize(&p, &cfg, &mut ()).unwrap_err();
    assert!(e.to_string().contains("particles"), "{e}");
    assert_eq!(cfg.validate(), Err(e));

    let cfg = PsoConfig {
        c1: f64::NAN,
        ..PsoConfig::paper(0)
    };
    assert!(cfg.validate().unwrap_err().to_string().contains("c1"));
    let cfg = PsoConfig {
        inertia: Inertia::LinearDecreasing {
            start: 0.9,
            end: f64::INFINITY,
        },
        ..PsoConfig::paper(0)
    };
    assert!(cfg.validate().unwrap_err().to_string().contains("inertia.end"));
    let cfg = PsoConfig {
        velocity_clamp_frac: Some(0.0),
        ..PsoConfig::paper(0)
    };
    assert!(cfg.validate().unwrap_err().to_string().contains("velocity_clamp_frac"));
    let cfg = PsoConfig {
        stall_iterations: Some(0),
        ..PsoConfig::paper(0)
    };
    assert!(cfg.validate().unwrap_err().to_string().contains("stall_iterations"));
    assert_eq!(PsoConfig::paper(0).validate(), Ok(()));
    assert_eq!(PsoConfig::spso2011(0).validate(), Ok(()));

    let inverted = Fun {
        lower: vec![-1.0, 2.0],
        upper: vec![1.0, 1.0],
        f: rosenbrock,
    };
    let msg = minimize(&inverted, &PsoConfig::paper(0), &mut ())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("lower[1]") && msg.contains("upper[1]"), "{msg}");

    let nan = Fun {
        lower: vec![-1.0, -1.0],
        upper: vec![1.0, f64::NAN],
        f: rosenbrock,
    };
    let msg = minimize(&nan, &PsoConfig::paper(0), &mut ()).unwrap_err().to_string();
    assert!(msg.contains("upper[1]"), "{msg}");

    let mismatch = Fun {
        lower: vec![-1.0, -1.0],
        upper: vec![1.0],
        f: rosenbrock,
    };
    let msg = minimize(&mismatch, &PsoConfig::paper(0), &mut ())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("upper") && msg.contains("dim"), "{msg}");
}

#[test]
fn config_round_trips_through_serde() {
    let cfg = PsoConfig {
        inertia: Inertia::LinearDecreasing { start: 0.9, end: 0.4 },
        target_cost: Some(0.5),
        ..PsoConfig::spso2011(77)
    };
    let json = serde_json::to_string(&cfg).unwrap();
    let back: PsoConfig = serde_json::from_str(&json).unwrap();
    assert_eq!(back, cfg);
    let ln2 = std::f64::consts::LN_2;
    assert!((PsoConfig::spso2011(0).c1 - 1.193).abs() < 1e-3);
    assert_eq!(PsoConfig::spso2011(0).inertia, Inertia::Constant(1.0 / (2.0 * ln2)));
}
