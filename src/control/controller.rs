//! The controller step shared by the offline episode, the PSO objective and the daemon.
//!
//! PD mode: K̂_P = K_P, K̂_D = K_D. Fuzzy-PD mode (paper eqs. 16–17):
//! K̂_P = K_P^b + K_P^r ΔW1(e/E),  K̂_D = K_D^b + K_D^r ΔW2(·), per joint, where ΔW2's
//! input is e/E (default) or ė/Ė. Then the computed-torque law of [`super::law`] and
//! optional actuator saturation.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::fuzzy::{FuzzyError, FuzzySystem};
use super::law;
use crate::model::{Dynamics, JointState};

/// PD gains K_P (1/s²) and K_D (1/s) per joint.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PdGains {
    pub kp: Vector3<f64>,
    pub kd: Vector3<f64>,
}

/// Fuzzy-PD gains: base and regulation parts per joint.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FuzzyPdGains {
    pub kp_base: Vector3<f64>,
    pub kp_reg: Vector3<f64>,
    pub kd_base: Vector3<f64>,
    pub kd_reg: Vector3<f64>,
}

/// The gains of one of the two modes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Gains {
    Pd(PdGains),
    FuzzyPd(FuzzyPdGains),
}

impl Gains {
    /// `pd` or `fuzzy_pd`.
    pub fn mode_name(&self) -> &'static str {
        match self {
            Gains::Pd(_) => "pd",
            Gains::FuzzyPd(_) => "fuzzy_pd",
        }
    }

    /// Every gain finite and ≥ 0; the message names the gain.
    pub fn validate(&self) -> Result<(), String> {
        let check = |v: &Vector3<f64>, name: &str| -> Result<(), String> {
            for i in 0..3 {
                if !v[i].is_finite() {
                    return Err(format!("{name}[{i}] = {} is not finite", v[i]));
                }
                if v[i] < 0.0 {
                    return Err(format!(
                        "{name}[{i}] = {} is negative (the loop would be unstable)",
                        v[i]
                    ));
                }
            }
            Ok(())
        };
        match self {
            Gains::Pd(g) => {
                check(&g.kp, "kp")?;
                check(&g.kd, "kd")
            }
            Gains::FuzzyPd(g) => {
                check(&g.kp_base, "kp_base")?;
                check(&g.kp_reg, "kp_reg")?;
                check(&g.kd_base, "kd_base")?;
                check(&g.kd_reg, "kd_reg")
            }
        }
    }
}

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

/// Desired motion: q_d, q̇_d, q̈_d.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Reference {
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub acceleration: Vector3<f64>,
}

impl Reference {
    /// A constant setpoint (a step when it changes).
    pub fn hold(position: Vector3<f64>) -> Self {
        Self {
            position,
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
        }
    }
}

/// One step's output and everything worth publishing about it.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Command {
    /// Force/torque sent to the actuators (after saturation): N·m, N, N.
    pub effort: Vector3<f64>,
    /// The law's output before saturation.
    pub effort_unsaturated: Vector3<f64>,
    /// Which joints hit their actuator limit this step.
    pub saturated: [bool; 3],
    /// Scheduled gains K̂_P, K̂_D actually used.
    pub kp: Vector3<f64>,
    pub kd: Vector3<f64>,
    /// Fuzzy outputs ΔW1, ΔW2 (zero in PD mode).
    pub dw1: Vector3<f64>,
    pub dw2: Vector3<f64>,
    /// e = q − q_d and ė = q̇ − q̇_d.
    pub error: Vector3<f64>,
    pub error_rate: Vector3<f64>,
}

/// Why a controller configuration was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    #[error("gains: {0}")]
    Gains(String),
    #[error("fuzzy scheduler: {0}")]
    Scheduler(String),
    #[error("fuzzy system: {0}")]
    Fuzzy(#[from] FuzzyError),
    #[error("effort limit: {0}")]
    Limits(String),
}

/// Full controller configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig {
    /// The controller's model of the arm (may differ from the plant's).
    pub model: Dynamics,
    pub gains: Gains,
    pub scheduler: SchedulerConfig,
    /// Actuator limits (N·m, N, N); `None` = no saturation (the paper's case).
    pub effort_limit: Option<Vector3<f64>>,
}

/// The inverse-dynamics fuzzy-PD controller.
#[derive(Clone, Debug)]
pub struct Controller {
    config: ControllerConfig,
    dw1: FuzzySystem,
    dw2: FuzzySystem,
    /// ΔW2 uses the same system and input as ΔW1, so it is not evaluated twice.
    dw2_is_dw1: bool,
    /// 1 / E and 1 / Ė per joint (precomputed).
    inv_error_scale: Vector3<f64>,
    inv_rate_scale: Vector3<f64>,
}

/// Gains, scheduler and effort limits of a configuration; the error names the field.
fn validate_config(config: &ControllerConfig) -> Result<(), ControllerError> {
    config.gains.validate().map_err(ControllerError::Gains)?;
    config.scheduler.validate().map_err(ControllerError::Scheduler)?;
    if let Some(l) = config.effort_limit {
        for i in 0..3 {
            if !(l[i].is_finite() && l[i] > 0.0) {
                return Err(ControllerError::Limits(format!(
                    "effort_limit[{i}] = {} must be finite and > 0",
                    l[i]
                )));
            }
        }
    }
    Ok(())
}

impl Controller {
    /// Validate and build.
    pub fn new(config: ControllerConfig) -> Result<Self, ControllerError> {
        validate_config(&config)?;
        let s = config.scheduler;
        let dw1 = FuzzySystem::paper_scheduler(s.width, s.outer, s.centre)?;
        let dw2 = dw1.clone();
        Ok(Self {
            config,
            dw1,
            dw2,
            dw2_is_dw1: s.dw2_input == Dw2Input::Error,
            inv_error_scale: s.error_scale.map(|v| 1.0 / v),
            inv_rate_scale: s.rate_scale.map(|v| 1.0 / v),
        })
    }

    /// Build with user-supplied fuzzy systems (single input each) instead of the paper's.
    pub fn with_fuzzy_systems(
        config: ControllerConfig,
        dw1: FuzzySystem,
        dw2: FuzzySystem,
    ) -> Result<Self, ControllerError> {
        let mut c = Self::new(config)?;
        c.dw2_is_dw1 = c.dw2_is_dw1 && dw1 == dw2;
        c.dw1 = dw1;
        c.dw2 = dw2;
        Ok(c)
    }

    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// Replace the gains (validated; on error the old gains stay).
    pub fn set_gains(&mut self, gains: Gains) -> Result<(), ControllerError> {
        gains.validate().map_err(ControllerError::Gains)?;
        self.config.gains = gains;
        Ok(())
    }

    /// Apply a new configuration in place without allocating (for the real-time loop):
    /// gains, model, limits and the paper scheduler's shape and scales. Validated first;
    /// on error nothing changes. Custom fuzzy systems keep their sets (only the scales change).
    pub fn update_config(&mut self, config: ControllerConfig) -> Result<(), ControllerError> {
        validate_config(&config)?;
        let s = config.scheduler;
        if self.dw2_is_dw1 || self.config.scheduler != s {
            self.dw1.reshape_paper_scheduler(s.width, s.outer, s.centre).ok();
            self.dw2.reshape_paper_scheduler(s.width, s.outer, s.centre).ok();
        }
        self.dw2_is_dw1 = s.dw2_input == Dw2Input::Error && self.dw1 == self.dw2;
        self.inv_error_scale = s.error_scale.map(|v| 1.0 / v);
        self.inv_rate_scale = s.rate_scale.map(|v| 1.0 / v);
        self.config = config;
        Ok(())
    }

    /// Replace the whole configuration (validated; on error nothing changes).
    pub fn reconfigure(&mut self, config: ControllerConfig) -> Result<(), ControllerError> {
        let fresh = Self::new(config)?;
        *self = fresh;
        Ok(())
    }

    /// One control step: measured `state`, desired `reference`, sample period `dt` (s).
    /// The laws here are static, so `dt` only enters through the reference; it is part
    /// of the signature so every host calls the step the same way. Allocates nothing.
    #[inline]
    pub fn update(&mut self, state: &JointState, reference: &Reference, _dt: f64) -> Command {
        let q = &state.position;
        let qd = &state.velocity;
        let e = q - reference.position;
        let ed = qd - reference.velocity;
        let (kp, kd, dw1, dw2) = match &self.config.gains {
            Gains::Pd(g) => (g.kp, g.kd, Vector3::zeros(), Vector3::zeros()),
            Gains::FuzzyPd(g) => {
                let mut w1 = Vector3::zeros();
                let mut w2 = Vector3::zeros();
                for i in 0..3 {
                    let x1 = e[i] * self.inv_error_scale[i];
                    w1[i] = self.dw1.evaluate(&[x1]);
                    w2[i] = if self.dw2_is_dw1 {
                        w1[i]
                    } else {
                        let x2 = match self.config.scheduler.dw2_input {
                            Dw2Input::Error => x1,
                            Dw2Input::ErrorRate => ed[i] * self.inv_rate_scale[i],
                        };
                        self.dw2.evaluate(&[x2])
                    };
                }
                (
                    g.kp_base + g.kp_reg.component_mul(&w1),
                    g.kd_base + g.kd_reg.component_mul(&w2),
                    w1,
                    w2,
                )
            }
        };
        let a_q = law::outer_loop(&reference.acceleration, &kp, &kd, &e, &ed);
        let u = law::computed_torque(&self.config.model, q, qd, &a_q);
        let (mut effort, mut saturated) = match &self.config.effort_limit {
            Some(l) => law::saturate(&u, l),
            None => (u, [false; 3]),
        };
        // an overflow (absurd but finite state) must never reach an actuator as NaN/inf
        for i in 0..3 {
            if !effort[i].is_finite() {
                effort[i] = 0.0;
                saturated[i] = true;
            }
        }
        Command {
            effort,
            effort_unsaturated: u,
            saturated,
            kp,
            kd,
            dw1,
            dw2,
            error: e,
            error_rate: ed,
        }
    }
}
