//! Parameters, as generate_parameter_library gives a ros2_control controller: one YAML
//! declaration per node (`src/params/rpp_controller.yaml`, `src/params/rpp_sim.yaml`) from
//! which `build.rs` generates, at build time, each node's [`Schema`] (types, defaults,
//! read-only flags, descriptions, validation rules: what `ros2 param describe` and the
//! README tables show) and its typed `Params` struct with `Params::from_map`, which reads
//! and validates every parameter of a set ([`generated`]).
//!
//! - [`value`]: the one parameter value type ([`ParamValue`]) and the `-p` typing;
//! - [`schema`]: what a schema is made of and does (rules, reads, describe, tables);
//! - [`validators`]: the named custom validators (finiteness, rules across parameters).
//!
//! Rules that need the model file loaded (joint names defaulting to the model's, the initial
//! position inside its limits, `joints` as an order of the joint names, gains against the
//! model's θ) are the node's typed view's (`ros::node_params`), over the generated struct.
//! Pure: no I/O.

pub mod generated;
pub mod schema;
pub mod validators;
pub mod value;

pub use schema::{NumericRange, ParamDefault, ParamError, ParamKind, ParamSpec, Schema, Validation};
pub use value::{ParamMap, ParamValue};

/// `rpp_controller`'s schema ([`generated::rpp_controller::SCHEMA`]).
pub use generated::rpp_controller::SCHEMA as CONTROLLER;
/// `rpp_sim`'s schema ([`generated::rpp_sim::SCHEMA`]).
pub use generated::rpp_sim::SCHEMA as SIM;
