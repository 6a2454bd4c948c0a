//! From recorded samples to the identified parameters θ̂_id (see [`super`] for what is
//! identifiable).
//!
//! Each contiguous segment of samples k = 0..n at rate f_s holds the measured q_k, q̇_k and
//! the effort τ_k the actuators held over [t_k, t_{k+1}) (zero-order hold: the command that
//! answers state k). The pipeline, per segment:
//!
//! 1. q and q̇ low-passed zero-phase at the *derivative* cut-off f_d (default f_s / 10: the
//!    arm's motion is far below it, sensor noise mostly above), q̈ = central difference of
//!    the filtered q̇;
//! 2. τ at t_k as the hold's mean around it, ½ (τ_{k−1} + τ_k) (the central difference
//!    spans both holds);
//! 3. the regressor Y_id(q, q̇, q̈) row by row, then every entry of Y and τ low-passed again
//!    at the *fit* cut-off f_c (default f_s / 50) — "parallel filtering": the same linear
//!    filter on both sides keeps F(Y) θ = F(τ) exact while it removes the noise of q̈ and the
//!    effort's feedback noise;
//! 4. the first and last 3 / f_c s dropped (filter ends), and samples near a saturated
//!    command (the plant got less than the command) or an end stop (it got more) left out;
//! 5. the weighted bounded least squares of [`super::lsq`] (masses, inertias and friction
//!    ≥ 0), refused above `max_condition`.
//!
//! With `exact` samples (q̈ given, nothing filtered) step 5 runs on the samples as they are.

use nalgebra::Vector3;

use super::filter::{derivative, ZeroPhaseLowPass};
use super::lsq::{Fit, NormalEquations};
use super::IdentError;
use crate::control::regressor::{dynamics_of_id, id_regressor, IdTheta, ID_FRICTION, ID_NAMES, ID_NONNEGATIVE, N_ID};
use crate::model::Dynamics;

/// One contiguous, uniformly sampled segment.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Segment {
    pub q: Vec<Vector3<f64>>,
    /// Measured joint velocities.
    pub qd: Vec<Vector3<f64>>,
    /// τ_k: the effort held from sample k to k + 1.
    pub tau: Vec<Vector3<f64>>,
}

/// Settings of [`identify`].
#[derive(Clone, Debug, PartialEq)]
pub struct IdentifyConfig {
    /// Sample rate f_s (Hz).
    pub rate_hz: f64,
    /// g (m/s²), known.
    pub g: f64,
    /// ε of the smooth Coulomb term (known, as the model uses it).
    pub epsilon: [f64; 3],
    /// f_c (Hz) of the fit filter; `None` = f_s / 50; `Some(0)` = no filtering at all.
    pub cutoff_hz: Option<f64>,
    /// f_d (Hz) of the derivative filter; `None` = f_s / 10.
    pub derivative_cutoff_hz: Option<f64>,
    /// Refuse above this column-scaled condition number.
    pub max_condition: f64,
    /// The actuators' limits: a command at ±limit is saturated.
    pub effort_max: Vector3<f64>,
    /// Refuse when more than this fraction of the commands is saturated.
    pub max_saturated_fraction: f64,
    /// The joints' position limits: samples at an end stop (where the plant feels a force the
    /// model does not have) are left out like saturated ones.
    pub position_min: Vector3<f64>,
    pub position_max: Vector3<f64>,
}

impl IdentifyConfig {
    /// Defaults for data at `rate_hz` from an arm with these limits.
    pub fn new(rate_hz: f64, g: f64, limits: &crate::model::Limits) -> Self {
        Self {
            position_min: limits.position_min,
            position_max: limits.position_max,
            rate_hz,
            g,
            epsilon: [crate::model::friction::DEFAULT_EPSILON; 3],
            cutoff_hz: None,
            derivative_cutoff_hz: None,
            max_condition: DEFAULT_MAX_CONDITION,
            effort_max: limits.effort_max,
            max_saturated_fraction: 0.01,
        }
    }

    /// The fit cut-off in use (0 = none).
    pub fn fit_cutoff(&self) -> f64 {
        self.cutoff_hz.unwrap_or(self.rate_hz / 50.0)
    }
}

/// Default limit on the column-scaled condition number.
pub const DEFAULT_MAX_CONDITION: f64 = 200.0;

/// The identified model.
#[derive(Clone, Debug, PartialEq)]
pub struct Identification {
    pub theta: IdTheta,
    pub fit: Fit,
    /// The model these parameters make (c3 = h/μ, J0 = J_a − h²/μ), with friction.
    pub dynamics: Dynamics,
    /// Samples left out near saturated commands or end stops.
    pub saturated: usize,
    pub cutoff_hz: f64,
    pub derivative_cutoff_hz: f64,
}

/// Exact samples: q, q̇, q̈ and τ at the same instant (synthetic data, no filtering).
pub fn identify_exact(
    samples: impl IntoIterator<Item = (Vector3<f64>, Vector3<f64>, Vector3<f64>, Vector3<f64>)>,
    g: f64,
    epsilon: [f64; 3],
    max_condition: f64,
) -> Result<Identification, IdentError> {
    let mut ne = NormalEquations::new(N_ID);
    for (q, qd, qdd, tau) in samples {
        add(&mut ne, &id_rows(&q, &qd, &qdd, g, &epsilon), &tau)?;
    }
    finish(&ne, g, epsilon, max_condition, 1.0, 0, 0.0, 0.0)
}

/// The rows of Y_id(q, q̇, q̈) in the fixed-width form [`NormalEquations::add`] takes.
pub fn id_rows(q: &Vector3<f64>, qd: &Vector3<f64>, qdd: &Vector3<f64>, g: f64, eps: &[f64; 3]) -> [[f64; 16]; 3] {
    let y = id_regressor(q, qd, qdd, g, eps);
    std::array::from_fn(|r| {
        let mut row = [0.0; 16];
        for (c, v) in row.iter_mut().take(N_ID).enumerate() {
            *v = y[(r, c)];
        }
        row
    })
}

fn add(ne: &mut NormalEquations, y: &[[f64; 16]; 3], tau: &Vector3<f64>) -> Result<(), IdentError> {
    if y.iter().flatten().chain(tau.iter()).any(|v| !v.is_finite()) {
        return Err(IdentError::BadSamples(format!(
            "sample {} has a non-finite value",
            ne.samples
        )));
    }
    ne.add(y, &[tau[0], tau[1], tau[2]]);
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn finish(
    ne: &NormalEquations,
    g: f64,
    epsilon: [f64; 3],
    max_condition: f64,
    correlation: f64,
    saturated: usize,
    cutoff_hz: f64,
    derivative_cutoff_hz: f64,
) -> Result<Identification, IdentError> {
    let fit = ne.solve(&ID_NONNEGATIVE, max_condition, correlation, &ID_NAMES)?;
    let theta = IdTheta::from_iterator(fit.theta.iter().copied());
    let (ja, h, mu) = (theta[0], theta[1], theta[2]);
    if mu <= 0.0 {
        return Err(IdentError::Inconsistent(format!(
            "mu_kg = {mu}: no mass swings with the reach, so c3 = h/μ is undefined"
        )));
    }
    if theta[3] <= 0.0 || theta[4] <= 0.0 {
        return Err(IdentError::Inconsistent(format!(
            "m_lift_kg = {}, m_rad_kg = {}: both must be > 0",
            theta[3], theta[4]
        )));
    }
    let j0 = ja - h * h / mu;
    if j0 < 0.0 {
        return Err(IdentError::Inconsistent(format!(
            "J0 = J_a − h²/μ = {ja} − {h}²/{mu} = {j0} < 0"
        )));
    }
    debug_assert_eq!(ID_FRICTION, 5);
    Ok(Identification {
        dynamics: dynamics_of_id(&theta, g, epsilon),
        theta,
        fit,
        saturated,
        cutoff_hz,
        derivative_cutoff_hz,
    })
}

/// Samples left out of the fit: within `w` samples of an effort at its limit (counted per
/// joint in `sat_per_joint`) or a position at an end stop — there the plant did not feel
/// what was commanded.
fn excluded_samples(seg: &Segment, cfg: &IdentifyConfig, w: usize, sat_per_joint: &mut [usize; 3]) -> Vec<bool> {
    let n = seg.q.len();
    let mut excluded = vec![false; n];
    for k in 0..n {
        let mut out = false;
        for (j, sat) in sat_per_joint.iter_mut().enumerate() {
            if seg.tau[k][j].abs() >= cfg.effort_max[j] * (1.0 - 1e-9) {
                *sat += 1;
                out = true;
            }
            let tol = 1e-9 * (cfg.position_max[j] - cfg.position_min[j]);
            if seg.q[k][j] <= cfg.position_min[j] + tol || seg.q[k][j] >= cfg.position_max[j] - tol {
                out = true;
            }
        }
        if out {
            for e in excluded.iter_mut().take((k + w + 1).min(n)).skip(k.saturating_sub(w)) {
                *e = true;
            }
        }
    }
    excluded
}

/// One column of samples per joint.
type Columns3 = [Vec<f64>; 3];

/// Per joint: q and q̇ through the derivative low-pass `der_lp` (zero phase; none: as
/// recorded), and q̈ = d(q̇)/dt of the filtered q̇ (rad, m; /s; /s²).
fn smoothed_states(seg: &Segment, der_lp: Option<&ZeroPhaseLowPass>, dt: f64) -> (Columns3, Columns3, Columns3) {
    let n = seg.q.len();
    let col = |f: &dyn Fn(usize) -> f64| -> Vec<f64> { (0..n).map(f).collect() };
    let mut q = [vec![], vec![], vec![]];
    let mut qd = [vec![], vec![], vec![]];
    let mut qdd = [vec![], vec![], vec![]];
    for j in 0..3 {
        let (qj, qdj) = (col(&|k| seg.q[k][j]), col(&|k| seg.qd[k][j]));
        let (qf, qdf) = match der_lp {
            Some(lp) => (lp.apply(&qj), lp.apply(&qdj)),
            None => (qj, qdj),
        };
        qdd[j] = derivative(&qdf, dt);
        q[j] = qf;
        qd[j] = qdf;
    }
    (q, qd, qdd)
}

/// The regressor Y (3 × `N_ID` entries, row-major) and τ as columns over t_k, k = 1..n−1 (τ
/// as the mean of the two holds around t_k, so k − 1 is needed), each through the fit
/// low-pass `fit_lp` when there is one (an all-zero column stays as it is).
fn regressor_columns(
    seg: &Segment,
    cfg: &IdentifyConfig,
    (q, qd, qdd): (&Columns3, &Columns3, &Columns3),
    fit_lp: Option<&ZeroPhaseLowPass>,
) -> Vec<Vec<f64>> {
    let n = seg.q.len();
    let mut cols: Vec<Vec<f64>> = (0..3 * N_ID + 3).map(|_| Vec::with_capacity(n - 1)).collect();
    for k in 1..n {
        let v = |a: &Columns3| Vector3::new(a[0][k], a[1][k], a[2][k]);
        let y = id_regressor(&v(q), &v(qd), &v(qdd), cfg.g, &cfg.epsilon);
        for r in 0..3 {
            for c in 0..N_ID {
                cols[r * N_ID + c].push(y[(r, c)]);
            }
            cols[3 * N_ID + r].push(0.5 * (seg.tau[k - 1][r] + seg.tau[k][r]));
        }
    }
    if let Some(lp) = fit_lp {
        for c in cols.iter_mut() {
            if c.iter().any(|v| *v != 0.0) {
                *c = lp.apply(c);
            }
        }
    }
    cols
}

/// Identify from recorded segments (see the module doc).
pub fn identify(segments: &[Segment], cfg: &IdentifyConfig) -> Result<Identification, IdentError> {
    let fs = cfg.rate_hz;
    if !(fs.is_finite() && fs > 0.0) {
        return Err(IdentError::BadSamples(format!("sample rate {fs} Hz")));
    }
    let dt = 1.0 / fs;
    let fc = cfg.fit_cutoff();
    let fd = cfg.derivative_cutoff_hz.unwrap_or(fs / 10.0);
    let filtering = fc > 0.0;
    let fit_lp = filtering.then(|| ZeroPhaseLowPass::new(fs, fc)).transpose()?;
    let der_lp = filtering.then(|| ZeroPhaseLowPass::new(fs, fd)).transpose()?;
    let trim = if filtering { (3.0 * fs / fc).ceil() as usize } else { 1 };
    let mut ne = NormalEquations::new(N_ID);
    let (mut total, mut saturated) = (0usize, 0usize);
    let mut sat_per_joint = [0usize; 3];
    for seg in segments {
        let n = seg.q.len();
        if seg.qd.len() != n || seg.tau.len() != n {
            return Err(IdentError::BadSamples(format!(
                "a segment has {} positions, {} velocities, {} efforts",
                n,
                seg.qd.len(),
                seg.tau.len()
            )));
        }
        total += n;
        if n < 2 * trim + 3 {
            continue;
        }
        // saturation: the plant got less than the command around these samples
        let w = if filtering { (fs / fc).ceil() as usize } else { 1 };
        let excluded = excluded_samples(seg, cfg, w, &mut sat_per_joint);
        let (q, qd, qdd) = smoothed_states(seg, der_lp.as_ref(), dt);
        let m = n - 1;
        let cols = regressor_columns(seg, cfg, (&q, &qd, &qdd), fit_lp.as_ref());
        #[allow(clippy::needless_range_loop)]
        for i in trim..m.saturating_sub(trim) {
            let k = i + 1;
            if excluded[k] || excluded[k - 1] {
                saturated += 1;
                continue;
            }
            let rows: [[f64; 16]; 3] =
                std::array::from_fn(|r| std::array::from_fn(|c| if c < N_ID { cols[r * N_ID + c][i] } else { 0.0 }));
            let tau = Vector3::new(cols[3 * N_ID][i], cols[3 * N_ID + 1][i], cols[3 * N_ID + 2][i]);
            add(&mut ne, &rows, &tau)?;
        }
    }
    let worst = (0..3).max_by_key(|j| sat_per_joint[*j]).unwrap_or(0);
    if total > 0 && sat_per_joint[worst] as f64 > cfg.max_saturated_fraction * total as f64 {
        return Err(IdentError::Saturated(format!(
            "{} of {} commands on joint {} are at the effort limit ±{}: the plant did not get what was commanded; re-record with a gentler excitation (rpp_tune excite --effort-fraction)",
            sat_per_joint[worst], total, worst + 1, cfg.effort_max[worst]
        )));
    }
    if ne.samples < 10 * N_ID {
        return Err(IdentError::TooLittleData(format!(
            "{} usable samples of {total} (segments shorter than 2 × {} filter-edge samples are skipped)",
            ne.samples, trim
        )));
    }
    let correlation = if filtering { (fs / (2.0 * fc)).sqrt() } else { 1.0 };
    finish(
        &ne,
        cfg.g,
        cfg.epsilon,
        cfg.max_condition,
        correlation,
        saturated,
        fc,
        if filtering { fd } else { 0.0 },
    )
}
