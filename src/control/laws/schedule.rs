//! The fuzzy gain schedule (paper eqs. 16–17) shared by `fuzzy_pd`, `fuzzy_pid`, `robust`
//! and `fuzzy_direct`: per joint
//!
//! K̂_P = K_P^b + K_P^r ΔW1(e / E),  K̂_D = K_D^b + K_D^r ΔW2(x2),
//!
//! where x2 = e / E (default) or ė / Ė, E in rad, m, m and Ė in rad/s, m/s, m/s. The gains
//! keep the units of the law they enter (1/s², 1/s in the computed-torque laws; N·m/rad,
//! N/m, N·m·s/rad, N·s/m in `fuzzy_direct`); ΔW is dimensionless.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::control::fuzzy::{FuzzyError, FuzzySystem};
use crate::control::gains::FuzzyPdGains;

/// What ΔW2 (the derivative-gain scheduler) takes as input.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Dw2Input {
    /// x = e / E (the default; the paper does not say).
    Error,
    /// x = ė / Ė.
    ErrorRate,
}

/// The scheduler's shape: normalisation scales and the paper-style sets and rules.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SchedulerConfig {
    /// E per joint (rad, m, m): errors are normalised x = e / E.
    pub error_scale: Vector3<f64>,
    /// Ė per joint (rad/s, m/s, m/s), used when `dw2_input` is `error_rate`.
    pub rate_scale: Vector3<f64>,
    pub dw2_input: Dw2Input,
    /// Breakpoint of the sets on the normalised axis (paper figure lost; default 1).
    pub width: f64,
    /// Rule output of NL and PL (Table 2: 1).
    pub outer: f64,
    /// Rule output of Z (Table 2: 0.5).
    pub centre: f64,
}

impl Default for SchedulerConfig {
    /// E = the Table 4 step sizes (20° = 0.349 rad, 0.4 m, 0.5 m), Ė = E · 1 s⁻¹.
    fn default() -> Self {
        let e = Vector3::new(20f64.to_radians(), 0.4, 0.5);
        Self {
            error_scale: e,
            rate_scale: e,
            dw2_input: Dw2Input::Error,
            width: 1.0,
            outer: 1.0,
            centre: 0.5,
        }
    }
}

impl SchedulerConfig {
    /// Checks every number; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        for i in 0..3 {
            if !(self.error_scale[i].is_finite() && self.error_scale[i] > 0.0) {
                return Err(format!(
                    "error_scale[{i}] = {} must be finite and > 0",
                    self.error_scale[i]
                ));
            }
            if !(self.rate_scale[i].is_finite() && self.rate_scale[i] > 0.0) {
                return Err(format!(
                    "rate_scale[{i}] = {} must be finite and > 0",
                    self.rate_scale[i]
                ));
            }
        }
        if !(self.width.is_finite() && self.width > 0.0) {
            return Err(format!("width = {} must be finite and > 0", self.width));
        }
        if !self.outer.is_finite() {
            return Err(format!("outer = {} must be finite", self.outer));
        }
        if !self.centre.is_finite() {
            return Err(format!("centre = {} must be finite", self.centre));
        }
        Ok(())
    }
}

/// The gains one step uses and the fuzzy outputs behind them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scheduled {
    /// K̂_P, K̂_D.
    pub kp: Vector3<f64>,
    pub kd: Vector3<f64>,
    /// ΔW1, ΔW2 (zero for the fixed-gain laws).
    pub dw1: Vector3<f64>,
    pub dw2: Vector3<f64>,
}

impl Scheduled {
    /// Fixed gains, no fuzzy outputs.
    #[inline]
    pub fn fixed(kp: Vector3<f64>, kd: Vector3<f64>) -> Self {
        Self {
            kp,
            kd,
            dw1: Vector3::zeros(),
            dw2: Vector3::zeros(),
        }
    }
}

/// ΔW1 and ΔW2 with their inputs' scales, precomputed per configuration.
#[derive(Clone, Debug)]
pub struct Scheduler {
    dw1: FuzzySystem,
    dw2: FuzzySystem,
    /// ΔW2 uses the same system and input as ΔW1, so it is not evaluated twice.
    dw2_is_dw1: bool,
    dw2_input: Dw2Input,
    /// 1 / E and 1 / Ė per joint.
    inv_error_scale: Vector3<f64>,
    inv_rate_scale: Vector3<f64>,
}

impl Scheduler {
    /// The paper's scheduler (Table 2) for both ΔW1 and ΔW2, in the shape and scales of `s`.
    pub fn new(s: &SchedulerConfig) -> Result<Self, FuzzyError> {
        let dw1 = FuzzySystem::paper_scheduler(s.width, s.outer, s.centre)?;
        let dw2 = dw1.clone();
        Ok(Self {
            dw1,
            dw2,
            dw2_is_dw1: s.dw2_input == Dw2Input::Error,
            dw2_input: s.dw2_input,
            inv_error_scale: s.error_scale.map(|v| 1.0 / v),
            inv_rate_scale: s.rate_scale.map(|v| 1.0 / v),
        })
    }

    /// Replace ΔW1 and ΔW2 by user-supplied single-input systems (the scales stay).
    pub fn with_systems(mut self, dw1: FuzzySystem, dw2: FuzzySystem) -> Self {
        self.dw2_is_dw1 = self.dw2_is_dw1 && dw1 == dw2;
        self.dw1 = dw1;
        self.dw2 = dw2;
        self
    }

    /// Go from configuration `old` to `s` in place without allocating: the paper systems
    /// are re-shaped (custom systems keep their sets), the scales and ΔW2's input change.
    pub fn reconfigure(&mut self, old: &SchedulerConfig, s: &SchedulerConfig) {
        if self.dw2_is_dw1 || old != s {
            self.dw1.reshape_paper_scheduler(s.width, s.outer, s.centre).ok();
            self.dw2.reshape_paper_scheduler(s.width, s.outer, s.centre).ok();
        }
        self.dw2_is_dw1 = s.dw2_input == Dw2Input::Error && self.dw1 == self.dw2;
        self.dw2_input = s.dw2_input;
        self.inv_error_scale = s.error_scale.map(|v| 1.0 / v);
        self.inv_rate_scale = s.rate_scale.map(|v| 1.0 / v);
    }

    /// K̂_P, K̂_D, ΔW1, ΔW2 of a fuzzy-PD gain set at errors e, ė.
    #[inline]
    pub fn schedule(&self, g: &FuzzyPdGains, e: &Vector3<f64>, ed: &Vector3<f64>) -> Scheduled {
        let mut w1 = Vector3::zeros();
        let mut w2 = Vector3::zeros();
        for i in 0..3 {
            let x1 = e[i] * self.inv_error_scale[i];
            w1[i] = self.dw1.evaluate(&[x1]);
            w2[i] = if self.dw2_is_dw1 {
                w1[i]
            } else {
                let x2 = match self.dw2_input {
                    Dw2Input::Error => x1,
                    Dw2Input::ErrorRate => ed[i] * self.inv_rate_scale[i],
                };
                self.dw2.evaluate(&[x2])
            };
        }
        Scheduled {
            kp: g.kp_base + g.kp_reg.component_mul(&w1),
            kd: g.kd_base + g.kd_reg.component_mul(&w2),
            dw1: w1,
            dw2: w2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Table 2 with the defaults: ΔW = 1 − 0.5 μ_Z(x), so 0.5 at x = 0 and 1 for |x| ≥ 1;
    /// with `error_rate` ΔW2 follows ė / Ė instead of e / E.
    #[test]
    fn paper_schedule_at_zero_and_beyond_the_breakpoint() {
        let g = FuzzyPdGains {
            kp_base: Vector3::new(10.0, 20.0, 30.0),
            kp_reg: Vector3::new(4.0, 6.0, 8.0),
            kd_base: Vector3::new(1.0, 2.0, 3.0),
            kd_reg: Vector3::new(2.0, 2.0, 2.0),
        };
        let cfg = SchedulerConfig::default();
        let s = Scheduler::new(&cfg).unwrap();
        // joint 0 at zero error, joint 1 at half the scale (μ_Z = 0.5), joint 2 beyond it
        let e = Vector3::new(0.0, -0.5 * cfg.error_scale[1], 3.0 * cfg.error_scale[2]);
        let k = s.schedule(&g, &e, &Vector3::zeros());
        let near = |a: Vector3<f64>, b: Vector3<f64>| (a - b).amax() < 1e-12;
        assert!(near(k.dw1, Vector3::new(0.5, 0.75, 1.0)), "{:?}", k.dw1);
        assert_eq!(k.dw2, k.dw1);
        assert!(near(k.kp, Vector3::new(12.0, 24.5, 38.0)), "{:?}", k.kp);
        assert!(near(k.kd, Vector3::new(2.0, 3.5, 5.0)), "{:?}", k.kd);
        let rate = Scheduler::new(&SchedulerConfig {
            dw2_input: Dw2Input::ErrorRate,
            ..cfg
        })
        .unwrap();
        let k = rate.schedule(&g, &e, &Vector3::new(5.0 * cfg.rate_scale[0], 0.0, 0.0));
        assert!(near(k.dw1, Vector3::new(0.5, 0.75, 1.0)), "{:?}", k.dw1);
        assert!(near(k.dw2, Vector3::new(1.0, 0.5, 0.5)), "{:?}", k.dw2);
    }
}
