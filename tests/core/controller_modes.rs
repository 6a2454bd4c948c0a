//! The controller modes for a wrong model (issue 9) against closed forms and identities:
//! the regressor, the third-order error of fuzzy PID, disturbance and payload rejection,
//! anti-windup, the adaptive Lyapunov function and projection, the robust mode's ultimate
//! bound, bumpless switching, validation, gain files and determinism.

use crate::common::{paper, physical};
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rpp_control::control::regressor::{dynamics_of, idx, mass_diagonal, regressor, theta_of};
use rpp_control::control::{
    AdaptiveGains, Controller, ControllerConfig, FuzzyPdGains, FuzzyPidGains, Gains, PdGains, Reference, RobustGains,
    RobustParams, SchedulerConfig, Theta, ThetaBounds, N_THETA,
};
use rpp_control::gains::GainSet;
use rpp_control::model::{Dynamics, JointState, ModelParams};
use rpp_control::sim::{run_episode, EpisodeMetrics, Plant, Scenario, Trace};

fn fuzzy_pd() -> FuzzyPdGains {
    FuzzyPdGains {
        kp_base: Vector3::new(100.0, 100.0, 100.0),
        kp_reg: Vector3::new(100.0, 100.0, 100.0),
        kd_base: Vector3::new(20.0, 20.0, 20.0),
        kd_reg: Vector3::new(2.0, 2.0, 2.0),
    }
}

/// Hand-picked: fast PD (the integral's overshoot area is e0 K_D / K_P) and integral limits
/// of about twice the steady-state need (5 N·m, 20 N, 10 N or 5 kg of payload on d2).
fn fuzzy_pid() -> Gains {
    Gains::FuzzyPid(FuzzyPidGains {
        pd: FuzzyPdGains {
            kp_base: Vector3::repeat(600.0),
            kp_reg: Vector3::repeat(600.0),
            kd_base: Vector3::repeat(50.0),
            kd_reg: Vector3::repeat(10.0),
        },
        ki: Vector3::repeat(6000.0),
        integral_limit: Vector3::new(0.001, 0.003, 0.002),
    })
}

fn robust(d: &Dynamics) -> Gains {
    Gains::Robust(RobustGains {
        pd: fuzzy_pd(),
        robust: RobustParams {
            lambda: Vector3::new(20.0, 20.0, 20.0),
            boundary_layer: Vector3::new(0.02, 0.02, 0.02),
            margin: Vector3::new(0.5, 0.5, 0.5),
            bounds: ThetaBounds::around(d, 0.3, 6.0, Vector3::new(10.0, 30.0, 20.0)),
        },
    })
}

fn adaptive(d: &Dynamics) -> Gains {
    Gains::Adaptive(AdaptiveGains {
        lambda: Vector3::new(15.0, 15.0, 15.0),
        kd: Vector3::new(60.0, 250.0, 150.0),
        gamma: Theta::from([0.5, 0.5, 5.0, 5.0, 5.0, 100.0, 500.0, 500.0]),
        bounds: ThetaBounds::around(d, 0.5, 10.0, Vector3::new(20.0, 50.0, 30.0)),
    })
}

fn fuzzy_direct() -> Gains {
    Gains::FuzzyDirect(FuzzyPdGains {
        kp_base: Vector3::new(150.0, 1000.0, 500.0),
        kp_reg: Vector3::new(150.0, 1000.0, 500.0),
        kd_base: Vector3::new(30.0, 150.0, 80.0),
        kd_reg: Vector3::new(5.0, 10.0, 10.0),
    })
}

/// Every mode with hand-picked gains (fuzzy PD first).
fn all_modes(d: &Dynamics) -> Vec<Gains> {
    vec![
        Gains::Pd(PdGains {
            kp: Vector3::new(50.0, 30.0, 40.0),
            kd: Vector3::new(14.0, 10.0, 12.0),
        }),
        Gains::FuzzyPd(fuzzy_pd()),
        fuzzy_pid(),
        robust(d),
        adaptive(d),
        fuzzy_direct(),
    ]
}

fn config(d: &Dynamics, gains: Gains, limit: Option<Vector3<f64>>) -> ControllerConfig {
    ControllerConfig {
        model: *d,
        gains,
        scheduler: SchedulerConfig::default(),
        effort_limit: limit,
    }
}

fn episode(p: &ModelParams, gains: Gains, s: &Scenario, saturate: bool) -> EpisodeMetrics {
    let d = p.dynamics();
    let mut c = Controller::new(config(&d, gains, saturate.then(|| p.limits().effort_max))).unwrap();
    let plant = Plant::new(s.plant_dynamics(&d), p.limits(), s.substeps);
    run_episode(&mut c, &plant, s, &p.joint_names(), &mut ())
}

fn show(label: &str, m: &EpisodeMetrics) {
    let f: Vec<String> = m
        .joints
        .iter()
        .map(|j| {
            format!(
                "{}: final {:+.2e} settle {:?} os {:.1}% sat {:.3}s",
                j.name, j.final_error, j.settling_time_s, j.overshoot_pct, j.saturation_time_s
            )
        })
        .collect();
    println!("{label}: IAE {:.4} | {}", m.iae_sum_si, f.join(" | "));
}

#[test]
fn regressor_times_theta_is_d_a_plus_c_v_plus_g_plus_bias() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for preset in ["physical", "paper"] {
        let p = ModelParams::preset(preset).unwrap();
        for payload in [0.0, 5.0] {
            let d = p.dynamics().with_payload(payload);
            let mut theta = theta_of(&d);
            if preset == "paper" {
                assert_eq!(theta[idx::H], 0.0, "the paper formulation has c3 = 0");
            }
            for _ in 0..200 {
                let mut r = || -> f64 { rng.random_range(-2.0..2.0) };
                let q = Vector3::new(r(), r(), r().abs() + 0.25);
                let (qd, v, a) = (
                    Vector3::new(r(), r(), r()),
                    Vector3::new(r(), r(), r()),
                    Vector3::new(r(), r(), r()),
                );
                let b = Vector3::new(r(), r(), r());
                for i in 0..3 {
                    theta[idx::BIAS + i] = b[i];
                }
                let lhs = regressor(&q, &qd, &v, &a, d.g) * theta;
                let rhs = d.mass_matrix(&q) * a + d.coriolis_matrix(&q, &qd) * v + d.gravity(&q) + b;
                assert!(
                    (lhs - rhs).norm() < 1e-12 * (1.0 + rhs.norm()),
                    "{preset}: {lhs} vs {rhs}"
                );
                // with v = q̇ it is the inverse dynamics
                let inv = regressor(&q, &qd, &qd, &a, d.g) * theta - b;
                assert!((inv - d.inverse(&q, &qd, &a)).norm() < 1e-12 * (1.0 + inv.norm()));
                assert!((mass_diagonal(&theta, &q) - d.mass_diagonal(&q)).norm() < 1e-12);
            }
            // θ → model → θ round trip
            let back = dynamics_of(&theta_of(&d), d.g);
            assert!((back.j0 - d.j0).abs() < 1e-12 && (back.c3 - d.c3).abs() < 1e-12);
            assert_eq!((back.mu, back.m_lift, back.m_rad), (d.mu, d.m_lift, d.m_rad));
        }
        // a tool-point payload moves μ, m_lift, m_rad by +m_p and leaves J_a, h alone
        let (t0, t5) = (theta_of(&p.dynamics()), theta_of(&p.dynamics().with_payload(5.0)));
        let dt = t5 - t0;
        for k in 0..N_THETA {
            let expect = if [idx::MU, idx::M_LIFT, idx::M_RAD].contains(&k) {
                5.0
            } else {
                0.0
            };
            assert!((dt[k] - expect).abs() < 1e-12, "{preset} θ[{k}] moved by {}", dt[k]);
        }
    }
}

/// x(t) = exp(A t) x0 for z⃛ + kd z̈ + kp ż + ki z = 0, x = (z, e, ė), x0 = (0, e0, 0): e(t).
fn third_order(e0: f64, kp: f64, kd: f64, ki: f64, t: f64) -> f64 {
    let a = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -ki, -kp, -kd);
    ((a * t).exp() * Vector3::new(0.0, e0, 0.0))[1]
}

#[test]
fn fuzzy_pid_with_an_exact_model_follows_the_third_order_solution() {
    for preset in ["physical", "paper"] {
        let p = ModelParams::preset(preset).unwrap();
        let d = p.dynamics();
        let kp = Vector3::new(50.0, 30.0, 40.0);
        let kd = Vector3::new(14.0, 10.0, 12.0);
        let ki = Vector3::new(60.0, 40.0, 80.0);
        let g = Gains::FuzzyPid(FuzzyPidGains {
            pd: FuzzyPdGains {
                kp_base: kp,
                kp_reg: Vector3::zeros(),
                kd_base: kd,
                kd_reg: Vector3::zeros(),
            },
            ki,
            integral_limit: Vector3::repeat(100.0),
        });
        let mut c = Controller::new(config(&d, g, None)).unwrap();
        let mut s = Scenario::table4();
        s.dt_s = 1e-4;
        s.duration_s = 4.0;
        let mut trace = Trace::default();
        run_episode(&mut c, &Plant::new(d, p.limits(), 1), &s, &p.joint_names(), &mut trace);
        let e0 = Vector3::from(s.initial_position) - Vector3::from(s.target);
        let mut worst = 0.0f64;
        for smp in trace.samples.iter().step_by(10) {
            for i in 0..3 {
                let e = smp.state.position[i] - s.target[i];
                let dev = (e - third_order(e0[i], kp[i], kd[i], ki[i], smp.t)).abs() / e0[i].abs();
                worst = worst.max(dev);
            }
        }
        println!("{preset}: worst relative deviation from the third-order solution {worst:.2e}");
        assert!(worst < 1e-3, "{preset}: worst relative deviation {worst}");
    }
}

fn disturbance_scenario() -> Scenario {
    let mut s = Scenario::table4();
    s.name = "table4_disturbance".into();
    s.disturbance = [5.0, 20.0, 10.0];
    s.disturbance_start_s = 1.0;
    s
}

#[test]
fn constant_disturbance_pd_leaves_df_over_d_kp_integral_and_adaptive_remove_it() {
    let p = physical();
    let d = p.dynamics();
    let s = disturbance_scenario();
    let kp = Vector3::new(50.0, 30.0, 40.0);
    let pd = Gains::Pd(PdGains {
        kp,
        kd: Vector3::new(14.0, 10.0, 12.0),
    });
    let m = episode(&p, pd, &s, true);
    show("pd", &m);
    // D ë = −D K_P e − D K_D ė + ΔF  =>  e(∞) = ΔF / (D(q(∞)) K_P), q(∞) = q_d + e(∞)
    let q_end = s.target_vector() + Vector3::from_iterator(m.joints.iter().map(|j| j.final_error));
    let dm = d.mass_diagonal(&q_end);
    for i in 0..3 {
        let expect = s.disturbance[i] / (dm[i] * kp[i]);
        let got = m.joints[i].final_error;
        assert!(((got - expect) / expect).abs() < 1e-4, "joint {i}: {got} vs {expect}");
    }
    for (label, g) in [("fuzzy_pid", fuzzy_pid()), ("adaptive", adaptive(&d))] {
        let m = episode(&p, g, &s, true);
        show(label, &m);
        for j in &m.joints {
            assert!(
                j.final_error.abs() < 1e-4,
                "{label} {}: final error {}",
                j.name,
                j.final_error
            );
        }
    }
}

fn payload_scenario() -> Scenario {
    let mut s = Scenario::table4();
    s.name = "table4_payload5".into();
    s.plant_payload_kg = 5.0;
    s
}

#[test]
fn unknown_5kg_payload_targets() {
    let p = physical();
    let d = p.dynamics();
    let s = payload_scenario();
    for (label, g, tol, settle) in [
        ("fuzzy_pid", fuzzy_pid(), 1e-4, Some(1.5)),
        ("adaptive", adaptive(&d), 1e-4, Some(1.5)),
        ("robust", robust(&d), 1e-3, None),
    ] {
        let m = episode(&p, g, &s, true);
        show(label, &m);
        for j in &m.joints {
            assert!(
                j.final_error.abs() < tol,
                "{label} {}: final error {}",
                j.name,
                j.final_error
            );
            if let Some(ts) = settle {
                let t = j.settling_time_s.unwrap_or(f64::INFINITY);
                assert!(t <= ts, "{label} {}: 2 % settling {t} s", j.name);
            }
        }
    }
    // for comparison (not asserted): the static modes
    for g in [Gains::FuzzyPd(fuzzy_pd()), fuzzy_direct()] {
        show(g.mode_name(), &episode(&p, g, &s, true));
    }
}

#[test]
fn nominal_iae_of_every_new_mode_within_15_percent_of_tuned_fuzzy_pd() {
    let p = physical();
    let d = p.dynamics();
    let tuned = GainSet::from_file("launch_scripts/config/tuned_fuzzy_pd.yaml".as_ref(), "/rpp_controller").unwrap();
    let reference = episode(&p, tuned.gains, &Scenario::table4(), true);
    show("tuned fuzzy_pd", &reference);
    for g in all_modes(&d) {
        let m = episode(&p, g, &Scenario::table4(), true);
        show(g.mode_name(), &m);
        if !matches!(g, Gains::Pd(_) | Gains::FuzzyPd(_)) {
            assert!(
                m.iae_sum_si <= 1.15 * reference.iae_sum_si,
                "{}: Σ IAE {} vs tuned fuzzy PD {}",
                g.mode_name(),
                m.iae_sum_si,
                reference.iae_sum_si
            );
        }
    }
}

/// Overshoot (% of the step) of joint i in a trace.
fn overshoot(trace: &Trace, s: &Scenario, i: usize) -> f64 {
    let step = s.target[i] - s.initial_position[i];
    trace
        .samples
        .iter()
        .map(|x| (x.state.position[i] - s.target[i]) * step.signum())
        .fold(0.0, f64::max)
        / step.abs()
        * 100.0
}

#[test]
fn anti_windup_bounds_the_overshoot_of_a_saturated_step_where_plain_integration_does_not() {
    let p = physical();
    let d = p.dynamics();
    let kp = Vector3::new(50.0, 30.0, 40.0);
    let kd = Vector3::new(14.0, 10.0, 12.0);
    let ki = Vector3::new(60.0, 40.0, 80.0);
    let limit = Vector3::new(2.0, 70.0, 15.0); // every joint saturates for a while
    let mut s = Scenario::table4();
    s.duration_s = 8.0;
    s.plant_payload_kg = 1.0;
    let plant = Plant::new(s.plant_dynamics(&d), p.limits(), 1);
    let pd = FuzzyPdGains {
        kp_base: kp,
        kp_reg: Vector3::zeros(),
        kd_base: kd,
        kd_reg: Vector3::zeros(),
    };
    let lim = Vector3::new(0.05, 0.05, 0.05);
    let g = Gains::FuzzyPid(FuzzyPidGains {
        pd,
        ki,
        integral_limit: lim,
    });
    let mut c = Controller::new(config(&d, g, Some(limit))).unwrap();
    let mut aw = Trace::default();
    let m_aw = run_episode(&mut c, &plant, &s, &p.joint_names(), &mut aw);
    // the integral never leaves its limit
    for smp in &aw.samples {
        for i in 0..3 {
            assert!(smp.command.integral[i].abs() <= lim[i]);
        }
    }
    // plain integration (no conditional integration, no limit), the same law otherwise
    let mut plain = Trace::default();
    let mut x = s.initial_state();
    let mut z = Vector3::zeros();
    let target = s.target_vector();
    for k in 0..s.steps() {
        let e = x.position - target;
        let a = -kp.component_mul(&e) - kd.component_mul(&x.velocity) - ki.component_mul(&z);
        let u = d.inverse(&x.position, &x.velocity, &a);
        let (u, sat) = rpp_control::control::law::saturate(&u, &limit);
        plain.samples.push(rpp_control::sim::Sample {
            t: k as f64 * s.dt_s,
            state: x,
            measured: x,
            reference: Reference::hold(target),
            command: rpp_control::control::Command {
                effort: u,
                saturated: sat,
                ..Default::default()
            },
        });
        z += e * s.dt_s;
        x = plant.step(&x, &u, s.dt_s);
    }
    show("fuzzy_pid anti-windup, tight limits", &m_aw);
    for i in 0..3 {
        let (o_aw, o_plain) = (overshoot(&aw, &s, i), overshoot(&plain, &s, i));
        println!("joint {i}: overshoot {o_aw:.2} % with anti-windup, {o_plain:.2} % with plain integration");
        assert!(
            m_aw.joints[i].saturation_time_s > 0.05,
            "joint {i} must saturate for the test to mean something"
        );
        assert!(o_plain > 5.0, "joint {i}: plain integration winds up ({o_plain} %)");
        assert!(o_aw <= 0.5 * o_plain, "joint {i}: {o_aw} % vs {o_plain} %");
        assert!(m_aw.joints[i].final_error.abs() < 1e-4);
    }
}

/// A smooth reference q_d = c + A sin(ω t) (per joint), with its derivatives.
struct Sine {
    c: Vector3<f64>,
    a: Vector3<f64>,
    w: Vector3<f64>,
}

impl rpp_control::sim::ReferenceSource for Sine {
    fn reference(&self, t: f64) -> Reference {
        let mut r = Reference::default();
        for i in 0..3 {
            let (s, c) = (self.w[i] * t).sin_cos();
            r.position[i] = self.c[i] + self.a[i] * s;
            r.velocity[i] = self.a[i] * self.w[i] * c;
            r.acceleration[i] = -self.a[i] * self.w[i] * self.w[i] * s;
        }
        r
    }
}

#[test]
fn adaptive_lyapunov_derivative_is_minus_s_kd_s_at_random_states() {
    // V = ½ sᵀ D s + ½ θ̃ᵀ Γ⁻¹ θ̃:  V̇ = sᵀ D ṡ + ½ sᵀ Ḋ s + θ̃ᵀ Γ⁻¹ θ̂̇ = −sᵀ K_D s
    let p = physical();
    let d = p.dynamics();
    let Gains::Adaptive(g) = adaptive(&d) else {
        unreachable!()
    };
    let truth = d.with_payload(3.0);
    let theta = {
        let mut t = theta_of(&truth);
        t[idx::BIAS + 1] = -7.0; // a disturbance of +7 N on d2
        t
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..500 {
        let mut r = || -> f64 { rng.random_range(-1.0..1.0) };
        let q = Vector3::new(r(), r() + 0.5, r() * 0.4 + 0.7);
        let qd = Vector3::new(r(), r(), r());
        let qr_d = Vector3::new(r(), r(), r());
        let qr_dd = Vector3::new(r(), r(), r());
        let mut theta_hat = theta_of(&d);
        for k in 0..N_THETA {
            theta_hat[k] += 0.1 * r();
        }
        let s = qd - qr_d;
        let y = regressor(&q, &qd, &qr_d, &qr_dd, d.g);
        let u = y * theta_hat - g.kd.component_mul(&s);
        // the plant: D q̈ + C q̇ + G + b = u (true parameters)
        let dm = mass_diagonal(&theta, &q);
        let rest = regressor(&q, &qd, &qd, &Vector3::zeros(), d.g) * theta;
        let qdd = (u - rest).component_div(&dm);
        let sd = qdd - qr_dd;
        let theta_hat_dot = -g.gamma.component_mul(&(y.tr_mul(&s)));
        let ddot = 2.0 * truth.mu * truth.radius(&q) * qd[2];
        let tilde = theta_hat - theta;
        let vdot = s.dot(&dm.component_mul(&sd))
            + 0.5 * ddot * s[0] * s[0]
            + (0..N_THETA)
                .map(|k| tilde[k] * theta_hat_dot[k] / g.gamma[k])
                .sum::<f64>();
        let expect = -s.dot(&g.kd.component_mul(&s));
        assert!(
            (vdot - expect).abs() < 1e-9 * (1.0 + expect.abs()),
            "{vdot} vs {expect}"
        );
    }
}

#[test]
fn adaptive_step_is_y_theta_minus_kd_s_and_its_update_is_minus_gamma_yt_s() {
    let p = physical();
    let d = p.dynamics();
    let Gains::Adaptive(g) = adaptive(&d) else {
        unreachable!()
    };
    let mut c = Controller::new(config(&d, Gains::Adaptive(g), None)).unwrap();
    let x = JointState::new(Vector3::new(0.3, 0.4, 0.8), Vector3::new(0.2, -0.1, 0.3));
    let r = Reference {
        position: Vector3::new(0.31, 0.41, 0.79),
        velocity: Vector3::new(0.1, 0.0, 0.2),
        acceleration: Vector3::new(-0.5, 0.3, 0.1),
    };
    let dt = 1e-3;
    let theta0 = Theta::from(c.estimates().unwrap().values);
    assert_eq!(theta0, theta_of(&d), "the initial estimate is the model's");
    let cmd = c.update(&x, &r, dt);
    let e = x.position - r.position;
    let ed = x.velocity - r.velocity;
    let s = ed + g.lambda.component_mul(&e);
    let y = regressor(
        &x.position,
        &x.velocity,
        &(r.velocity - g.lambda.component_mul(&e)),
        &(r.acceleration - g.lambda.component_mul(&ed)),
        d.g,
    );
    let u = y * theta0 - g.kd.component_mul(&s);
    assert!((cmd.effort - u).norm() < 1e-12, "{} vs {u}", cmd.effort);
    assert_eq!(cmd.sliding, s);
    let theta1 = Theta::from(c.estimates().unwrap().values);
    let expect = theta0 - g.gamma.component_mul(&y.tr_mul(&s)) * dt;
    assert!((theta1 - expect).norm() < 1e-14);
    // and for the other formulation, V's identity holds with the same regressor (paper: h = 0)
    let pp = paper();
    assert_eq!(theta_of(&pp.dynamics())[idx::H], 0.0);
}

#[test]
fn adaptive_lyapunov_function_never_increases_along_the_sampled_flow() {
    let p = physical();
    let d = p.dynamics();
    let Gains::Adaptive(g) = adaptive(&d) else {
        unreachable!()
    };
    let truth = d.with_payload(3.0);
    let theta = theta_of(&truth);
    let mut c = Controller::new(config(&d, Gains::Adaptive(g), None)).unwrap();
    let plant = Plant::new(truth, p.limits(), 1);
    let src = Sine {
        c: Vector3::new(0.2, 0.5, 0.8),
        a: Vector3::new(0.3, 0.2, 0.2),
        w: Vector3::new(2.0, 3.0, 2.5),
    };
    use rpp_control::sim::ReferenceSource;
    let dt = 1e-4;
    let mut x = JointState::new(Vector3::new(0.1, 0.45, 0.75), Vector3::zeros());
    let lyapunov = |x: &JointState, r: &Reference, est: &Theta| {
        let e = x.position - r.position;
        let s = x.velocity - r.velocity + g.lambda.component_mul(&e);
        let dm = truth.mass_diagonal(&x.position);
        let tilde = est - theta;
        0.5 * s.dot(&dm.component_mul(&s)) + 0.5 * (0..N_THETA).map(|k| tilde[k] * tilde[k] / g.gamma[k]).sum::<f64>()
    };
    let mut v_prev = f64::INFINITY;
    let (mut v0, mut worst_rise, mut v_end) = (0.0, 0.0f64, 0.0);
    for k in 0..30_000 {
        let t = k as f64 * dt;
        let r = src.reference(t);
        let est = Theta::from(c.estimates().unwrap().values);
        let v = lyapunov(&x, &r, &est);
        if k == 0 {
            v0 = v;
        }
        worst_rise = worst_rise.max(v - v_prev);
        v_prev = v;
        v_end = v;
        let cmd = c.update(&x, &r, dt);
        assert!(!cmd.saturated.iter().any(|s| *s));
        x = plant.step(&x, &cmd.effort, dt);
    }
    println!("V: {v0:.4e} -> {v_end:.4e}, largest rise per step {worst_rise:.2e}");
    // sampling (zero-order hold, Euler update of θ̂) is O(dt²) per step
    assert!(worst_rise < 1e-7 * v0, "V rose by {worst_rise} (V0 = {v0})");
    assert!(v_end < 0.5 * v0);
}

#[test]
fn projection_keeps_every_estimate_inside_its_bounds() {
    let p = physical();
    let d = p.dynamics();
    let bounds = ThetaBounds::around(&d, 0.05, 0.5, Vector3::new(1.0, 1.0, 1.0));
    let g = Gains::Adaptive(AdaptiveGains {
        lambda: Vector3::new(8.0, 8.0, 8.0),
        kd: Vector3::new(40.0, 150.0, 100.0),
        gamma: Theta::repeat(500.0),
        bounds,
    });
    let mut c = Controller::new(config(&d, g, Some(p.limits().effort_max))).unwrap();
    // the truth lies far outside the box
    let mut s = payload_scenario();
    s.disturbance = [5.0, 20.0, 10.0];
    s.disturbance_start_s = 1.0;
    s.noise_position_std = [1e-3; 3];
    s.noise_velocity_std = [1e-2; 3];
    let plant = Plant::new(s.plant_dynamics(&d), p.limits(), 1);
    let mut x = s.initial_state();
    let target = Reference::hold(s.target_vector());
    let mut at_bound = [false; N_THETA];
    for k in 0..s.steps() {
        let cmd = c.update(&x, &target, s.dt_s);
        let est = c.estimates().unwrap();
        for (j, hit) in at_bound.iter_mut().enumerate() {
            assert!(
                est.values[j] >= est.lower[j] && est.values[j] <= est.upper[j],
                "step {k}: {} = {} outside [{}, {}]",
                est.names[j],
                est.values[j],
                est.lower[j],
                est.upper[j]
            );
            *hit |= est.values[j] == est.lower[j] || est.values[j] == est.upper[j];
        }
        let f = cmd.effort
            + if k as f64 * s.dt_s >= 1.0 {
                Vector3::from(s.disturbance)
            } else {
                Vector3::zeros()
            };
        x = plant.step(&x, &f, s.dt_s);
    }
    assert!(
        at_bound.iter().filter(|b| **b).count() >= 3,
        "the bounds bound: {at_bound:?}"
    );
}

#[test]
fn robust_mode_keeps_the_error_inside_its_ultimate_bound() {
    let p = physical();
    let d = p.dynamics();
    let Gains::Robust(rg) = robust(&d) else { unreachable!() };
    let bound = rg.robust.boundary_layer.component_div(&rg.robust.lambda);
    let mut worst = Vector3::<f64>::zeros();
    for (payload, scale, dist) in [
        (0.0, 1.0, [0.0; 3]),
        (5.0, 1.0, [0.0; 3]),
        (2.0, 1.1, [8.0, -25.0, 15.0]),
        (5.0, 0.9, [-8.0, 25.0, -15.0]),
        (0.0, 1.2, [9.0, 29.0, 19.0]),
    ] {
        let mut s = Scenario::table4();
        s.plant_payload_kg = payload;
        s.plant_mass_scale = scale;
        s.disturbance = dist;
        s.disturbance_start_s = 1.0;
        // the truth lies inside the declared box (bias b = −disturbance)
        let mut truth = theta_of(&s.plant_dynamics(&d));
        for i in 0..3 {
            truth[idx::BIAS + i] = -dist[i];
        }
        for k in 0..N_THETA {
            assert!(truth[k] >= rg.robust.bounds.lower[k] && truth[k] <= rg.robust.bounds.upper[k]);
        }
        let mut c = Controller::new(config(&d, Gains::Robust(rg), None)).unwrap();
        let mut trace = Trace::default();
        let m = run_episode(
            &mut c,
            &Plant::new(s.plant_dynamics(&d), p.limits(), 1),
            &s,
            &p.joint_names(),
            &mut trace,
        );
        show(&format!("robust payload {payload} scale {scale} dist {dist:?}"), &m);
        for smp in trace.samples.iter().filter(|x| x.t >= 3.0) {
            for i in 0..3 {
                let e = (smp.state.position[i] - s.target[i]).abs();
                worst[i] = worst[i].max(e / bound[i]);
                assert!(e < bound[i], "joint {i}: |e| = {e} above φ/Λ = {}", bound[i]);
                assert!(smp.command.sliding[i].abs() <= rg.robust.boundary_layer[i]);
            }
        }
    }
    println!("largest |e| / (φ/Λ) after 3 s: {worst:?}");
}

#[test]
fn fuzzy_direct_is_scheduled_pd_plus_gravity_and_leaves_the_closed_form_payload_error() {
    let p = physical();
    let d = p.dynamics();
    let Gains::FuzzyDirect(g) = fuzzy_direct() else {
        unreachable!()
    };
    let mut c = Controller::new(config(&d, fuzzy_direct(), None)).unwrap();
    let x = JointState::new(Vector3::new(0.3, 0.4, 0.8), Vector3::new(0.2, -0.1, 0.3));
    let r = Reference::hold(Vector3::new(0.2, 0.5, 1.0));
    let cmd = c.update(&x, &r, 1e-3);
    let e = x.position - r.position;
    let expect = -cmd.kp.component_mul(&e) - cmd.kd.component_mul(&x.velocity) + d.gravity(&x.position);
    assert!((cmd.effort - expect).norm() < 1e-12);
    for i in 0..3 {
        assert!((cmd.kp[i] - (g.kp_base[i] + g.kp_reg[i] * cmd.dw1[i])).abs() < 1e-12);
    }
    // at rest with an unknown payload: K̂_P(e) e = Ĝ − G = −m_p g on d2, 0 elsewhere
    let mut s = payload_scenario();
    s.duration_s = 8.0;
    let mut trace = Trace::default();
    run_episode(
        &mut c,
        &Plant::new(s.plant_dynamics(&d), p.limits(), 1),
        &s,
        &p.joint_names(),
        &mut trace,
    );
    let last = trace.samples.last().unwrap();
    let e2 = last.state.position[1] - s.target[1];
    let f = last.command.kp[1] * e2;
    println!("fuzzy_direct payload: e2 = {e2:.4e}, K̂_P e2 = {f:.4} N");
    assert!((f + 5.0 * d.g).abs() < 1e-3 * 5.0 * d.g, "{f}");
    assert!((last.state.position[0] - s.target[0]).abs() < 1e-6);
    assert!((last.state.position[2] - s.target[2]).abs() < 1e-6);
}

#[test]
fn switching_mode_or_gains_at_run_time_is_bumpless() {
    let p = physical();
    let d = p.dynamics();
    let limit = p.limits().effort_max;
    let s = payload_scenario();
    let plant = Plant::new(s.plant_dynamics(&d), p.limits(), 1);
    let r = Reference::hold(s.target_vector());
    let mut targets = all_modes(&d)[2..].to_vec();
    // a gain change inside fuzzy_pid and inside adaptive
    let Gains::FuzzyPid(mut fp) = fuzzy_pid() else {
        unreachable!()
    };
    fp.ki *= 2.0;
    fp.pd.kp_base *= 1.5;
    targets.push(Gains::FuzzyPid(fp));
    for to in targets {
        // run 0.6 s in fuzzy PD (fuzzy_pid first when the switch is a gain change inside it)
        let start = match to {
            Gains::FuzzyPid(g) if g.ki[0] == 12000.0 => fuzzy_pid(),
            _ => Gains::FuzzyPd(fuzzy_pd()),
        };
        let mut c = Controller::new(config(&d, start, Some(limit))).unwrap();
        let mut x = s.initial_state();
        let mut last = Vector3::zeros();
        for _ in 0..600 {
            last = c.update(&x, &r, s.dt_s).effort;
            x = plant.step(&x, &last, s.dt_s);
        }
        // the step-to-step change just before the switch
        let probe = c.clone().update(&x, &r, s.dt_s).effort;
        let natural = (probe - last).amax();
        assert!(c.update_config(config(&d, to, Some(limit))).is_ok());
        let after = c.update(&x, &r, s.dt_s).effort;
        let bump = (after - last).amax();
        // a cold start of the new mode at the same state
        let cold = Controller::new(config(&d, to, Some(limit)))
            .unwrap()
            .update(&x, &r, s.dt_s)
            .effort;
        let jump = (cold - last).amax();
        println!(
            "-> {}: bump {bump:.3e} (natural step {natural:.3e}), cold start would jump {jump:.3e}",
            to.mode_name()
        );
        assert!(
            bump <= natural.max(1e-9) * 3.0 + 1e-9,
            "{}: bump {bump}",
            to.mode_name()
        );
        assert!(jump > 10.0 * bump, "{}: the test needs a real jump", to.mode_name());
        // and the loop goes on to its own steady state
        for _ in 0..4400 {
            let u = c.update(&x, &r, s.dt_s).effort;
            x = plant.step(&x, &u, s.dt_s);
        }
        assert!((x.position - s.target_vector()).amax() < 0.05, "{}", to.mode_name());
    }
}

#[test]
fn every_mode_is_deterministic_bit_for_bit() {
    let p = physical();
    let d = p.dynamics();
    let mut s = payload_scenario();
    s.disturbance = [5.0, 20.0, 10.0];
    s.disturbance_start_s = 1.0;
    s.noise_position_std = [1e-4; 3];
    s.noise_velocity_std = [1e-3; 3];
    s.noise_seed = 11;
    let plant = Plant::new(s.plant_dynamics(&d), p.limits(), 1);
    for g in all_modes(&d) {
        let mut c = Controller::new(config(&d, g, Some(p.limits().effort_max))).unwrap();
        let (mut a, mut b, mut fresh) = (Trace::default(), Trace::default(), Trace::default());
        let ma = run_episode(&mut c, &plant, &s, &p.joint_names(), &mut a);
        // the same controller again (reset at the episode start), and a new one
        let mb = run_episode(&mut c, &plant, &s, &p.joint_names(), &mut b);
        let mut c2 = Controller::new(config(&d, g, Some(p.limits().effort_max))).unwrap();
        run_episode(&mut c2, &plant, &s, &p.joint_names(), &mut fresh);
        assert_eq!(ma, mb, "{}", g.mode_name());
        assert!(
            a.samples == b.samples && a.samples == fresh.samples,
            "{}",
            g.mode_name()
        );
        assert!(!ma.diverged, "{}", g.mode_name());
    }
}

#[test]
fn bad_values_are_refused_with_the_parameter_and_the_reason() {
    let p = physical();
    let d = p.dynamics();
    let refuse = |g: Gains, what: &[&str]| {
        let e = Controller::new(config(&d, g, None)).unwrap_err().to_string();
        for w in what {
            assert!(e.contains(w), "`{e}` should name `{w}`");
        }
    };
    let Gains::FuzzyPid(mut fp) = fuzzy_pid() else {
        unreachable!()
    };
    fp.ki[1] = -2.0;
    refuse(Gains::FuzzyPid(fp), &["fuzzy_pid.ki[1]", "negative"]);
    fp.ki[1] = 1.0;
    fp.integral_limit[2] = f64::NAN;
    refuse(Gains::FuzzyPid(fp), &["fuzzy_pid.integral_limit[2]", "not finite"]);
    let Gains::Robust(mut rg) = robust(&d) else {
        unreachable!()
    };
    rg.robust.boundary_layer[0] = 0.0;
    refuse(Gains::Robust(rg), &["robust.boundary_layer[0]", "> 0"]);
    let Gains::Robust(mut rg) = robust(&d) else {
        unreachable!()
    };
    rg.robust.bounds.upper[idx::MU] = 1.5;
    refuse(Gains::Robust(rg), &["robust.theta_max[2]", "mu_kg", "model"]);
    let Gains::Adaptive(mut ag) = adaptive(&d) else {
        unreachable!()
    };
    ag.bounds.lower[idx::M_LIFT] = -1.0;
    refuse(Gains::Adaptive(ag), &["adaptive.theta_min[3]", "m_lift_kg", "negative"]);
    let Gains::Adaptive(mut ag) = adaptive(&d) else {
        unreachable!()
    };
    ag.gamma[2] = f64::NAN;
    refuse(Gains::Adaptive(ag), &["adaptive.gamma[2]", "mu_kg"]);
    let Gains::Adaptive(mut ag) = adaptive(&d) else {
        unreachable!()
    };
    ag.kd[0] = 0.0;
    refuse(Gains::Adaptive(ag), &["adaptive.kd[0]", "> 0"]);
    let Gains::Adaptive(mut ag) = adaptive(&d) else {
        unreachable!()
    };
    ag.bounds.lower[idx::BIAS] = 3.0;
    ag.bounds.upper[idx::BIAS] = 2.0;
    refuse(Gains::Adaptive(ag), &["adaptive.theta_min[5]", "above theta_max"]);
    let Gains::FuzzyDirect(mut fd) = fuzzy_direct() else {
        unreachable!()
    };
    fd.kd_reg[1] = -1.0;
    refuse(Gains::FuzzyDirect(fd), &["fuzzy_direct.kd_reg[1]"]);
    // a refused change leaves the running configuration alone
    let mut c = Controller::new(config(&d, adaptive(&d), None)).unwrap();
    assert!(c.set_gains(Gains::Adaptive(ag)).is_err());
    assert_eq!(c.config().gains, adaptive(&d));
}

#[test]
fn gain_files_round_trip_every_mode_and_name_bad_parameters() {
    let d = physical().dynamics();
    for g in all_modes(&d) {
        let set = GainSet {
            gains: g,
            scheduler: SchedulerConfig::default(),
            provenance: Default::default(),
        };
        let text = set.to_yaml("rpp_controller", "round trip");
        let back = GainSet::from_yaml_str(&text, "mem.yaml", "/rpp_controller").unwrap();
        assert_eq!(back, set, "{}\n{text}", g.mode_name());
    }
    let file = |body: &str| format!("rpp_controller:\n  ros__parameters:\n{body}");
    let fz = "    fuzzy_pd: {kp_base: [1.0, 1.0, 1.0], kp_reg: [1.0, 1.0, 1.0], kd_base: [1.0, 1.0, 1.0], kd_reg: [1.0, 1.0, 1.0]}\n";
    let err = |body: String| {
        GainSet::from_yaml_str(&body, "g.yaml", "/rpp_controller")
            .unwrap_err()
            .to_string()
    };
    let e = err(file(&format!(
        "    mode: fuzzy_pid\n{fz}    fuzzy_pid: {{ki: [1.0, -2.0, 3.0], integral_limit: [1.0, 1.0, 1.0]}}\n"
    )));
    assert!(
        e.contains("g.yaml") && e.contains("`fuzzy_pid.ki`") && e.contains("negative"),
        "{e}"
    );
    let e = err(file(&format!("    mode: fuzzy_pid\n{fz}")));
    assert!(e.contains("`fuzzy_pid.ki`") && e.contains("missing"), "{e}");
    let e = err(file(
        "    mode: adaptive\n    adaptive: {lambda: [1.0, 1.0, 1.0], kd: [1.0, 1.0, 1.0], gamma: [1.0, 1.0, 1.0]}\n",
    ));
    assert!(e.contains("`adaptive.gamma`") && e.contains("needs 8 values"), "{e}");
    let e = err(file("    mode: sliding\n"));
    assert!(
        e.contains("unknown mode `sliding`") && e.contains("fuzzy_direct"),
        "{e}"
    );
}
