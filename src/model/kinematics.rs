//! Kinematics of the RPP arm with *standard* Denavit–Hartenberg parameters
//! (Mahmoodabadi & Ziaei 2019, eqs. 1–3, Table 1 read as standard DH):
//!
//! T_i = Rot_z(θ_i) · Trans_z(d_i) · Trans_x(a_i) · Rot_x(α_i), rows
//! (θ1*, d1, 0, 0), (0, d2*, 0, −π/2), (0, d3*, 0, 0).
//!
//! End effector p = (−d3 sin θ1, d3 cos θ1, d1 + d2) and
//! R = [[c1, 0, −s1], [s1, 0, c1], [0, −1, 0]] (eq. 3 prints +s1 in row 1, column 3: a
//! typo, that matrix is not orthonormal).

use nalgebra::{Matrix3, Matrix4, Matrix6x3, Vector3};

use super::params::Limits;

/// One standard DH transform Rot_z(θ) Trans_z(d) Trans_x(a) Rot_x(α) (eq. 2).
pub fn dh_transform(theta: f64, d: f64, a: f64, alpha: f64) -> Matrix4<f64> {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    Matrix4::new(
        ct,
        -st * ca,
        st * sa,
        a * ct, //
        st,
        ct * ca,
        -ct * sa,
        a * st, //
        0.0,
        sa,
        ca,
        d, //
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// The DH rows (θ, d, a, α) of the arm at joint position q = (θ1, d2, d3).
pub fn dh_rows(base_height_m: f64, q: &Vector3<f64>) -> [(f64, f64, f64, f64); 3] {
    [
        (q[0], base_height_m, 0.0, 0.0),
        (0.0, q[1], 0.0, -std::f64::consts::FRAC_PI_2),
        (0.0, q[2], 0.0, 0.0),
    ]
}

/// Forward kinematics in closed form: the 4×4 pose of the tool frame in the base frame.
pub fn forward(base_height_m: f64, q: &Vector3<f64>) -> Matrix4<f64> {
    let (s1, c1) = q[0].sin_cos();
    let d3 = q[2];
    Matrix4::new(
        c1,
        0.0,
        -s1,
        -d3 * s1, //
        s1,
        0.0,
        c1,
        d3 * c1, //
        0.0,
        -1.0,
        0.0,
        base_height_m + q[1], //
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// Tool position p (m).
pub fn position(base_height_m: f64, q: &Vector3<f64>) -> Vector3<f64> {
    let (s1, c1) = q[0].sin_cos();
    Vector3::new(-q[2] * s1, q[2] * c1, base_height_m + q[1])
}

/// Rotation part of the tool pose.
pub fn rotation(q: &Vector3<f64>) -> Matrix3<f64> {
    let (s1, c1) = q[0].sin_cos();
    Matrix3::new(c1, 0.0, -s1, s1, 0.0, c1, 0.0, -1.0, 0.0)
}

/// Geometric Jacobian (6×3): rows 0–2 linear velocity J_v = ∂p/∂q
/// = [[−d3 c1, 0, −s1], [−d3 s1, 0, c1], [0, 1, 0]], rows 3–5 angular velocity
/// J_ω = [z0, 0, 0] with z0 = (0, 0, 1) (prismatic joints add no rotation).
pub fn jacobian(q: &Vector3<f64>) -> Matrix6x3<f64> {
    let (s1, c1) = q[0].sin_cos();
    let d3 = q[2];
    let mut j = Matrix6x3::zeros();
    j[(0, 0)] = -d3 * c1;
    j[(1, 0)] = -d3 * s1;
    j[(0, 2)] = -s1;
    j[(1, 2)] = c1;
    j[(2, 1)] = 1.0;
    j[(5, 0)] = 1.0;
    j
}

/// Why a Cartesian target has no joint solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    #[error("target ({0}, {1}, {2}) is not finite")]
    NotFinite(f64, f64, f64),
    #[error("target needs joint `{joint}` = {value:.6}, outside its limits [{min}, {max}]")]
    OutsideLimits {
        joint: usize,
        value: f64,
        min: f64,
        max: f64,
    },
}

/// Closed-form inverse kinematics of the tool position: θ1 = atan2(−x, y),
/// d3 = √(x² + y²), d2 = z − d1; refused when a joint would leave its limits. On the
/// axis (x = y = 0) θ1 is free and 0 is returned, so d3 = 0 (normally below its limit).
pub fn inverse(base_height_m: f64, p: &Vector3<f64>, limits: &Limits) -> Result<Vector3<f64>, IkError> {
    if !(p[0].is_finite() && p[1].is_finite() && p[2].is_finite()) {
        return Err(IkError::NotFinite(p[0], p[1], p[2]));
    }
    let q = Vector3::new((-p[0]).atan2(p[1]), p[2] - base_height_m, p[0].hypot(p[1]));
    for i in 0..3 {
        if q[i] < limits.position_min[i] || q[i] > limits.position_max[i] {
            return Err(IkError::OutsideLimits {
                joint: i,
                value: q[i],
                min: limits.position_min[i],
                max: limits.position_max[i],
            });
        }
    }
    Ok(q)
}
