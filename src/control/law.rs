//! The computed-torque (inverse-dynamics) law (paper eqs. 10–15):
//!
//! u = D(q) a_q + C(q, q̇) q̇ + G(q),  a_q = q̈_d − K_P e − K_D ė,  e = q − q_d.
//!
//! With a perfect model the closed loop obeys ë + K_D ė + K_P e = 0 per joint.
//! (Eq. 13 swaps K0 and K1 against eq. 14; this is the consistent form.)

use nalgebra::Vector3;

use crate::model::Dynamics;

/// Outer-loop acceleration a_q = q̈_d − K_P e − K_D ė (per joint, element-wise gains).
#[inline]
pub fn outer_loop(
    qdd_ref: &Vector3<f64>,
    kp: &Vector3<f64>,
    kd: &Vector3<f64>,
    e: &Vector3<f64>,
    ed: &Vector3<f64>,
) -> Vector3<f64> {
    qdd_ref - kp.component_mul(e) - kd.component_mul(ed)
}

/// u = D(q) a_q + C(q, q̇) q̇ + G(q) with the controller's own model.
#[inline]
pub fn computed_torque(model: &Dynamics, q: &Vector3<f64>, qd: &Vector3<f64>, a_q: &Vector3<f64>) -> Vector3<f64> {
    model.inverse(q, qd, a_q)
}

/// Clamp u element-wise to ±limit; returns the clamped vector and which joints bound.
#[inline]
pub fn saturate(u: &Vector3<f64>, limit: &Vector3<f64>) -> (Vector3<f64>, [bool; 3]) {
    let mut out = *u;
    let mut hit = [false; 3];
    for i in 0..3 {
        if out[i] > limit[i] {
            out[i] = limit[i];
            hit[i] = true;
        } else if out[i] < -limit[i] {
            out[i] = -limit[i];
            hit[i] = true;
        }
    }
    (out, hit)
}
