//! The simulated plant: the arm's dynamics integrated with fixed-step RK4, force held
//! over each sample (zero-order hold), and end stops at the joint limits.

use nalgebra::Vector3;

use crate::model::integrator::integrate;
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
        Self { dynamics, limits, substeps: substeps.max(1), end_stops: true }
    }

    /// Advance the state by `dt` (s) under `force` (N·m, N, N), held constant.
    #[inline]
    pub fn step(&self, x: &JointState, force: &Vector3<f64>, dt: f64) -> JointState {
        let mut next = integrate(&self.dynamics, x, force, dt, self.substeps);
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
