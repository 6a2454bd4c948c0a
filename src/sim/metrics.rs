//! Closed-loop performance metrics, accumulated online (no allocation per sample).
//!
//! * IAE_i = ∫₀^T |e_i(t)| dt (paper eq. 20 split per joint as in Table 5), trapezoid rule
//!   over the samples; θ1's also in degrees·seconds (Table 5's unit, it seems).
//! * settling time: the first time after which |e_i| stays within 2 % of the step size
//!   |q_d,i − q_i(0)| (None if not settled by T).
//! * overshoot: the largest excursion past the setpoint, in % of the step size.
//! * peak and RMS effort, time spent saturated, final error.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Metrics of one joint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointMetrics {
    pub name: String,
    /// ∫|e| dt in SI (rad·s or m·s).
    pub iae: f64,
    pub settling_time_s: Option<f64>,
    pub overshoot_pct: f64,
    pub peak_effort: f64,
    pub rms_effort: f64,
    pub saturation_time_s: f64,
    pub final_error: f64,
}

/// Metrics of one episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    pub joints: Vec<JointMetrics>,
    /// θ1's IAE in degrees·s (Table 5's 43.89 appears to be in this unit).
    pub iae_theta1_deg_s: f64,
    /// Σ_i IAE_i in SI units (the paper's eq. 20, mixed units).
    pub iae_sum_si: f64,
    pub duration_s: f64,
    pub samples: usize,
    /// The state became non-finite (the episode stopped early).
    pub diverged: bool,
}

/// Online accumulator of [`EpisodeMetrics`].
#[derive(Clone, Copy, Debug)]
pub struct MetricsAccumulator {
    dt: f64,
    step_size: Vector3<f64>,
    direction: Vector3<f64>,
    iae: Vector3<f64>,
    last_abs_e: Vector3<f64>,
    last_outside_t: [Option<f64>; 3],
    max_overshoot: Vector3<f64>,
    peak_u: Vector3<f64>,
    sum_u2: Vector3<f64>,
    sat_samples: [usize; 3],
    samples: usize,
    last_t: f64,
    final_error: Vector3<f64>,
    diverged: bool,
}

impl MetricsAccumulator {
    /// `initial` and `target` define the step size and direction of each joint.
    pub fn new(dt: f64, initial: &Vector3<f64>, target: &Vector3<f64>) -> Self {
        let step = target - initial;
        Self {
            dt,
            step_size: step.abs(),
            direction: step.map(|s| if s >= 0.0 { 1.0 } else { -1.0 }),
            iae: Vector3::zeros(),
            last_abs_e: Vector3::zeros(),
            last_outside_t: [None; 3],
            max_overshoot: Vector3::zeros(),
            peak_u: Vector3::zeros(),
            sum_u2: Vector3::zeros(),
            sat_samples: [0; 3],
            samples: 0,
            last_t: 0.0,
            final_error: Vector3::zeros(),
            diverged: false,
        }
    }

    /// Add the sample at time `t`: error e = q − q_d and the effort applied over the next
    /// period (`None` for the final sample, which has no effort).
    #[inline]
    pub fn add(&mut self, t: f64, e: &Vector3<f64>, effort: Option<(&Vector3<f64>, &[bool; 3])>) {
        if !e.iter().all(|v| v.is_finite()) {
            self.diverged = true;
            return;
        }
        let abs_e = e.abs();
        if self.samples > 0 {
            self.iae += (abs_e + self.last_abs_e) * (0.5 * self.dt);
        }
        for i in 0..3 {
            let band = 0.02 * self.step_size[i];
            if abs_e[i] > band {
                self.last_outside_t[i] = Some(t);
            }
            // e = q − q_d; past the setpoint in the direction of motion means direction·e > 0
            let over = self.direction[i] * e[i];
            if over > self.max_overshoot[i] {
                self.max_overshoot[i] = over;
            }
        }
        if let Some((u, sat)) = effort {
            for i in 0..3 {
                self.peak_u[i] = self.peak_u[i].max(u[i].abs());
                self.sum_u2[i] += u[i] * u[i];
                if sat[i] {
                    self.sat_samples[i] += 1;
                }
            }
        }
        self.last_abs_e = abs_e;
        self.final_error = *e;
        self.last_t = t;
        self.samples += 1;
    }

    /// Mark the episode as diverged.
    pub fn mark_diverged(&mut self) {
        self.diverged = true;
    }

    /// Finish with joint names.
    pub fn finish(&self, names: &[String; 3]) -> EpisodeMetrics {
        let effort_samples = self.samples.saturating_sub(1).max(1) as f64;
        let joints = (0..3)
            .map(|i| JointMetrics {
                name: names[i].clone(),
                iae: if self.diverged { f64::INFINITY } else { self.iae[i] },
                settling_time_s: if self.diverged {
                    None
                } else {
                    match self.last_outside_t[i] {
                        None => Some(0.0),
                        Some(t) if t >= self.last_t => None,
                        Some(t) => Some(t + self.dt),
                    }
                },
                overshoot_pct: if self.step_size[i] > 0.0 {
                    100.0 * self.max_overshoot[i] / self.step_size[i]
                } else {
                    0.0
                },
                peak_effort: self.peak_u[i],
                rms_effort: (self.sum_u2[i] / effort_samples).sqrt(),
                saturation_time_s: self.sat_samples[i] as f64 * self.dt,
                final_error: self.final_error[i],
            })
            .collect::<Vec<_>>();
        let iae_sum_si = joints.iter().map(|j| j.iae).sum();
        EpisodeMetrics {
            iae_theta1_deg_s: joints[0].iae.to_degrees(),
            iae_sum_si,
            joints,
            duration_s: self.last_t,
            samples: self.samples,
            diverged: self.diverged,
        }
    }
}
