//! Pure control: the gains ([`gains`]), the six control laws ([`laws`]) with the fuzzy
//! scheduler and actuator limits they share, the fuzzy engine, the regressor, and the one
//! controller step every host runs ([`controller`]).
//!
//! Dependencies point one way: `gains` (a leaf over `regressor` and the model) ← `laws` ←
//! `controller`.

pub mod controller;
pub mod fuzzy;
pub mod gains;
pub mod laws;
pub mod regressor;
pub mod trajectory;

/// The computed-torque primitives at their old path (now in [`laws::common`]).
pub mod law {
    pub use super::laws::common::{computed_torque, outer_loop, saturate};
}

pub use controller::{Controller, ControllerConfig, ControllerError};
pub use gains::{AdaptiveGains, FuzzyPdGains, FuzzyPidGains, Gains, PdGains, RobustGains, RobustParams, MODE_NAMES};
pub use laws::adaptive::Estimates;
pub use laws::common::BUMPLESS_DECAY_S;
pub use laws::schedule::{Dw2Input, SchedulerConfig};
pub use laws::{Command, Reference};
pub use regressor::{Theta, ThetaBounds, N_THETA, THETA_NAMES};
