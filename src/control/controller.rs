//! The controller step shared by the offline episode, the PSO objective and the daemon.
//!
//! PD mode: K̂_P = K_P, K̂_D = K_D. Fuzzy-PD mode (paper eqs. 16–17):
//! K̂_P = K_P^b + K_P^r ΔW1(e/E),  K̂_D = K_D^b + K_D^r ΔW2(·), per joint, where ΔW2's
//! input is e/E (default) or ė/Ė. Then the computed-torque law of [`super::law`] and
//! optional actuator saturation.
//!
//! The modes for a wrong model (`fuzzy_pid`, `robust`, `adaptive`, `fuzzy_direct`) are
//! described in [`super::modes`]. Their state (the integral z, the estimates θ̂) lives in
//! the controller. Rules:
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
use serde::{Deserialize, Serialize};

use super::fuzzy::{FuzzyError, FuzzySystem};
use super::law;
use super::modes::{check3, check_fuzzy_pd, AdaptiveGains, Estimates, FuzzyPidGains, RobustGains};
use super::regressor::{self, idx, Theta, N_THETA, THETA_NAMES};
use crate::model::{Dynamics, JointState};

/// Time constant (s) of the decaying offset that makes a switch into `robust` or
/// `fuzzy_direct` bumpless.
pub const BUMPLESS_DECAY_S: f64 = 0.1;

/// Every mode name, as `mode` parameters and gain files spell them.
pub const MODE_NAMES: [&str; 6] = ["pd", "fuzzy_pd", "fuzzy_pid", "robust", "adaptive", "fuzzy_direct"];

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

/// The gains of one mode (the variant is the mode).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[allow(clippy::large_enum_variant)] // Copy, handed to the real-time loop by value
pub enum Gains {
    Pd(PdGains),
    FuzzyPd(FuzzyPdGains),
    /// Fuzzy-PD computed torque plus integral action with anti-windup.
    FuzzyPid(FuzzyPidGains),
    /// Fuzzy-PD computed torque plus a boundary-layer robust term.
    Robust(RobustGains),
    /// Slotine–Li adaptive inverse dynamics.
    Adaptive(AdaptiveGains),
    /// Fuzzy-scheduled PD plus gravity compensation (gains in effort units).
    FuzzyDirect(FuzzyPdGains),
}

impl Gains {
    /// `pd`, `fuzzy_pd`, `fuzzy_pid`, `robust`, `adaptive` or `fuzzy_direct`.
    pub fn mode_name(&self) -> &'static str {
        match self {
            Gains::Pd(_) => "pd",
            Gains::FuzzyPd(_) => "fuzzy_pd",
            Gains::FuzzyPid(_) => "fuzzy_pid",
            Gains::Robust(_) => "robust",
            Gains::Adaptive(_) => "adaptive",
            Gains::FuzzyDirect(_) => "fuzzy_direct",
        }
    }

    /// Every gain finite and ≥ 0 (and the new modes' parameters in range); the message
    /// names the gain (the new modes name it as the gain file does, e.g. `fuzzy_pid.ki[1]`).
    pub fn validate(&self) -> Result<(), String> {
        let check = |v: &Vector3<f64>, name: &str| check3(v, name, false);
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
            Gains::FuzzyPid(g) => g.validate(),
            Gains::Robust(g) => g.validate(),
            Gains::Adaptive(g) => g.validate(),
            Gains::FuzzyDirect(g) => check_fuzzy_pd(g, "fuzzy_direct"),
        }
    }

    /// Checks that need the controller's model: the bounds of `robust` and `adaptive` must
    /// contain the model's θ.
    pub fn validate_with_model(&self, model: &Dynamics) -> Result<(), String> {
        self.validate()?;
        let theta = regressor::theta_of(model);
        match self {
            Gains::Robust(g) => g.robust.bounds.check_contains(&theta, "robust"),
            Gains::Adaptive(g) => g.bounds.check_contains(&theta, "adaptive"),
            _ => Ok(()),
        }
    }

    /// Modes with the bumpless transfer (the four modes for a wrong model).
    fn is_new_mode(&self) -> bool {
        !matches!(self, Gains::Pd(_) | Gains::FuzzyPd(_))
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
    /// `fuzzy_pid`: the integral z = ∫ e dt used this step (rad·s, m·s); zero otherwise.
    pub integral: Vector3<f64>,
    /// `robust`: σ = ė + Λ e; `adaptive`: s = ė + Λ e; zero otherwise.
    pub sliding: Vector3<f64>,
    /// `robust`: the robust term τ_r (N·m, N, N); zero otherwise.
    pub robust_effort: Vector3<f64>,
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

/// The state of the modes for a wrong model (see the module doc for the rules).
#[derive(Clone, Copy, Debug, PartialEq)]
struct ModeState {
    /// `fuzzy_pid`: z = ∫ e dt.
    integral: Vector3<f64>,
    /// `adaptive`: θ̂.
    theta_hat: Theta,
    /// The effort of the last step (for the bumpless transfer).
    last_effort: Option<Vector3<f64>>,
    /// A change of mode or gains waits for the next step's bumpless transfer.
    transfer_pending: bool,
    /// `robust`, `fuzzy_direct`: the decaying transfer offset (N·m, N, N).
    offset: Vector3<f64>,
}

impl ModeState {
    fn fresh(theta0: &Theta) -> Self {
        Self {
            integral: Vector3::zeros(),
            theta_hat: *theta0,
            last_effort: None,
            transfer_pending: false,
            offset: Vector3::zeros(),
        }
    }
}

/// Precomputed per configuration: the model's θ and the robust mode's Δθ.
fn derived(config: &ControllerConfig) -> (Theta, Theta) {
    let theta0 = regressor::theta_of(&config.model);
    let mut dtheta = Theta::zeros();
    if let Gains::Robust(g) = &config.gains {
        let b = &g.robust.bounds;
        for k in 0..N_THETA {
            dtheta[k] = (theta0[k] - b.lower[k]).max(b.upper[k] - theta0[k]).max(0.0);
        }
    }
    (theta0, dtheta)
}

/// The inverse-dynamics fuzzy-PD controller (and the other modes).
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
        let s = config.scheduler;
        let dw1 = FuzzySystem::paper_scheduler(s.width, s.outer, s.centre)?;
        let dw2 = dw1.clone();
        let (theta0, robust_dtheta) = derived(&config);
        Ok(Self {
            config,
            dw1,
            dw2,
            dw2_is_dw1: s.dw2_input == Dw2Input::Error,
            inv_error_scale: s.error_scale.map(|v| 1.0 / v),
            inv_rate_scale: s.rate_scale.map(|v| 1.0 / v),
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
        c.dw2_is_dw1 = c.dw2_is_dw1 && dw1 == dw2;
        c.dw1 = dw1;
        c.dw2 = dw2;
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
            Gains::Adaptive(g) => Some(Estimates {
                names: THETA_NAMES,
                values: self.state.theta_hat.into(),
                lower: g.bounds.lower.into(),
                upper: g.bounds.upper.into(),
            }),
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
        st.offset = Vector3::zeros();
        st.transfer_pending = new.is_new_mode() && (old != new || self.config.model != next.model);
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

    /// K̂_P, K̂_D, ΔW1, ΔW2 of a fuzzy-PD gain set at errors e, ė.
    #[inline]
    fn schedule(
        &self,
        g: &FuzzyPdGains,
        e: &Vector3<f64>,
        ed: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>, Vector3<f64>) {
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

    /// Saturation and the non-finite guard.
    #[inline]
    fn limit(&self, u: &Vector3<f64>) -> (Vector3<f64>, [bool; 3]) {
        let (mut effort, mut saturated) = match &self.config.effort_limit {
            Some(l) => law::saturate(u, l),
            None => (*u, [false; 3]),
        };
        // an overflow (absurd but finite state) must never reach an actuator as NaN/inf
        for i in 0..3 {
            if !effort[i].is_finite() {
                effort[i] = 0.0;
                saturated[i] = true;
            }
        }
        (effort, saturated)
    }

    /// One control step: measured `state`, desired `reference`, sample period `dt` (s).
    /// PD and fuzzy PD are static laws (`dt` unused); `fuzzy_pid` integrates e and
    /// `adaptive` θ̂ over `dt` (forward Euler, the state of this step is used first and then
    /// advanced), and the transfer offset decays over it. Allocates nothing.
    #[inline]
    pub fn update(&mut self, state: &JointState, reference: &Reference, dt: f64) -> Command {
        let q = &state.position;
        let qd = &state.velocity;
        let e = q - reference.position;
        let ed = qd - reference.velocity;
        let zero = Vector3::zeros();
        let mut integral = zero;
        let mut sliding = zero;
        let mut robust_effort = zero;
        let (kp, kd, dw1, dw2, u, effort, saturated) = match &self.config.gains {
            Gains::Pd(g) => {
                let a_q = law::outer_loop(&reference.acceleration, &g.kp, &g.kd, &e, &ed);
                let u = law::computed_torque(&self.config.model, q, qd, &a_q);
                let (effort, sat) = self.limit(&u);
                (g.kp, g.kd, zero, zero, u, effort, sat)
            }
            Gains::FuzzyPd(g) => {
                let (kp, kd, w1, w2) = self.schedule(g, &e, &ed);
                let a_q = law::outer_loop(&reference.acceleration, &kp, &kd, &e, &ed);
                let u = law::computed_torque(&self.config.model, q, qd, &a_q);
                let (effort, sat) = self.limit(&u);
                (kp, kd, w1, w2, u, effort, sat)
            }
            Gains::FuzzyPid(g) => {
                let (kp, kd, w1, w2) = self.schedule(&g.pd, &e, &ed);
                let model = &self.config.model;
                let a_pd = law::outer_loop(&reference.acceleration, &kp, &kd, &e, &ed);
                let dm = model.mass_diagonal(q);
                if self.state.transfer_pending {
                    if let Some(prev) = self.state.last_effort {
                        // u = u_pd − D̂ K_I z  =>  z = (u_pd − u_prev) / (D̂ K_I)
                        let u_pd = law::computed_torque(model, q, qd, &a_pd);
                        for i in 0..3 {
                            let z = if g.ki[i] > 0.0 {
                                (u_pd[i] - prev[i]) / (dm[i] * g.ki[i])
                            } else {
                                0.0
                            };
                            if z.is_finite() {
                                self.state.integral[i] = z.clamp(-g.integral_limit[i], g.integral_limit[i]);
                            }
                        }
                    }
                }
                integral = self.state.integral;
                let a_q = a_pd - g.ki.component_mul(&integral);
                let mut u = law::computed_torque(model, q, qd, &a_q);
                // what the integral could not absorb (its limit) decays as an offset
                u += transfer_offset(&mut self.state, &u, dt);
                let (effort, sat) = self.limit(&u);
                // conditional integration: z_i += e_i dt changes u_i by −D̂_ii K_I,i e_i dt;
                // skip it when that pushes a saturated actuator further into its limit
                for i in 0..3 {
                    let dz = e[i] * dt;
                    if !dz.is_finite() {
                        continue;
                    }
                    let push = -dz; // sign of the change of u_i (D̂_ii K_I,i ≥ 0)
                    if sat[i] && ((u[i] > 0.0 && push > 0.0) || (u[i] < 0.0 && push < 0.0)) {
                        continue;
                    }
                    let lim = g.integral_limit[i];
                    self.state.integral[i] = (self.state.integral[i] + dz).clamp(-lim, lim);
                }
                (kp, kd, w1, w2, u, effort, sat)
            }
            Gains::Robust(g) => {
                let (kp, kd, w1, w2) = self.schedule(&g.pd, &e, &ed);
                let model = &self.config.model;
                let r = &g.robust;
                let a_nom = law::outer_loop(&reference.acceleration, &kp, &kd, &e, &ed);
                sliding = ed + r.lambda.component_mul(&e);
                let y = regressor::regressor(q, qd, qd, &a_nom, model.g);
                let dm = model.mass_diagonal(q);
                let bound = y.abs() * self.robust_dtheta;
                for i in 0..3 {
                    let rho = bound[i] + dm[i] * r.margin[i];
                    let x = (sliding[i] / r.boundary_layer[i]).clamp(-1.0, 1.0);
                    robust_effort[i] = if x.is_finite() { -rho * x } else { 0.0 };
                }
                let mut u = law::computed_torque(model, q, qd, &a_nom) + robust_effort;
                u += transfer_offset(&mut self.state, &u, dt);
                let (effort, sat) = self.limit(&u);
                (kp, kd, w1, w2, u, effort, sat)
            }
            Gains::Adaptive(g) => {
                let model = &self.config.model;
                let qr_d = reference.velocity - g.lambda.component_mul(&e);
                let qr_dd = reference.acceleration - g.lambda.component_mul(&ed);
                sliding = ed + g.lambda.component_mul(&e);
                let y = regressor::regressor(q, qd, &qr_d, &qr_dd, model.g);
                let damping = g.kd.component_mul(&sliding);
                let mut u = y * self.state.theta_hat - damping;
                if self.state.transfer_pending {
                    if let Some(prev) = self.state.last_effort {
                        // the bias columns of Y are 1: b̂_i absorbs u_prev,i − u_i
                        for i in 0..3 {
                            let k = idx::BIAS + i;
                            let b = self.state.theta_hat[k] + (prev[i] - u[i]);
                            if b.is_finite() {
                                self.state.theta_hat[k] = b.clamp(g.bounds.lower[k], g.bounds.upper[k]);
                            }
                        }
                        u = y * self.state.theta_hat - damping;
                    }
                }
                // what the bias bounds could not absorb decays as an offset
                u += transfer_offset(&mut self.state, &u, dt);
                let (effort, sat) = self.limit(&u);
                // θ̂ ← Π(θ̂ − dt Γ Yᵀ s), a saturated joint's s_i left out
                let mut s_used = sliding;
                for i in 0..3 {
                    if sat[i] {
                        s_used[i] = 0.0;
                    }
                }
                let grad = y.tr_mul(&s_used);
                let next = g
                    .bounds
                    .project(&(self.state.theta_hat - (g.gamma.component_mul(&grad)) * dt));
                if next.iter().all(|v| v.is_finite()) {
                    self.state.theta_hat = next;
                }
                (zero, g.kd, zero, zero, u, effort, sat)
            }
            Gains::FuzzyDirect(g) => {
                let (kp, kd, w1, w2) = self.schedule(g, &e, &ed);
                let mut u = -kp.component_mul(&e) - kd.component_mul(&ed) + self.config.model.gravity(q);
                u += transfer_offset(&mut self.state, &u, dt);
                let (effort, sat) = self.limit(&u);
                (kp, kd, w1, w2, u, effort, sat)
            }
        };
        self.state.last_effort = Some(effort);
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
            integral,
            sliding,
            robust_effort,
        }
    }
}

/// The stateless modes' bumpless offset for this step (set on a pending transfer to
/// u_prev − u, then decaying by exp(−dt / [`BUMPLESS_DECAY_S`]) per step).
#[inline]
fn transfer_offset(st: &mut ModeState, u: &Vector3<f64>, dt: f64) -> Vector3<f64> {
    if st.transfer_pending {
        st.transfer_pending = false;
        if let Some(prev) = st.last_effort {
            let d = prev - u;
            st.offset = if d.iter().all(|v| v.is_finite()) {
                d
            } else {
                Vector3::zeros()
            };
        }
    }
    let now = st.offset;
    if now != Vector3::zeros() {
        st.offset *= (-dt / BUMPLESS_DECAY_S).exp();
        if st.offset.amax() < 1e-12 {
            st.offset = Vector3::zeros();
        }
    }
    now
}
