//! Evaluation of a gain file under a scenario (the code path of `rpp_tune evaluate`,
//! `rpp_tune compare` and the shipped-gains regression test): the scenario options
//! (payload, mass scale, disturbance, noise, the path), one closed-loop episode, and the
//! adaptive mode's estimates against the truth. Pure (no I/O).

use nalgebra::Vector3;
use serde::Serialize;

use crate::control::regressor::{idx, theta_of, THETA_NAMES};
use crate::control::trajectory::{Knot, Trajectory};
use crate::control::{Controller, ControllerConfig, ControllerError, N_THETA};
use crate::gains::GainSet;
use crate::model::{Friction, ModelParams};
use crate::sim::{run_episode_observed, EpisodeMetrics, Plant, Recorder, Scenario, Trace};

/// Duration (s) of one min-jerk segment of the path.
pub const PATH_SEGMENT_S: f64 = 1.0;
/// Time (s) the path holds its final point before the horizon ends (at least).
pub const PATH_FINAL_HOLD_S: f64 = 1.0;

/// The path: back-and-forth minimum-jerk moves (quintic segments of [`PATH_SEGMENT_S`]
/// from rest to rest, the single-point move of [`crate::control::trajectory`] chained)
/// between the scenario's initial position q(0) and its target q_d, ending at q_d and held
/// for at least [`PATH_FINAL_HOLD_S`]: an odd number of segments, as many as fit in the
/// horizon (at most 31). On Table 4 with T = 5 s: q(0) → q_d → q(0) → q_d by t = 3 s, then
/// hold. A horizon shorter than one segment plus the hold gets one move over T / 2.
/// It is the same setpoint `send_setpoint.py --via` would send (knots at rest), and it
/// excites every joint's acceleration (what the adaptive estimates need).
pub fn shipped_path(s: &Scenario) -> Trajectory {
    let (a, b) = (Vector3::from(s.initial_position), s.target_vector());
    let avail = s.duration_s - PATH_FINAL_HOLD_S;
    let (mut n, seg) = if avail >= PATH_SEGMENT_S {
        ((avail / PATH_SEGMENT_S).floor() as usize, PATH_SEGMENT_S)
    } else {
        (1, 0.5 * s.duration_s)
    };
    n = n.min(31);
    if n % 2 == 0 {
        n -= 1;
    }
    let knots: Vec<Knot> = (1..=n)
        .map(|k| Knot {
            time_s: k as f64 * seg,
            position: if k % 2 == 1 { b } else { a },
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
        })
        .collect();
    let mut t = Trajectory::from_points(&knots).expect("at most 31 increasing knots");
    t.activate(&a);
    t
}

/// Scenario options on top of a base scenario (Table 4's step by default). Every value is
/// checked by [`ScenarioSpec::validate`], whose messages name the `rpp_tune` flag.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScenarioSpec {
    /// Unknown point payload at the tool point (kg), `--payload`.
    pub payload_kg: f64,
    /// The plant's masses and J0 times this (the controller's model unchanged), `--mass-scale`.
    pub mass_scale: f64,
    /// Constant generalized force (N·m, N, N) from `disturbance_start_s`, `--disturbance`.
    pub disturbance: [f64; 3],
    /// `--disturbance-start` (s).
    pub disturbance_start_s: f64,
    /// White noise std on every joint's position (rad, m) and velocity (rad/s, m/s), `--noise`.
    pub noise_position_std: f64,
    pub noise_velocity_std: f64,
    /// `--noise-seed`.
    pub noise_seed: u64,
    /// Follow [`shipped_path`] instead of the step, `--path`.
    pub path: bool,
    /// The plant's viscous friction F_v (N·m·s/rad, N·s/m, N·s/m), `--friction-viscous`.
    pub friction_viscous: [f64; 3],
    /// The plant's Coulomb friction F_c (N·m, N, N), `--friction-coulomb` (smooth sign
    /// tanh(q̇/ε) with ε = [`crate::model::friction::DEFAULT_EPSILON`]).
    pub friction_coulomb: [f64; 3],
}

impl Default for ScenarioSpec {
    fn default() -> Self {
        Self {
            payload_kg: 0.0,
            mass_scale: 1.0,
            disturbance: [0.0; 3],
            disturbance_start_s: 0.0,
            noise_position_std: 0.0,
            noise_velocity_std: 0.0,
            noise_seed: 0,
            path: false,
            friction_viscous: [0.0; 3],
            friction_coulomb: [0.0; 3],
        }
    }
}

impl ScenarioSpec {
    /// Every value finite and in range; the message names the flag.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.payload_kg.is_finite() && self.payload_kg >= 0.0) {
            return Err(format!("--payload must be finite and >= 0 kg, got {}", self.payload_kg));
        }
        if !(self.mass_scale.is_finite() && self.mass_scale > 0.0) {
            return Err(format!("--mass-scale must be finite and > 0, got {}", self.mass_scale));
        }
        for (i, f) in self.disturbance.iter().enumerate() {
            if !f.is_finite() {
                return Err(format!("--disturbance: component {} = {f} is not finite", i + 1));
            }
        }
        if !(self.disturbance_start_s.is_finite() && self.disturbance_start_s >= 0.0) {
            return Err(format!(
                "--disturbance-start must be finite and >= 0 s, got {}",
                self.disturbance_start_s
            ));
        }
        for (v, what) in [
            (self.noise_position_std, "POS_STD"),
            (self.noise_velocity_std, "VEL_STD"),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("--noise: {what} must be finite and >= 0, got {v}"));
            }
        }
        for (v, flag) in [
            (&self.friction_viscous, "--friction-viscous"),
            (&self.friction_coulomb, "--friction-coulomb"),
        ] {
            for (i, f) in v.iter().enumerate() {
                if !(f.is_finite() && *f >= 0.0) {
                    return Err(format!("{flag}: component {} = {f} must be finite and >= 0", i + 1));
                }
            }
        }
        Ok(())
    }

    /// The plant's friction these options set (`None` when both are zero: the plant keeps
    /// the model's own).
    pub fn friction(&self) -> Option<Friction> {
        (self.friction_viscous != [0.0; 3] || self.friction_coulomb != [0.0; 3]).then_some(Friction {
            viscous: self.friction_viscous,
            coulomb: self.friction_coulomb,
            ..Friction::NONE
        })
    }

    /// A short name: `table4_step`, `path+payload5`, `table4_step+dist(5,20,10)@1` …
    pub fn name(&self, base: &Scenario) -> String {
        let mut n = if self.path {
            "path".to_string()
        } else {
            base.name.clone()
        };
        if self.payload_kg != 0.0 {
            n += &format!("+payload{}", self.payload_kg);
        }
        if self.mass_scale != 1.0 {
            n += &format!("+mass_x{}", self.mass_scale);
        }
        if self.disturbance != [0.0; 3] {
            let d = self.disturbance;
            n += &format!("+dist({},{},{})@{}", d[0], d[1], d[2], self.disturbance_start_s);
        }
        if let Some(f) = self.friction() {
            let (v, c) = (f.viscous, f.coulomb);
            n += &format!("+friction({},{},{};{},{},{})", v[0], v[1], v[2], c[0], c[1], c[2]);
        }
        if self.noise_position_std > 0.0 || self.noise_velocity_std > 0.0 {
            n += &format!(
                "+noise({},{})#{}",
                self.noise_position_std, self.noise_velocity_std, self.noise_seed
            );
        }
        n
    }

    /// A sentence for reports.
    pub fn describe(&self, base: &Scenario) -> String {
        let r = |x: f64| (x * 1e6).round() / 1e6;
        let q = |v: &[f64; 3]| format!("({}°, {} m, {} m)", r(v[0].to_degrees()), r(v[1]), r(v[2]));
        let (q0, qd) = (q(&base.initial_position), q(&base.target));
        let mut parts = vec![if self.path {
            format!("the path (min-jerk moves of {PATH_SEGMENT_S} s back and forth between q(0) = {q0} and q_d = {qd}, then hold)")
        } else {
            format!("the step q(0) = {q0} → q_d = {qd}")
        }];
        parts.push(format!("T = {} s, dt = {} s", base.duration_s, base.dt_s));
        if self.payload_kg != 0.0 {
            parts.push(format!("unknown payload {} kg", self.payload_kg));
        }
        if self.mass_scale != 1.0 {
            parts.push(format!("plant masses x {}", self.mass_scale));
        }
        if self.disturbance != [0.0; 3] {
            parts.push(format!(
                "constant disturbance {:?} (N·m, N, N) from {} s",
                self.disturbance, self.disturbance_start_s
            ));
        }
        if let Some(f) = self.friction() {
            parts.push(format!(
                "plant friction viscous {:?} (N·m·s/rad, N·s/m, N·s/m), Coulomb {:?} (N·m, N, N) with tanh(q̇/{})",
                f.viscous, f.coulomb, f.epsilon[0]
            ));
        }
        if self.noise_position_std > 0.0 || self.noise_velocity_std > 0.0 {
            parts.push(format!(
                "measurement noise std {} (position), {} (velocity), seed {}",
                self.noise_position_std, self.noise_velocity_std, self.noise_seed
            ));
        }
        parts.join("; ")
    }

    /// The scenario: `base` with these options.
    pub fn apply(&self, base: &Scenario) -> Scenario {
        let mut s = base.clone();
        s.name = self.name(base);
        s.plant_payload_kg = self.payload_kg;
        s.plant_mass_scale = self.mass_scale;
        s.disturbance = self.disturbance;
        s.disturbance_start_s = self.disturbance_start_s;
        s.noise_position_std = [self.noise_position_std; 3];
        s.noise_velocity_std = [self.noise_velocity_std; 3];
        s.noise_seed = self.noise_seed;
        if let Some(f) = self.friction() {
            s.plant_friction = Some(f);
        }
        s
    }
}

/// The adaptive mode's estimates at the end of an episode against the model and the truth.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EstimateReport {
    pub names: Vec<String>,
    /// θ of the controller's model (the initial estimate).
    pub model: Vec<f64>,
    /// θ of the plant (biases = − the disturbance acting at the end).
    pub truth: Vec<f64>,
    pub estimate: Vec<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    /// The payload as the estimates see it: θ̂ − θ_model for μ, m_lift, m_rad (kg).
    pub payload_estimate_kg: PayloadEstimate,
    /// The same for the truth (the payload, plus the mass-scale change).
    pub payload_truth_kg: PayloadEstimate,
    /// |estimate − truth| / truth in % (None where the truth is 0).
    pub payload_error_pct: PayloadErrorPct,
}

/// The three mass parameters a tool-point payload moves.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PayloadEstimate {
    pub mu: f64,
    pub m_lift: f64,
    pub m_rad: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PayloadErrorPct {
    pub mu: Option<f64>,
    pub m_lift: Option<f64>,
    pub m_rad: Option<f64>,
}

impl EstimateReport {
    /// The worst of the m_lift and m_rad errors (%), the payload estimate's error.
    pub fn payload_error_worst_pct(&self) -> Option<f64> {
        match (self.payload_error_pct.m_lift, self.payload_error_pct.m_rad) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        }
    }
}

/// One estimate sample over time (adaptive mode).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EstimateSample {
    pub t: f64,
    pub values: [f64; N_THETA],
}

/// The outcome of [`evaluate_gain_set`].
#[derive(Clone, Debug)]
pub struct Evaluation {
    pub scenario: Scenario,
    pub metrics: EpisodeMetrics,
    /// Adaptive mode only.
    pub estimates: Option<EstimateReport>,
    /// Adaptive mode only, every `estimate_every`-th step (empty when 0).
    pub estimate_history: Vec<EstimateSample>,
}

/// θ of the plant of `scenario` given the controller's model (biases = −disturbance).
pub fn true_theta(params: &ModelParams, scenario: &Scenario) -> [f64; N_THETA] {
    let mut t = theta_of(&scenario.plant_dynamics(&params.dynamics()));
    for i in 0..3 {
        t[idx::BIAS + i] = -scenario.disturbance[i];
    }
    t.into()
}

/// Run one episode of `spec` on `base` with the gain set (the controller's model is
/// `params`; the plant is `params` with the scenario's mismatch), saturating at the actuator
/// limits if `saturate`. `recorder` gets every sample; `estimate_every` > 0 keeps the
/// adaptive estimates every that many steps.
pub fn evaluate_gain_set<R: Recorder>(
    params: &ModelParams,
    set: &GainSet,
    base: &Scenario,
    spec: &ScenarioSpec,
    saturate: bool,
    recorder: &mut R,
    estimate_every: usize,
) -> Result<Evaluation, ControllerError> {
    evaluate_gain_set_on(
        params,
        params,
        set,
        base,
        spec,
        None,
        saturate,
        recorder,
        estimate_every,
    )
}

/// An adaptive mode's final θ̂ against the model's θ and the plant's true θ (`scenario`'s
/// payload included): the payload the estimate implies (θ̂ − model, kg) and its error
/// against the truth's (%, none where the true payload term is 0).
fn estimate_report(
    e: &crate::control::laws::adaptive::Estimates,
    params: &ModelParams,
    plant_params: &ModelParams,
    scenario: &Scenario,
) -> EstimateReport {
    let model: [f64; N_THETA] = theta_of(&params.dynamics()).into();
    let truth = true_theta(plant_params, scenario);
    let pick = |v: &[f64; N_THETA]| PayloadEstimate {
        mu: v[idx::MU] - model[idx::MU],
        m_lift: v[idx::M_LIFT] - model[idx::M_LIFT],
        m_rad: v[idx::M_RAD] - model[idx::M_RAD],
    };
    let (est, tru) = (pick(&e.values), pick(&truth));
    let pct = |a: f64, b: f64| (b != 0.0).then(|| 100.0 * (a - b).abs() / b.abs());
    EstimateReport {
        names: THETA_NAMES.iter().map(|s| s.to_string()).collect(),
        model: model.to_vec(),
        truth: truth.to_vec(),
        estimate: e.values.to_vec(),
        lower: e.lower.to_vec(),
        upper: e.upper.to_vec(),
        payload_estimate_kg: est,
        payload_truth_kg: tru,
        payload_error_pct: PayloadErrorPct {
            mu: pct(est.mu, tru.mu),
            m_lift: pct(est.m_lift, tru.m_lift),
            m_rad: pct(est.m_rad, tru.m_rad),
        },
    }
}

/// [`evaluate_gain_set`] with a plant whose nominal model (`plant_params`, before the
/// scenario's mismatch) differs from the controller's (`params`): e.g. an identified model
/// in the controller, the physical preset with payload and friction as the plant; and a
/// `reference` trajectory (activated at the scenario's initial position, the horizon
/// stretched to its end + 1 s) in place of the step or the path when given.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_gain_set_on<R: Recorder>(
    params: &ModelParams,
    plant_params: &ModelParams,
    set: &GainSet,
    base: &Scenario,
    spec: &ScenarioSpec,
    reference: Option<&Trajectory>,
    saturate: bool,
    recorder: &mut R,
    estimate_every: usize,
) -> Result<Evaluation, ControllerError> {
    let mut scenario = spec.apply(base);
    if let Some(r) = reference {
        scenario.duration_s = scenario.duration_s.max(r.duration_s() + 1.0);
        scenario.name = format!("reference+{}", scenario.name);
    }
    let cfg = ControllerConfig {
        model: params.dynamics(),
        gains: set.gains,
        scheduler: set.scheduler,
        effort_limit: saturate.then(|| params.limits().effort_max),
    };
    let mut c = Controller::new(cfg)?;
    let plant = Plant::new(
        scenario.plant_dynamics(&plant_params.dynamics()),
        plant_params.limits(),
        scenario.substeps,
    );
    let names = params.joint_names();
    let mut history = Vec::new();
    let mut k = 0usize;
    let observe = |t: f64, c: &Controller| {
        if estimate_every > 0 && k % estimate_every == 0 {
            if let Some(e) = c.estimates() {
                history.push(EstimateSample {
                    t: t + base.dt_s,
                    values: e.values,
                });
            }
        }
        k += 1;
    };
    let metrics = if let Some(r) = reference {
        let mut r = *r;
        r.activate(&scenario.initial_state().position);
        run_episode_observed(&mut c, &plant, &scenario, &r, &names, recorder, observe)
    } else if spec.path {
        let path = shipped_path(&scenario);
        run_episode_observed(&mut c, &plant, &scenario, &path, &names, recorder, observe)
    } else {
        let target = scenario.target_vector();
        run_episode_observed(&mut c, &plant, &scenario, &target, &names, recorder, observe)
    };
    let estimates = c
        .estimates()
        .map(|e| estimate_report(&e, params, plant_params, &scenario));
    Ok(Evaluation {
        scenario,
        metrics,
        estimates,
        estimate_history: history,
    })
}

/// Convenience: evaluate and keep the whole trace.
pub fn evaluate_with_trace(
    params: &ModelParams,
    set: &GainSet,
    base: &Scenario,
    spec: &ScenarioSpec,
    saturate: bool,
    estimate_every: usize,
) -> Result<(Evaluation, Trace), ControllerError> {
    let mut trace = Trace::default();
    let e = evaluate_gain_set(params, set, base, spec, saturate, &mut trace, estimate_every)?;
    Ok((e, trace))
}

/// The scenario matrix of `rpp_tune compare`: (name, options).
pub fn compare_matrix() -> Vec<(String, ScenarioSpec)> {
    let d = ScenarioSpec::default();
    let mut v = vec![("nominal".to_string(), d.clone())];
    for p in [1.0, 2.0, 5.0] {
        v.push((
            format!("payload_{p}kg"),
            ScenarioSpec {
                payload_kg: p,
                ..d.clone()
            },
        ));
    }
    for (tag, f) in [("mass_minus20", 0.8), ("mass_plus20", 1.2)] {
        v.push((
            tag.to_string(),
            ScenarioSpec {
                mass_scale: f,
                ..d.clone()
            },
        ));
    }
    let full = [5.0, 20.0, 10.0];
    for (i, j) in ["theta1", "d2", "d3"].iter().enumerate() {
        let mut f = [0.0; 3];
        f[i] = full[i];
        v.push((
            format!("disturbance_{j}"),
            ScenarioSpec {
                disturbance: f,
                disturbance_start_s: 1.0,
                ..d.clone()
            },
        ));
    }
    v.push((
        "disturbance_all".to_string(),
        ScenarioSpec {
            disturbance: full,
            disturbance_start_s: 1.0,
            ..d.clone()
        },
    ));
    v.push((
        "noise".to_string(),
        ScenarioSpec {
            noise_position_std: 1e-4,
            noise_velocity_std: 1e-3,
            noise_seed: 1,
            ..d.clone()
        },
    ));
    v.push((
        "path".to_string(),
        ScenarioSpec {
            path: true,
            ..d.clone()
        },
    ));
    v.push((
        "path_payload_5kg".to_string(),
        ScenarioSpec {
            path: true,
            payload_kg: 5.0,
            ..d
        },
    ));
    v
}
