//! Pure control: the computed-torque law, the fuzzy engine, the fuzzy-PD scheduler,
//! actuator limits and the one controller step every host runs.

pub mod controller;
pub mod fuzzy;
pub mod law;
pub mod trajectory;

pub use controller::{
    Command, Controller, ControllerConfig, ControllerError, Dw2Input, FuzzyPdGains, Gains, PdGains, Reference,
    SchedulerConfig,
};
