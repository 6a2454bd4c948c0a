//! The simulated plant: the arm's dynamics integrated with fixed-step RK4, force held
//! over each sample (zero-order hold), and end stops at the joint limits.

use nalgebra::Vector3;

use crate::model::integrator::rk4_step_with;
use crate::model::{Dynamics, JointState, Limits};

/// The plant the controller acts on (in the offline episode and in the sim node).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plant {
    /// The *true* dynamics (may differ from the controller's model).
    pub dynamics: Dynamics,
    pub limits: Limits,
    /// RK4 substeps per sample period (≥ 1).
    pub substeps: u32,
    /// Joint limits act as inelastic end stops (position clamped, velocity into the stop
    /// zeroed) instead of being passed through.
    pub end_stops: bool,
}

impl Plant {
    pub fn new(dynamics: Dynamics, limits: Limits, substeps: u32) -> Self {
        Self {
            dynamics,
            limits,
            substeps: substeps.max(1),
            end_stops: true,
        }
    }

    /// Advance the state by `dt` (s) under `force` (N·m, N, N), held constant: `substeps`
    /// RK4 steps of q̈ = D⁻¹(τ − C q̇ − G) written out with the constant divisions
    /// precomputed (θ̈1 = (τ1 − 2 μ r ḋ3 θ̇1) / (J0 + μ r²), d̈2 = f2 / m_lift − g,
    /// d̈3 = (f3 + μ r θ̇1²) / m_rad), then the end stops.
    #[inline]
    pub fn step(&self, x: &JointState, force: &Vector3<f64>, dt: f64) -> JointState {
        let d = &self.dynamics;
        let (inv_lift, inv_rad) = (1.0 / d.m_lift, 1.0 / d.m_rad);
        let a_lift = force[1] * inv_lift - d.g;
        let f = |q: &Vector3<f64>, qd: &Vector3<f64>| {
            let r = q[2] + d.c3;
            let mr = d.mu * r;
            Vector3::new(
                (force[0] - 2.0 * mr * qd[2] * qd[0]) / (d.j0 + mr * r),
                a_lift,
                (force[2] + mr * qd[0] * qd[0]) * inv_rad,
            )
        };
        let n = self.substeps.max(1);
        let h = dt / n as f64;
        let mut next = *x;
        for _ in 0..n {
            next = rk4_step_with(f, &next, h);
        }
        if self.end_stops {
            for i in 0..3 {
                if next.position[i] < self.limits.position_min[i] {
                    next.position[i] = self.limits.position_min[i];
                    next.velocity[i] = next.velocity[i].max(0.0);
                } else if next.position[i] > self.limits.position_max[i] {
                    next.position[i] = self.limits.position_max[i];
                    next.velocity[i] = next.velocity[i].min(0.0);
                }
            }
        }
        next
    }

    /// Whether `x` rests against an end stop on any joint.
    pub fn at_end_stop(&self, x: &JointState) -> [bool; 3] {
        let mut s = [false; 3];
        for (i, flag) in s.iter_mut().enumerate() {
            *flag = x.position[i] <= self.limits.position_min[i] || x.position[i] >= self.limits.position_max[i];
        }
        s
    }
}
