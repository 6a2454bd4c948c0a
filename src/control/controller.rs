//! The controller step shared by the offline episode, the PSO objective and the daemon.
//!
//! [`Controller::update`] runs the law of the configured mode, one module each in
//! [`super::laws`] (formulas and units there): `pd`, `fuzzy_pd` (paper eqs. 10–17), and
//! the modes for a wrong model `fuzzy_pid`, `robust`, `adaptive`, `fuzzy_direct`, then the
//! optional actuator saturation. The gains are in [`super::gains`]. The modes' state (the
//! integral z, the estimates θ̂, the bumpless transfer) lives in the controller. Rules:
//!
//! * **reset** — [`Controller::new`], [`Controller::reconfigure`] and [`Controller::reset`]
//!   start fresh: z = 0, θ̂ = the model's θ (biases 0), no transfer pending. The episode
//!   runner resets at the start of every episode; the daemon should reset when it starts
//!   over (holding the current position after stale states).
//! * **run-time change** ([`Controller::update_config`], [`Controller::set_gains`]): the
//!   state is kept (θ̂ re-projected into new bounds; z clamped to the new limit) when the
//!   mode stays; entering `adaptive` starts from the model's θ, entering `fuzzy_pid` from
//!   z = 0, and z is cleared in every other mode.
//! * **bumpless** — after any change of mode or gains into one of the four new modes, the
//!   first step makes its output equal the last effort sent: `fuzzy_pid` sets z so that
//!   D̂ (−K_I z) absorbs the difference (where K_I > 0, within the integral limit),
//!   `adaptive` absorbs it into the bias estimates (within their bounds), and whatever is
//!   left (all of it in the stateless `robust` and `fuzzy_direct`) is added as an offset
//!   that decays with time constant [`BUMPLESS_DECAY_S`]. Changes into `pd` / `fuzzy_pd`
//!   keep their original (static, jumping) behaviour.

use nalgebra::Vector3;

use super::fuzzy::{FuzzyError, FuzzySystem};
use super::laws::adaptive::{self, Estimates};
use super::laws::common::Bumpless;
use super::laws::schedule::Scheduler;
use super::laws::{fuzzy_direct, fuzzy_pd, fuzzy_pid, pd, robust, Context, Step};
use super::regressor::{self, Theta};
use crate::model::{Dynamics, JointState};

// What was defined here before the gains and the laws got their own modules, at its old paths.
pub use super::gains::{FuzzyPdGains, Gains, PdGains, MODE_NAMES};
pub use super::laws::common::BUMPLESS_DECAY_S;
pub use super::laws::schedule::{Dw2Input, SchedulerConfig};
pub use super::laws::{Command, Reference};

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

/// The state of the modes for a wrong model (see the module doc for the rules).
#[derive(Clone, Copy, Debug, PartialEq)]
struct ModeState {
    /// `fuzzy_pid`: z = ∫ e dt.
    integral: Vector3<f64>,
    /// `adaptive`: θ̂.
    theta_hat: Theta,
    /// The last effort sent and the pending transfer.
    bumpless: Bumpless,
}

impl ModeState {
    fn fresh(theta0: &Theta) -> Self {
        Self {
            integral: Vector3::zeros(),
            theta_hat: *theta0,
            bumpless: Bumpless::fresh(),
        }
    }
}

/// Precomputed per configuration: the model's θ and the robust mode's Δθ.
fn derived(config: &ControllerConfig) -> (Theta, Theta) {
    let theta0 = regressor::theta_of(&config.model);
    let dtheta = match &config.gains {
        Gains::Robust(g) => robust::delta_theta(&g.robust.bounds, &theta0),
        _ => Theta::zeros(),
    };
    (theta0, dtheta)
}

/// The inverse-dynamics fuzzy-PD controller (and the other modes).
#[derive(Clone, Debug)]
pub struct Controller {
    config: ControllerConfig,
    /// ΔW1, ΔW2 and their scales.
    scheduler: Scheduler,
    /// The model's θ (the adaptive mode's initial estimate, the robust mode's nominal point).
    theta0: Theta,
    /// `robust`: Δθ_k = max(θ_k − θ_min,k, θ_max,k − θ_k).
    robust_dtheta: Theta,
    state: ModeState,
}

/// Gains, scheduler and effort limits of a configuration; the error names the field.
fn validate_config(config: &ControllerConfig) -> Result<(), ControllerError> {
    config
        .gains
        .validate_with_model(&config.model)
        .map_err(ControllerError::Gains)?;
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
        let scheduler = Scheduler::new(&config.scheduler)?;
        let (theta0, robust_dtheta) = derived(&config);
        Ok(Self {
            config,
            scheduler,
            theta0,
            robust_dtheta,
            state: ModeState::fresh(&theta0),
        })
    }

    /// Build with user-supplied fuzzy systems (single input each) instead of the paper's.
    pub fn with_fuzzy_systems(
        config: ControllerConfig,
        dw1: FuzzySystem,
        dw2: FuzzySystem,
    ) -> Result<Self, ControllerError> {
        let mut c = Self::new(config)?;
        c.scheduler = c.scheduler.with_systems(dw1, dw2);
        Ok(c)
    }

    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// Replace the gains (validated; on error the old gains stay). Bumpless into the new
    /// modes (see the module doc).
    pub fn set_gains(&mut self, gains: Gains) -> Result<(), ControllerError> {
        gains
            .validate_with_model(&self.config.model)
            .map_err(ControllerError::Gains)?;
        let mut next = self.config;
        next.gains = gains;
        self.transition(&next);
        self.config.gains = gains;
        Ok(())
    }

    /// Start fresh: z = 0, θ̂ = the model's θ, no transfer pending (keeps the configuration).
    pub fn reset(&mut self) {
        self.state = ModeState::fresh(&self.theta0);
    }

    /// `fuzzy_pid`'s integral z = ∫ e dt (zero in the other modes).
    pub fn integral(&self) -> Vector3<f64> {
        self.state.integral
    }

    /// The adaptive mode's estimates θ̂ with names and bounds (None in the other modes).
    pub fn estimates(&self) -> Option<Estimates> {
        match &self.config.gains {
            Gains::Adaptive(g) => Some(Estimates::of(g, &self.state.theta_hat)),
            _ => None,
        }
    }

    /// Carry the mode state over to configuration `next` (the rules of the module doc).
    fn transition(&mut self, next: &ControllerConfig) {
        let old = &self.config.gains;
        let new = &next.gains;
        let mode_changed = std::mem::discriminant(old) != std::mem::discriminant(new);
        let (theta0, dtheta) = derived(next);
        self.theta0 = theta0;
        self.robust_dtheta = dtheta;
        let st = &mut self.state;
        match new {
            Gains::Adaptive(g) => {
                st.theta_hat = if mode_changed {
                    theta0
                } else {
                    g.bounds.project(&st.theta_hat)
                };
            }
            _ => st.theta_hat = theta0,
        }
        match new {
            Gains::FuzzyPid(g) if !mode_changed => {
                for i in 0..3 {
                    st.integral[i] = st.integral[i].clamp(-g.integral_limit[i], g.integral_limit[i]);
                }
            }
            _ => st.integral = Vector3::zeros(),
        }
        st.bumpless
            .arm(new.is_new_mode() && (old != new || self.config.model != next.model));
    }

    /// Apply a new configuration in place without allocating (for the real-time loop):
    /// gains, model, limits and the paper scheduler's shape and scales. Validated first;
    /// on error nothing changes. Custom fuzzy systems keep their sets (only the scales change).
    pub fn update_config(&mut self, config: ControllerConfig) -> Result<(), ControllerError> {
        validate_config(&config)?;
        self.scheduler.reconfigure(&self.config.scheduler, &config.scheduler);
        self.transition(&config);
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
    /// PD and fuzzy PD are static laws (`dt` unused); `fuzzy_pid` integrates e and
    /// `adaptive` θ̂ over `dt` (forward Euler, the state of this step is used first and then
    /// advanced), and the transfer offset decays over it. Allocates nothing.
    #[inline]
    pub fn update(&mut self, state: &JointState, reference: &Reference, dt: f64) -> Command {
        let s = Step::new(state, reference, dt);
        let cx = Context {
            model: &self.config.model,
            scheduler: &self.scheduler,
            effort_limit: self.config.effort_limit.as_ref(),
        };
        let st = &mut self.state;
        let cmd = match &self.config.gains {
            Gains::Pd(g) => pd::step(&cx, g, &s),
            Gains::FuzzyPd(g) => fuzzy_pd::step(&cx, g, &s),
            Gains::FuzzyPid(g) => fuzzy_pid::step(&cx, g, &mut st.integral, &mut st.bumpless, &s),
            Gains::Robust(g) => robust::step(&cx, g, &self.robust_dtheta, &mut st.bumpless, &s),
            Gains::Adaptive(g) => adaptive::step(&cx, g, &mut st.theta_hat, &mut st.bumpless, &s),
            Gains::FuzzyDirect(g) => fuzzy_direct::step(&cx, g, &mut st.bumpless, &s),
        };
        st.bumpless.last_effort = Some(cmd.effort);
        cmd
    }
}
