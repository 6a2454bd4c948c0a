//! Fixed-step classical Runge–Kutta (RK4) for the arm's state x = (q, q̇) under a force
//! held constant over the step (zero-order hold, as a sampled-data controller applies it).

use nalgebra::Vector3;

use super::params::Dynamics;

/// Joint-space state: positions (rad, m, m) and velocities (rad/s, m/s, m/s).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct JointState {
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
}

impl JointState {
    pub fn new(position: Vector3<f64>, velocity: Vector3<f64>) -> Self {
        Self { position, velocity }
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position.iter().chain(self.velocity.iter()).all(|v| v.is_finite())
    }
}

/// One RK4 step of length `h` (s) of q̈ = f(q, q̇) (force held constant inside `f`).
#[inline(always)]
pub fn rk4_step_with<F: Fn(&Vector3<f64>, &Vector3<f64>) -> Vector3<f64>>(f: F, x: &JointState, h: f64) -> JointState {
    let (q, v) = (x.position, x.velocity);
    let a1 = f(&q, &v);
    let (q2, v2) = (q + v * (0.5 * h), v + a1 * (0.5 * h));
    let a2 = f(&q2, &v2);
    let (q3, v3) = (q + v2 * (0.5 * h), v + a2 * (0.5 * h));
    let a3 = f(&q3, &v3);
    let (q4, v4) = (q + v3 * h, v + a3 * h);
    let a4 = f(&q4, &v4);
    let h6 = h / 6.0;
    JointState {
        position: q + (v + v2 * 2.0 + v3 * 2.0 + v4) * h6,
        velocity: v + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * h6,
    }
}

/// One RK4 step of length `h` (s) with generalised force `tau` held constant.
#[inline]
pub fn rk4_step(dynamics: &Dynamics, x: &JointState, tau: &Vector3<f64>, h: f64) -> JointState {
    rk4_step_with(|q, qd| dynamics.forward(q, qd, tau), x, h)
}

/// Advance `dt` (s) in `substeps` equal RK4 steps (substeps ≥ 1).
#[inline]
pub fn integrate(dynamics: &Dynamics, x: &JointState, tau: &Vector3<f64>, dt: f64, substeps: u32) -> JointState {
    let n = substeps.max(1);
    let h = dt / n as f64;
    let mut s = *x;
    for _ in 0..n {
        s = rk4_step(dynamics, &s, tau, h);
    }
    s
}
