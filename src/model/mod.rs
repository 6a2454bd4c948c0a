//! Pure model of the RPP arm: parameters, kinematics, dynamics, integrator and URDF.

pub mod dynamics;
pub mod friction;
pub mod integrator;
pub mod kinematics;
pub mod params;
pub mod urdf;

pub use friction::Friction;
pub use integrator::JointState;
pub use params::{Dynamics, Limits, ModelParams, ParamsError};
