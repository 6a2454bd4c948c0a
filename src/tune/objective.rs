//! The tuning problem: a side-effect-free cost over closed-loop episodes (argmin's
//! "problem"), kept apart from the solver ([`super::pso`]) and from observers.
//!
//! OF(x) = aggregate over scenarios s of [ Σ_i w_i IAE_i(s) + λ Σ_i RMS(u_i)(s) / u_max,i ]
//!
//! where IAE_i is in SI (rad·s, m·s) unless `theta1_in_degrees` (the paper's Table 5 unit
//! for θ1: deg·s), λ is the effort weight, and the aggregate is the mean (or the worst).
//! A diverged or non-finite episode costs +∞.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::pso::Problem;
use crate::control::{Controller, ControllerConfig, FuzzyPdGains, Gains, PdGains};
use crate::model::{Dynamics, Limits};
use crate::sim::{run_episode, EpisodeMetrics, Plant, Scenario};

/// Which gains a stage tunes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// 6 variables: K_P1..3, K_D1..3.
    Pd,
    /// 12 variables: K_P^b 1..3, K_P^r 1..3, K_D^b 1..3, K_D^r 1..3 (Table 5's order).
    FuzzyPd,
}

impl Stage {
    pub fn dim(&self) -> usize {
        match self {
            Stage::Pd => 6,
            Stage::FuzzyPd => 12,
        }
    }

    /// Variable names in order.
    pub fn variable_names(&self) -> Vec<String> {
        let groups: &[&str] = match self {
            Stage::Pd => &["kp", "kd"],
            Stage::FuzzyPd => &["kp_base", "kp_reg", "kd_base", "kd_reg"],
        };
        groups
            .iter()
            .flat_map(|g| (1..=3).map(move |i| format!("{g}{i}")))
            .collect()
    }

    /// Decision vector → gains.
    pub fn decode(&self, x: &[f64]) -> Gains {
        let v = |k: usize| Vector3::new(x[3 * k], x[3 * k + 1], x[3 * k + 2]);
        match self {
            Stage::Pd => Gains::Pd(PdGains { kp: v(0), kd: v(1) }),
            Stage::FuzzyPd => Gains::FuzzyPd(FuzzyPdGains {
                kp_base: v(0),
                kp_reg: v(1),
                kd_base: v(2),
                kd_reg: v(3),
            }),
        }
    }

    /// Gains → decision vector (None if the gains belong to the other mode).
    pub fn encode(&self, g: &Gains) -> Option<Vec<f64>> {
        let parts: Vec<&Vector3<f64>> = match (self, g) {
            (Stage::Pd, Gains::Pd(p)) => vec![&p.kp, &p.kd],
            (Stage::FuzzyPd, Gains::FuzzyPd(f)) => {
                vec![&f.kp_base, &f.kp_reg, &f.kd_base, &f.kd_reg]
            }
            _ => return None,
        };
        Some(parts.iter().flat_map(|v| v.iter().copied()).collect())
    }
}

/// How scenario costs combine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Aggregate {
    Mean,
    Worst,
}

/// The objective's options.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectiveConfig {
    /// w_i per joint.
    pub joint_weights: [f64; 3],
    /// Count θ1's IAE in deg·s instead of rad·s (the paper's Table 5 unit).
    pub theta1_in_degrees: bool,
    /// λ: weight of Σ_i RMS(u_i) / u_max,i.
    pub effort_weight: f64,
    /// The controller saturates at the actuator limits during tuning.
    pub saturate: bool,
    pub aggregate: Aggregate,
    /// The closed-loop experiments (one = nominal; several = robust tuning).
    pub scenarios: Vec<Scenario>,
}

impl ObjectiveConfig {
    /// The paper's objective: Σ IAE over Table 4's step, θ1 in deg·s, no limits.
    pub fn paper() -> Self {
        Self {
            joint_weights: [1.0; 3],
            theta1_in_degrees: true,
            effort_weight: 0.0,
            saturate: false,
            aggregate: Aggregate::Mean,
            scenarios: vec![Scenario::table4()],
        }
    }

    /// Robust set around `base`: nominal, a payload of 20 % of m3, and ±20 % on every mass.
    pub fn robust_scenarios(base: &Scenario, m3_kg: f64) -> Vec<Scenario> {
        let mut out = vec![base.clone()];
        let mut s = base.clone();
        s.name = format!("{}_payload20", base.name);
        s.plant_payload_kg = 0.2 * m3_kg;
        out.push(s);
        for (tag, f) in [("mass_minus20", 0.8), ("mass_plus20", 1.2)] {
            let mut s = base.clone();
            s.name = format!("{}_{tag}", base.name);
            s.plant_mass_scale = f;
            out.push(s);
        }
        out
    }
}

/// A tuning problem: stage, bounds, the fixed parts of the controller, the plant.
#[derive(Clone, Debug)]
pub struct TuneProblem {
    pub stage: Stage,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    /// Controller configuration with placeholder gains (replaced by each candidate).
    pub base: ControllerConfig,
    /// The nominal plant (scenarios apply their mismatch on top).
    pub plant_nominal: Dynamics,
    pub limits: Limits,
    pub substeps_override: Option<u32>,
    pub names: [String; 3],
    pub objective: ObjectiveConfig,
}

/// Cost of one episode's metrics under an objective.
pub fn episode_cost(objective: &ObjectiveConfig, m: &EpisodeMetrics, limits: &Limits) -> f64 {
    if m.diverged {
        return f64::INFINITY;
    }
    let mut c = 0.0;
    for i in 0..3 {
        let iae = if i == 0 && objective.theta1_in_degrees {
            m.joints[0].iae.to_degrees()
        } else {
            m.joints[i].iae
        };
        c += objective.joint_weights[i] * iae;
        if objective.effort_weight != 0.0 {
            c += objective.effort_weight * m.joints[i].rms_effort / limits.effort_max[i];
        }
    }
    if c.is_finite() {
        c
    } else {
        f64::INFINITY
    }
}

impl TuneProblem {
    /// The controller configuration for candidate `x`.
    pub fn controller_config(&self, x: &[f64]) -> ControllerConfig {
        ControllerConfig {
            gains: self.stage.decode(x),
            effort_limit: if self.objective.saturate {
                Some(self.limits.effort_max)
            } else {
                None
            },
            ..self.base
        }
    }

    /// Run every scenario for `x`; returns (cost, metrics per scenario).
    pub fn evaluate(&self, x: &[f64]) -> (f64, Vec<EpisodeMetrics>) {
        let mut ctrl = match Controller::new(self.controller_config(x)) {
            Ok(c) => c,
            Err(_) => return (f64::INFINITY, Vec::new()),
        };
        let mut costs = Vec::with_capacity(self.objective.scenarios.len());
        let mut all = Vec::with_capacity(self.objective.scenarios.len());
        for s in &self.objective.scenarios {
            let m = self.run(&mut ctrl, s);
            costs.push(episode_cost(&self.objective, &m, &self.limits));
            all.push(m);
        }
        let cost = match self.objective.aggregate {
            Aggregate::Mean => costs.iter().sum::<f64>() / costs.len().max(1) as f64,
            Aggregate::Worst => costs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        };
        (if cost.is_finite() { cost } else { f64::INFINITY }, all)
    }

    fn run(&self, ctrl: &mut Controller, s: &Scenario) -> EpisodeMetrics {
        let substeps = self.substeps_override.unwrap_or(s.substeps);
        let plant = Plant::new(s.plant_dynamics(&self.plant_nominal), self.limits, substeps);
        run_episode(ctrl, &plant, s, &self.names, &mut ())
    }
}

impl Problem for TuneProblem {
    fn dim(&self) -> usize {
        self.stage.dim()
    }
    fn lower(&self) -> &[f64] {
        &self.lower
    }
    fn upper(&self) -> &[f64] {
        &self.upper
    }
    fn cost(&self, x: &[f64]) -> f64 {
        self.evaluate(x).0
    }
}
