//! Identification of the arm's dynamic parameters from recorded motion, and the excitation
//! that makes them identifiable. Pure (no I/O, no clocks): samples come in, estimates go out.
//!
//! * [`filter`]: zero-phase Butterworth low-pass (forward–backward biquads, `biquad` crate)
//!   and central differences;
//! * [`lsq`]: least squares with bounds θ_k ≥ 0 (Lawson–Hanson active set), weighted per
//!   joint, with standard errors, condition number, residuals and R²;
//! * [`identify`]: from (q, q̇, τ) samples to θ̂_id = (J_a, h, μ, m_lift, m_rad, F_v, F_c)
//!   with the regressor of [`crate::control::regressor::id_regressor`];
//! * [`excite`]: finite Fourier series excitation with minimal regressor condition number.
//!
//! **What is identifiable.** The motion excites θ_id only: the rigid-body dynamics of the RPP
//! arm depend on the links through five sums (module doc of [`crate::control::regressor`]).
//! The column's mass m1 never enters (it neither lifts nor swings; it is carried by the base),
//! only ΣI_zz + m3 c3² (J_a) of the three links' inertias enters, m2 appears only within
//! m_lift = m2 + m3 (+ payload), and the paper's I_yy and I_zz only as I_yy + 2 I_zz. The
//! identified model is therefore written as the lumped `identified:` block of a model file,
//! not as link masses; c3 = h / μ and J0 = J_a − h² / μ follow from it.

pub mod excite;
pub mod filter;
pub mod identify;
pub mod lsq;

/// Why identification or excitation design was refused; every message says what to change.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum IdentError {
    #[error("not enough data: {0}")]
    TooLittleData(String),
    #[error("too little excitation: the scaled regressor's condition number is {condition:.3e} (limit {limit:.3e}); parameters without excitation: {weak}. Record a richer motion (rpp_tune excite) or raise --max-condition")]
    TooLittleExcitation { condition: f64, limit: f64, weak: String },
    #[error("saturated commands: {0}")]
    Saturated(String),
    #[error("bad samples: {0}")]
    BadSamples(String),
    #[error("filter: {0}")]
    Filter(String),
    #[error("physically inconsistent estimate: {0}")]
    Inconsistent(String),
    #[error("excitation: {0}")]
    Excitation(String),
}
