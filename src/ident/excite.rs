//! Excitation trajectories for identification: a finite Fourier series per joint
//!
//! q_i(t) = c_i + Σ_{l=1..H} (A_il sin(l ω t) + B_il cos(l ω t)),  ω = 2π f_f,
//!
//! periodic with 1/f_f. It starts (and, over whole periods, ends) at rest: q̇_i(0) =
//! ω Σ l A_il = 0 and q̈_i(0) = −ω² Σ l² B_il = 0 fix A_i1 = −Σ_{l≥2} l A_il and
//! B_i1 = −Σ_{l≥2} l² B_il, so the free coefficients are A_il, B_il for l = 2..H. The offset
//! c_i centres the motion between the joint limits. The coefficients minimise the
//! column-scaled condition number of the stacked identification regressor Y_id over one
//! period (the measure [`super::lsq`] reports), by the project's PSO, subject to (as
//! penalties): positions inside the limits less `position_margin` of the range, |q̇| ≤
//! `velocity_fraction` of the limit, and the model's effort |τ(q, q̇, q̈)| ≤ `effort_fraction`
//! of the actuator limit (room for feedback and model error).

use nalgebra::{DMatrix, Vector3};

use super::identify::id_rows;
use super::lsq::NormalEquations;
use super::IdentError;
use crate::control::regressor::N_ID;
use crate::model::{Dynamics, Limits};
use crate::tune::pso::{minimize, FnObserver, Problem, PsoConfig};

/// Settings of [`design`].
#[derive(Clone, Debug, PartialEq)]
pub struct ExciteConfig {
    /// f_f (Hz).
    pub fundamental_hz: f64,
    /// H ≥ 2.
    pub harmonics: usize,
    /// Whole periods are used: the duration is rounded to a multiple of 1/f_f.
    pub duration_s: f64,
    pub position_margin: f64,
    pub velocity_fraction: f64,
    pub effort_fraction: f64,
    /// Points per period the condition number is evaluated on.
    pub eval_points: usize,
    pub seed: u64,
    pub particles: usize,
    pub iterations: usize,
}

impl Default for ExciteConfig {
    fn default() -> Self {
        Self {
            fundamental_hz: 0.1,
            harmonics: 5,
            duration_s: 20.0,
            position_margin: 0.05,
            velocity_fraction: 0.8,
            effort_fraction: 0.5,
            eval_points: 250,
            seed: 1,
            particles: 30,
            iterations: 150,
        }
    }
}

/// A designed excitation.
#[derive(Clone, Debug, PartialEq)]
pub struct Excitation {
    pub fundamental_hz: f64,
    /// A[i][l], B[i][l] for l = 0..H (harmonic l + 1).
    pub a: [Vec<f64>; 3],
    pub b: [Vec<f64>; 3],
    pub offset: Vector3<f64>,
    pub duration_s: f64,
    /// Column-scaled condition number of Y_id over one period.
    pub condition: f64,
    /// Smallest margins over the motion: to the position limits (fraction of the range), to
    /// the velocity limit and to the effort limit (fractions of the limit), per joint.
    pub position_margin: Vector3<f64>,
    pub velocity_margin: Vector3<f64>,
    pub effort_margin: Vector3<f64>,
}

impl Excitation {
    /// (q, q̇, q̈) at time t (s).
    pub fn sample(&self, t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let w = 2.0 * std::f64::consts::PI * self.fundamental_hz;
        let (mut q, mut qd, mut qdd) = (self.offset, Vector3::zeros(), Vector3::zeros());
        for i in 0..3 {
            for l in 0..self.a[i].len() {
                let lw = (l + 1) as f64 * w;
                let (s, c) = (lw * t).sin_cos();
                let (a, b) = (self.a[i][l], self.b[i][l]);
                q[i] += a * s + b * c;
                qd[i] += lw * (a * c - b * s);
                qdd[i] -= lw * lw * (a * s + b * c);
            }
        }
        (q, qd, qdd)
    }
}

fn coefficients(x: &[f64], h: usize) -> ([Vec<f64>; 3], [Vec<f64>; 3]) {
    let per = 2 * (h - 1);
    let mut a: [Vec<f64>; 3] = Default::default();
    let mut b: [Vec<f64>; 3] = Default::default();
    for i in 0..3 {
        let v = &x[i * per..(i + 1) * per];
        let mut ai = vec![0.0; h];
        let mut bi = vec![0.0; h];
        for l in 1..h {
            ai[l] = v[l - 1];
            bi[l] = v[h - 1 + l - 1];
        }
        ai[0] = -(1..h).map(|l| (l + 1) as f64 * ai[l]).sum::<f64>();
        bi[0] = -(1..h).map(|l| ((l + 1) * (l + 1)) as f64 * bi[l]).sum::<f64>();
        a[i] = ai;
        b[i] = bi;
    }
    (a, b)
}

struct Design<'a> {
    model: &'a Dynamics,
    limits: &'a Limits,
    cfg: &'a ExciteConfig,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl Design<'_> {
    /// The excitation of x with its offset centred, its condition number and margins.
    fn evaluate(&self, x: &[f64]) -> Excitation {
        let (a, b) = coefficients(x, self.cfg.harmonics);
        let mut e = Excitation {
            fundamental_hz: self.cfg.fundamental_hz,
            a,
            b,
            offset: Vector3::zeros(),
            duration_s: 0.0,
            condition: f64::INFINITY,
            position_margin: Vector3::zeros(),
            velocity_margin: Vector3::zeros(),
            effort_margin: Vector3::zeros(),
        };
        let n = self.cfg.eval_points;
        let period = 1.0 / self.cfg.fundamental_hz;
        let samples: Vec<_> = (0..n).map(|k| e.sample(period * k as f64 / n as f64)).collect();
        let (mut lo, mut hi) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
        for (q, _, _) in &samples {
            lo = lo.inf(q);
            hi = hi.sup(q);
        }
        let (pmin, pmax) = (self.limits.position_min, self.limits.position_max);
        e.offset = (pmin + pmax) * 0.5 - (lo + hi) * 0.5;
        let range = pmax - pmin;
        let mut ne = NormalEquations::new(N_ID);
        let mut vmax: Vector3<f64> = Vector3::zeros();
        let mut tmax: Vector3<f64> = Vector3::zeros();
        for (q, qd, qdd) in &samples {
            let q = q + e.offset;
            ne.add(
                &id_rows(&q, qd, qdd, self.model.g, &self.model.friction.epsilon),
                &[0.0; 3],
            );
            vmax = vmax.sup(&qd.abs());
            tmax = tmax.sup(&self.model.inverse(&q, qd, qdd).abs());
        }
        let a = {
            // the normal matrix of the unit-weight stack, read back through a solve-free path
            let mut m = DMatrix::zeros(N_ID, N_ID);
            ne.normal_matrix_into(&mut m);
            m
        };
        e.condition = NormalEquations::condition(&a).0;
        for i in 0..3 {
            e.position_margin[i] = (range[i] - (hi[i] - lo[i])) * 0.5 / range[i];
            e.velocity_margin[i] = 1.0 - vmax[i] / self.limits.velocity_max[i];
            e.effort_margin[i] = 1.0 - tmax[i] / self.limits.effort_max[i];
        }
        e
    }

    fn penalty(&self, e: &Excitation) -> f64 {
        let c = self.cfg;
        let mut p = 0.0;
        for i in 0..3 {
            p += (c.position_margin - e.position_margin[i]).max(0.0) * 10.0;
            p += ((1.0 - c.velocity_fraction) - e.velocity_margin[i]).max(0.0) * 10.0;
            p += ((1.0 - c.effort_fraction) - e.effort_margin[i]).max(0.0) * 10.0;
        }
        p
    }
}

impl Problem for Design<'_> {
    fn dim(&self) -> usize {
        self.lower.len()
    }
    fn lower(&self) -> &[f64] {
        &self.lower
    }
    fn upper(&self) -> &[f64] {
        &self.upper
    }
    fn cost(&self, x: &[f64]) -> f64 {
        let e = self.evaluate(x);
        let p = self.penalty(&e);
        if e.condition.is_finite() {
            e.condition.log10() + 100.0 * p
        } else {
            1e6 + 100.0 * p
        }
    }
}

/// Design an excitation for `model` within `limits` (see the module doc). Refuses when no
/// feasible one is found (the margins say which limit binds).
pub fn design(model: &Dynamics, limits: &Limits, cfg: &ExciteConfig) -> Result<Excitation, IdentError> {
    if !(cfg.fundamental_hz.is_finite() && cfg.fundamental_hz > 0.0) {
        return Err(IdentError::Excitation(format!(
            "fundamental {} Hz must be > 0",
            cfg.fundamental_hz
        )));
    }
    if cfg.harmonics < 2 {
        return Err(IdentError::Excitation(format!(
            "{} harmonics: need at least 2",
            cfg.harmonics
        )));
    }
    let period = 1.0 / cfg.fundamental_hz;
    let periods = (cfg.duration_s / period).round().max(1.0);
    let h = cfg.harmonics;
    let w = 2.0 * std::f64::consts::PI * cfg.fundamental_hz;
    let mut lower = Vec::new();
    let mut upper = Vec::new();
    for i in 0..3 {
        let range = limits.position_max[i] - limits.position_min[i];
        for part in 0..2 {
            for l in 2..=h {
                // amplitudes: a share of the range, and of the velocity limit at that harmonic
                let lim = (0.25 * range / h as f64).min(limits.velocity_max[i] / (l as f64 * w) / h as f64);
                let lim = if part == 1 { lim / l as f64 } else { lim };
                lower.push(-lim);
                upper.push(lim);
            }
        }
    }
    let d = Design {
        model,
        limits,
        cfg,
        lower,
        upper,
    };
    let mut pso = PsoConfig::spso2011(cfg.seed);
    pso.particles = cfg.particles;
    pso.max_iterations = cfg.iterations;
    let r = minimize(&d, &pso, &mut FnObserver(|_: &_, _: &[f64]| {}))
        .map_err(|e| IdentError::Excitation(e.to_string()))?;
    let mut e = d.evaluate(&r.best_x);
    e.duration_s = periods * period;
    if d.penalty(&e) > 0.0 {
        return Err(IdentError::Excitation(format!(
            "no excitation inside the limits was found: margins position {:?}, velocity {:?}, effort {:?} (need ≥ {}, {}, {})",
            e.position_margin.as_slice(),
            e.velocity_margin.as_slice(),
            e.effort_margin.as_slice(),
            cfg.position_margin,
            1.0 - cfg.velocity_fraction,
            1.0 - cfg.effort_fraction
        )));
    }
    Ok(e)
}

impl crate::sim::ReferenceSource for Excitation {
    /// The series for 0 ≤ t ≤ duration, then holding its end point (at rest).
    fn reference(&self, t: f64) -> crate::control::Reference {
        let (position, velocity, acceleration) = self.sample(t.clamp(0.0, self.duration_s));
        if t > self.duration_s {
            return crate::control::Reference::hold(position);
        }
        crate::control::Reference {
            position,
            velocity,
            acceleration,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ModelParams;

    #[test]
    fn the_series_starts_and_ends_at_rest_and_the_design_respects_every_limit() {
        let p = ModelParams::preset("physical").unwrap();
        let cfg = ExciteConfig {
            particles: 12,
            iterations: 25,
            eval_points: 120,
            ..Default::default()
        };
        let e = design(&p.dynamics(), &p.limits(), &cfg).unwrap();
        assert_eq!(e.duration_s, 20.0);
        for t in [0.0, 10.0, 20.0] {
            let (_, qd, qdd) = e.sample(t);
            assert!(
                qd.amax() < 1e-12 && qdd.amax() < 1e-12,
                "not at rest at {t}: {qd} {qdd}"
            );
        }
        // dense check of the limits, independent of the design's own sampling
        let l = p.limits();
        let d = p.dynamics();
        for k in 0..=20_000 {
            let (q, qd, qdd) = e.sample(k as f64 * 1e-3);
            for i in 0..3 {
                let range = l.position_max[i] - l.position_min[i];
                assert!(
                    q[i] >= l.position_min[i] + 0.04 * range && q[i] <= l.position_max[i] - 0.04 * range,
                    "q{i} {}",
                    q[i]
                );
                assert!(qd[i].abs() <= 0.81 * l.velocity_max[i]);
                assert!(d.inverse(&q, &qd, &qdd)[i].abs() <= 0.51 * l.effort_max[i]);
            }
        }
        assert!(
            e.condition.is_finite() && e.condition < DEFAULT_LIMIT,
            "condition {}",
            e.condition
        );
    }

    const DEFAULT_LIMIT: f64 = super::super::identify::DEFAULT_MAX_CONDITION;
}
