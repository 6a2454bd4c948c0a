//! `rpp_control`: inverse-dynamics fuzzy-PD control of an RPP (cylindrical) arm, tuned by
//! particle swarm optimisation (after Mahmoodabadi & Ziaei 2019), run as ROS 2 nodes.
//!
//! Functional core (no I/O, no clocks): [`model`], [`control`], [`sim`], [`tune`].

pub mod action;
pub mod control;
pub mod gains;
pub mod ident;
pub mod model;
pub mod node;
pub mod params;
pub mod plot;
pub mod record;
pub mod report;
pub mod ros;
pub mod rt;
pub mod sim;
pub mod tune;
pub mod view;
