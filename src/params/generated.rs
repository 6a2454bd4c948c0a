//! The code `build.rs` generates from the parameter files: per node, `SCHEMA` and the typed
//! `Params` with `Params::from_map`. Read the generated text with
//! `cat target/*/build/rpp_control-*/out/params_*.rs`.

/// `rpp_controller`'s parameters (`src/params/rpp_controller.yaml`).
pub mod rpp_controller {
    use crate::params::{ParamDefault, ParamError, ParamKind, ParamMap, ParamSpec, Schema, Validation};
    include!(concat!(env!("OUT_DIR"), "/params_rpp_controller.rs"));
}

/// `rpp_sim`'s parameters (`src/params/rpp_sim.yaml`).
pub mod rpp_sim {
    use crate::params::{ParamDefault, ParamError, ParamKind, ParamMap, ParamSpec, Schema, Validation};
    include!(concat!(env!("OUT_DIR"), "/params_rpp_sim.rs"));
}
