//! Kinematics and dynamics checks against closed forms and conservation laws.

use crate::common::{paper, physical};
use nalgebra::{Matrix3, Matrix4, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rpp_control::model::integrator::{integrate, JointState};
use rpp_control::model::kinematics::{dh_rows, dh_transform, forward, inverse, jacobian, position, rotation, IkError};
use rpp_control::model::{Dynamics, ModelParams};

fn random_q(rng: &mut ChaCha8Rng, p: &ModelParams) -> Vector3<f64> {
    let l = p.limits();
    Vector3::from_fn(|i, _| rng.random_range(l.position_min[i]..l.position_max[i]))
}

fn presets() -> Vec<ModelParams> {
    vec![physical(), paper()]
}

#[test]
fn fk_equals_product_of_dh_matrices_and_rotation_is_proper() {
    let p = physical();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..200 {
        let q = random_q(&mut rng, &p);
        let mut t = Matrix4::identity();
        for (th, d, a, al) in dh_rows(p.base_height_m, &q) {
            t *= dh_transform(th, d, a, al);
        }
        let fk = forward(p.base_height_m, &q);
        assert!((t - fk).abs().max() < 1e-12, "DH product {t} != closed form {fk}");
        let r: Matrix3<f64> = fk.fixed_view::<3, 3>(0, 0).into();
        assert!((r * r.transpose() - Matrix3::identity()).abs().max() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        assert!((r - rotation(&q)).abs().max() < 1e-15);
        let pos: Vector3<f64> = fk.fixed_view::<3, 1>(0, 3).into();
        assert!((pos - position(p.base_height_m, &q)).norm() < 1e-12);
        // eq. (3)'s position column, read directly
        let expect = Vector3::new(-q[2] * q[0].sin(), q[2] * q[0].cos(), p.base_height_m + q[1]);
        assert!((pos - expect).norm() < 1e-12);
    }
}

#[test]
fn paper_eq3_rotation_as_printed_is_not_orthonormal() {
    // Row 1, column 3 printed as +sin(theta1): R R^T != I, which is why the project uses -sin.
    let th: f64 = 0.7;
    let printed = Matrix3::new(th.cos(), 0.0, th.sin(), th.sin(), 0.0, th.cos(), 0.0, -1.0, 0.0);
    assert!((printed * printed.transpose() - Matrix3::identity()).abs().max() > 0.5);
}

#[test]
fn ik_inverts_fk_inside_limits_and_refuses_outside() {
    let p = physical();
    let lim = p.limits();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..500 {
        let mut q = random_q(&mut rng, &p);
        q[0] = q[0].clamp(-3.1, 3.1);
        let x = position(p.base_height_m, &q);
        let back = inverse(p.base_height_m, &x, &lim).unwrap();
        assert!((back - q).norm() < 1e-10, "{q} -> {x} -> {back}");
    }
    // too far: d3 = 2 m > 1.2 m
    let e = inverse(p.base_height_m, &Vector3::new(0.0, 2.0, 0.6), &lim).unwrap_err();
    assert!(matches!(e, IkError::OutsideLimits { joint: 2, .. }), "{e}");
    // too low: d2 = -0.5
    let e = inverse(p.base_height_m, &Vector3::new(0.0, 0.8, 0.0), &lim).unwrap_err();
    assert!(matches!(e, IkError::OutsideLimits { joint: 1, .. }), "{e}");
    assert!(matches!(
        inverse(p.base_height_m, &Vector3::new(f64::NAN, 1.0, 0.5), &lim),
        Err(IkError::NotFinite(..))
    ));
}

#[test]
fn jacobian_equals_finite_difference_of_fk() {
    let p = physical();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let h = 1e-6;
    for _ in 0..100 {
        let q = random_q(&mut rng, &p);
        let j = jacobian(&q);
        for k in 0..3 {
            let mut dq = Vector3::zeros();
            dq[k] = h;
            let tp = forward(p.base_height_m, &(q + dq));
            let tm = forward(p.base_height_m, &(q - dq));
            // linear part: central difference of the position
            let dp = (tp.fixed_view::<3, 1>(0, 3) - tm.fixed_view::<3, 1>(0, 3)) / (2.0 * h);
            for r in 0..3 {
                assert!((j[(r, k)] - dp[r]).abs() < 1e-7, "J[{r},{k}]");
            }
            // angular part: skew(omega) = dR/dq R^T
            let rp: Matrix3<f64> = tp.fixed_view::<3, 3>(0, 0).into();
            let rm: Matrix3<f64> = tm.fixed_view::<3, 3>(0, 0).into();
            let r0 = rotation(&q);
            let w = (rp - rm) / (2.0 * h) * r0.transpose();
            let omega = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
            for r in 0..3 {
                assert!((j[(3 + r, k)] - omega[r]).abs() < 1e-7, "J[{},{k}]", 3 + r);
            }
        }
    }
}

#[test]
fn d_dot_minus_2c_is_skew_symmetric_and_d_positive_definite() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for p in presets() {
        let dynm = p.dynamics();
        for _ in 0..200 {
            let q = random_q(&mut rng, &p);
            let qd = Vector3::from_fn(|_, _| rng.random_range(-2.0..2.0));
            let n = dynm.mass_matrix_derivative(&q, &qd) - 2.0 * dynm.coriolis_matrix(&q, &qd);
            assert!((n + n.transpose()).abs().max() < 1e-12, "{}: N not skew: {n}", p.name);
            // C(q, qd) qd equals the vector form
            assert!((dynm.coriolis_matrix(&q, &qd) * qd - dynm.coriolis_vector(&q, &qd)).norm() < 1e-12);
            // Ddot equals the finite-difference time derivative of D along qd
            let h = 1e-6;
            let fd = (dynm.mass_matrix(&(q + qd * h)) - dynm.mass_matrix(&(q - qd * h))) / (2.0 * h);
            assert!((fd - dynm.mass_matrix_derivative(&q, &qd)).abs().max() < 1e-6);
            let eig = dynm.mass_matrix(&q).symmetric_eigenvalues();
            assert!(eig.iter().all(|e| *e > 0.0));
        }
    }
}

#[test]
fn coriolis_matches_christoffel_symbols_of_d() {
    // c_kj = sum_i 1/2 (dD_kj/dq_i + dD_ki/dq_j - dD_ij/dq_k) qd_i, by finite differences.
    let p = physical();
    let dynm = p.dynamics();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let h = 1e-6;
    for _ in 0..50 {
        let q = random_q(&mut rng, &p);
        let qd = Vector3::from_fn(|_, _| rng.random_range(-2.0..2.0));
        let dd = |i: usize| {
            let mut e = Vector3::zeros();
            e[i] = h;
            (dynm.mass_matrix(&(q + e)) - dynm.mass_matrix(&(q - e))) / (2.0 * h)
        };
        let d: Vec<Matrix3<f64>> = (0..3).map(dd).collect();
        let mut c = Matrix3::zeros();
        for k in 0..3 {
            for j in 0..3 {
                for i in 0..3 {
                    c[(k, j)] += 0.5 * (d[i][(k, j)] + d[j][(k, i)] - d[k][(i, j)]) * qd[i];
                }
            }
        }
        assert!(
            (c - dynm.coriolis_matrix(&q, &qd)).abs().max() < 1e-6,
            "{c} vs {}",
            dynm.coriolis_matrix(&q, &qd)
        );
    }
}

#[test]
fn inverse_after_forward_dynamics_is_identity() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for p in presets() {
        let dynm = p.dynamics();
        for _ in 0..200 {
            let q = random_q(&mut rng, &p);
            let qd = Vector3::from_fn(|_, _| rng.random_range(-2.0..2.0));
            let tau = Vector3::from_fn(|_, _| rng.random_range(-100.0..100.0));
            let qdd = dynm.forward(&q, &qd, &tau);
            assert!((dynm.inverse(&q, &qd, &qdd) - tau).norm() < 1e-9);
            let qdd2 = Vector3::from_fn(|_, _| rng.random_range(-5.0..5.0));
            assert!((dynm.forward(&q, &qd, &dynm.inverse(&q, &qd, &qdd2)) - qdd2).norm() < 1e-9);
        }
    }
}

#[test]
fn paper_preset_reproduces_eqs_7_to_9_term_by_term() {
    let p = paper();
    let d = p.dynamics();
    let (m1, m2, m3) = (p.links[0].mass_kg, p.links[1].mass_kg, p.links[2].mass_kg);
    let pp = p.paper.clone().unwrap();
    let (iyy, izz, g) = (pp.iyy_kg_m2, pp.izz_kg_m2, p.gravity_m_s2);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..100 {
        let q = random_q(&mut rng, &p);
        let qd = Vector3::from_fn(|_, _| rng.random_range(-2.0..2.0));
        let qdd = Vector3::from_fn(|_, _| rng.random_range(-5.0..5.0));
        let (d3, th1d, d3d) = (q[2], qd[0], qd[2]);
        let m = m1 + m2 + m3;
        // eq. (7): (d3^2 (m1+m2+m3) + Iyy + 2 Izz) th1'' + 2 d3 (m1+m2+m3) th1' d3' + G1 = tau1, G1 = 0
        let tau1 = (d3 * d3 * m + iyy + 2.0 * izz) * qdd[0] + 2.0 * (d3 * m) * th1d * d3d;
        // eq. (8): (m2+m3) d2'' + G2 = f2, G2 = (m2+m3) g
        let f2 = (m2 + m3) * qdd[1] + (m2 + m3) * g;
        // eq. (9): m3 d3'' - d3 (m1+m2+m3) th1'^2 + G3 = f3, G3 = 0
        let f3 = m3 * qdd[2] - d3 * m * th1d * th1d;
        let tau = d.inverse(&q, &qd, &qdd);
        assert!((tau[0] - tau1).abs() < 1e-10 && (tau[1] - f2).abs() < 1e-10 && (tau[2] - f3).abs() < 1e-10);
        // and each term separately
        assert!((d.mass_matrix(&q)[(0, 0)] - (d3 * d3 * m + iyy + 2.0 * izz)).abs() < 1e-12);
        assert!((d.coriolis_vector(&q, &qd)[0] - 2.0 * d3 * m * th1d * d3d).abs() < 1e-12);
        assert!((d.coriolis_vector(&q, &qd)[2] + d3 * m * th1d * th1d).abs() < 1e-12);
        assert!((d.gravity(&q) - Vector3::new(0.0, (m2 + m3) * g, 0.0)).norm() < 1e-12);
    }
}

#[test]
fn physical_preset_lumps_links_as_the_lagrangian_says() {
    let p = physical();
    let d = p.dynamics();
    let izz: f64 = p.links.iter().map(|l| l.inertia_kg_m2[2]).sum();
    assert_eq!(d.j0, izz);
    assert_eq!(d.mu, p.links[2].mass_kg);
    assert_eq!(d.m_lift, p.links[1].mass_kg + p.links[2].mass_kg);
    assert_eq!(d.m_rad, p.links[2].mass_kg);
    assert_eq!(d.c3, p.links[2].com_m[1]);
}

fn energy(d: &Dynamics, x: &JointState) -> f64 {
    d.kinetic_energy(&x.position, &x.velocity) + d.potential_energy(&x.position)
}

#[test]
fn energy_is_conserved_with_zero_force_and_gravity_compensated() {
    // tau = G(q) is not zero, so use tau = 0 with g = 0 ... and also tau = 0 with gravity:
    // then E = K + U is still conserved (U = m_lift g d2 accounts for gravity).
    for p in presets() {
        let d = p.dynamics();
        let mut x = JointState::new(Vector3::new(0.3, 0.5, 0.6), Vector3::new(1.5, 0.2, 0.3));
        let e0 = energy(&d, &x);
        let mut max_rel = 0.0f64;
        for _ in 0..2000 {
            x = integrate(&d, &x, &Vector3::zeros(), 1e-3, 1);
            max_rel = max_rel.max(((energy(&d, &x) - e0) / e0).abs());
        }
        assert!(max_rel < 1e-8, "{}: relative energy drift {max_rel}", p.name);
        // the motion was not trivial
        assert!((x.position - Vector3::new(0.3, 0.5, 0.6)).norm() > 0.5);
    }
}

#[test]
fn power_balance_de_dt_equals_qdot_tau() {
    let p = physical();
    let d = p.dynamics();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let h = 1e-4;
    for _ in 0..50 {
        let x = JointState::new(
            random_q(&mut rng, &p),
            Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0)),
        );
        let tau = Vector3::from_fn(|_, _| rng.random_range(-50.0..50.0));
        // integrate the power over [0, h] with RK4 substeps and compare with the energy change
        let x1 = integrate(&d, &x, &tau, h, 4);
        let de = energy(&d, &x1) - energy(&d, &x);
        let avg_v = (x.velocity + x1.velocity) * 0.5; // trapezoid of qdot^T tau (tau constant)
        let work = avg_v.dot(&tau) * h;
        assert!(
            (de - work).abs() < 1e-8 * (1.0 + work.abs()) + 1e-9,
            "dE = {de}, work = {work}"
        );
    }
}

fn issue_friction() -> rpp_control::model::Friction {
    rpp_control::model::Friction {
        viscous: [0.5, 20.0, 10.0],
        coulomb: [0.3, 8.0, 4.0],
        ..rpp_control::model::Friction::NONE
    }
}

#[test]
fn the_plant_with_friction_integrates_the_models_forward_dynamics() {
    // the plant's written-out step against RK4 of Dynamics::forward (friction inside both),
    // with the substeps the plant chooses for the friction's rest slope
    use rpp_control::sim::Plant;
    let p = physical();
    let d = p.dynamics().with_payload(5.0).with_friction(issue_friction());
    let mut plant = Plant::new(d, p.limits(), 1);
    plant.end_stops = false;
    let n = plant.substeps_for(1e-3);
    assert!(n >= 1);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..100 {
        let x = JointState::new(
            random_q(&mut rng, &p),
            Vector3::from_fn(|_, _| rng.random_range(-0.5..0.5)),
        );
        let tau = Vector3::from_fn(|_, _| rng.random_range(-20.0..20.0)) + d.gravity(&x.position);
        let a = plant.step(&x, &tau, 1e-3);
        let b = integrate(&d, &x, &tau, 1e-3, n);
        assert!((a.position - b.position).amax() < 1e-12 && (a.velocity - b.velocity).amax() < 1e-10);
    }
    // a stiff Coulomb term (ε = 1e-4 m/s on d3 with 2 kg) gets more substeps, so one
    // substep's h · (F_c/ε)/m stays ≤ 0.5
    let stiff = p.dynamics().with_friction(rpp_control::model::Friction {
        epsilon: [1e-4; 3],
        ..issue_friction()
    });
    let sp = Plant::new(stiff, p.limits(), 1);
    let n = sp.substeps_for(1e-3);
    assert!(
        1e-3 / n as f64 * (4.0 / 1e-4) / stiff.m_rad <= 0.5 + 1e-12,
        "{n} substeps"
    );
}

#[test]
fn at_rest_under_a_force_below_coulomb_the_plant_creeps_without_chattering() {
    // d3 at rest, horizontal, pushed with 2 N < F_c = 4 N: the velocity rises monotonically to
    // the creep speed v* of F_v v* + F_c tanh(v*/ε) = 2 N and never changes sign
    use rpp_control::sim::Plant;
    let p = physical();
    let f = issue_friction();
    let d = p.dynamics().with_friction(f);
    let mut plant = Plant::new(d, p.limits(), 1);
    plant.end_stops = false;
    let mut x = JointState::new(Vector3::new(0.0, 0.5, 0.6), Vector3::zeros());
    let tau = Vector3::new(0.0, d.m_lift * d.g, 2.0);
    // v* by bisection on the friction law (independent of the integrator)
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..200 {
        let v = 0.5 * (lo + hi);
        if f.viscous[2] * v + f.coulomb[2] * (v / f.epsilon[2]).tanh() > 2.0 {
            hi = v;
        } else {
            lo = v;
        }
    }
    let v_star = 0.5 * (lo + hi);
    let mut prev = 0.0;
    for _ in 0..2000 {
        x = plant.step(&x, &tau, 1e-3);
        let v = x.velocity[2];
        assert!(
            v >= prev - 1e-15 && v <= v_star * (1.0 + 1e-9),
            "v {v} after {prev} (v* {v_star})"
        );
        prev = v;
    }
    assert!((prev - v_star).abs() < 1e-6 * v_star, "{prev} vs {v_star}");
    assert!(v_star < 0.01 * f.epsilon[2] * 100.0, "creep {v_star} m/s");
}

#[test]
fn a_model_file_with_identified_and_friction_blocks_loads_and_refuses_bad_values() {
    let base = std::fs::read_to_string("launch_scripts/config/model_physical.yaml").unwrap();
    let good = format!(
        "{base}\nidentified:\n  j0_kg_m2: 0.15\n  mu_kg: 7.0\n  c3_m: -0.06\n  m_lift_kg: 10.0\n  m_rad_kg: 7.0\n\
         friction:\n  viscous: [0.5, 20.0, 10.0]\n  coulomb: [0.3, 8.0, 4.0]\n"
    );
    let m = ModelParams::from_yaml_str(&good, "test").unwrap();
    let d = m.dynamics();
    assert_eq!((d.j0, d.mu, d.c3, d.m_lift, d.m_rad), (0.15, 7.0, -0.06, 10.0, 7.0));
    assert_eq!(d.friction, issue_friction());
    // the links still give the formulation's coefficients where asked
    assert_eq!(m.link_dynamics().m_lift, physical().dynamics().m_lift);
    for (from, to, field) in [
        ("m_lift_kg: 10.0", "m_lift_kg: 0.0", "identified.m_lift_kg"),
        ("j0_kg_m2: 0.15", "j0_kg_m2: -0.1", "identified.j0_kg_m2"),
        (
            "coulomb: [0.3, 8.0, 4.0]",
            "coulomb: [0.3, -8.0, 4.0]",
            "friction.coulomb[1]",
        ),
        (
            "viscous: [0.5, 20.0, 10.0]",
            "viscous: [0.5, 20.0, 10.0]\n  epsilon: [0.01, 0.0, 0.01]",
            "friction.epsilon[1]",
        ),
    ] {
        let bad = good.replace(from, to);
        let e = ModelParams::from_yaml_str(&bad, "test").unwrap_err().to_string();
        assert!(e.contains(field), "{field}: {e}");
    }
}
