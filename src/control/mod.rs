//! Pure control: the computed-torque law, the fuzzy engine, the fuzzy-PD scheduler,
//! actuator limits and the one controller step every host runs.

pub mod controller;
pub mod fuzzy;
pub mod law;
pub mod modes;
pub mod regressor;
pub mod trajectory;

pub use controller::{
    Command, Controller, ControllerConfig, ControllerError, Dw2Input, FuzzyPdGains, Gains, PdGains, Reference,
    SchedulerConfig, BUMPLESS_DECAY_S, MODE_NAMES,
};
pub use modes::{AdaptiveGains, Estimates, FuzzyPidGains, RobustGains, RobustParams};
pub use regressor::{Theta, ThetaBounds, N_THETA, THETA_NAMES};
