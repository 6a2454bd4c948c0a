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

/// Largest h · (∂τ_f/∂q̇ at rest) / D_ii an RK4 substep of length h may take: RK4's real
/// stability limit is 2.78; 0.5 keeps the friction's fast decay accurate too.
pub const FRICTION_STEP_LIMIT: f64 = 0.5;

impl Plant {
    pub fn new(dynamics: Dynamics, limits: Limits, substeps: u32) -> Self {
        Self {
            dynamics,
            limits,
            substeps: substeps.max(1),
            end_stops: true,
        }
    }

    /// Substeps for a sample period `dt` (s): at least `substeps`, and enough that the
    /// friction's rest slope (F_v + F_c/ε) over the smallest inertia in the workspace stays
    /// within [`FRICTION_STEP_LIMIT`] per substep (so the smooth Coulomb term cannot ring).
    pub fn substeps_for(&self, dt: f64) -> u32 {
        let d = &self.dynamics;
        let k = d.friction.rest_stiffness();
        if k == Vector3::zeros() {
            return self.substeps.max(1);
        }
        // the smallest J0 + μ r² over the reach range (r² is smallest where |r| is)
        let (r_lo, r_hi) = (self.limits.position_min[2] + d.c3, self.limits.position_max[2] + d.c3);
        let r_min = if r_lo <= 0.0 && r_hi >= 0.0 {
            0.0
        } else {
            r_lo.abs().min(r_hi.abs())
        };
        let inertia = Vector3::new(d.j0 + d.mu * r_min * r_min, d.m_lift, d.m_rad);
        let rate = (0..3).map(|i| k[i] / inertia[i]).fold(0.0, f64::max);
        let needed = (dt * rate / FRICTION_STEP_LIMIT).ceil();
        if needed.is_finite() {
            self.substeps.max(needed.clamp(1.0, 1000.0) as u32)
        } else {
            self.substeps.max(1)
        }
    }

    /// Advance the state by `dt` (s) under `force` (N·m, N, N), held constant: RK4 substeps
    /// ([`Self::substeps_for`]) of q̈ = D⁻¹(τ − C q̇ − G − τ_f) written out with the constant
    /// divisions precomputed (with f' = f − τ_f(q̇): θ̈1 = (τ'1 − 2 μ r ḋ3 θ̇1) / (J0 + μ r²),
    /// d̈2 = f'2 / m_lift − g, d̈3 = (f'3 + μ r θ̇1²) / m_rad), then the end stops.
    #[inline]
    pub fn step(&self, x: &JointState, force: &Vector3<f64>, dt: f64) -> JointState {
        let d = &self.dynamics;
        let (inv_lift, inv_rad) = (1.0 / d.m_lift, 1.0 / d.m_rad);
        let friction = !d.friction.is_zero();
        let f = |q: &Vector3<f64>, qd: &Vector3<f64>| {
            let r = q[2] + d.c3;
            let mr = d.mu * r;
            let tau = if friction { force - d.friction.force(qd) } else { *force };
            Vector3::new(
                (tau[0] - 2.0 * mr * qd[2] * qd[0]) / (d.j0 + mr * r),
                tau[1] * inv_lift - d.g,
                (tau[2] + mr * qd[0] * qd[0]) * inv_rad,
            )
        };
        let n = if friction {
            self.substeps_for(dt)
        } else {
            self.substeps.max(1)
        };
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
