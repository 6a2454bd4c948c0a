//! The tuning problem: a side-effect-free cost over closed-loop episodes (argmin's
//! "problem"), kept apart from the solver ([`super::pso`]) and from observers.
//!
//! OF(x) = aggregate over scenarios s of [ Σ_i w_i IAE_i(s) + λ Σ_i RMS(u_i)(s) / u_max,i
//!                                        + μ Σ_i |e_i(T)|(s) ]
//!
//! where IAE_i is in SI (rad·s, m·s) unless `theta1_in_degrees` (the paper's Table 5 unit
//! for θ1: deg·s), λ is the effort weight, and the aggregate is the mean (or the worst).
//! A diverged or non-finite episode costs +∞.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::pso::Problem;
use crate::control::{
    AdaptiveGains, Controller, ControllerConfig, FuzzyPdGains, FuzzyPidGains, Gains, PdGains, RobustGains,
    RobustParams, Theta, ThetaBounds, N_THETA, THETA_NAMES,
};
use crate::model::{Dynamics, Limits};
use crate::sim::{run_episode, EpisodeMetrics, Plant, Scenario};

/// Which gains a stage tunes (one stage per controller mode). The decision vector is in
/// groups of three (one value per joint θ1, d2, d3) unless stated otherwise.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// 6 variables: K_P1..3 (1/s²), K_D1..3 (1/s).
    Pd,
    /// 12 variables: K_P^b 1..3, K_P^r 1..3, K_D^b 1..3, K_D^r 1..3 (Table 5's order).
    FuzzyPd,
    /// 18 variables: the 12 of fuzzy PD, then K_I 1..3 (1/s³) and the integral limits
    /// |z_i| ≤ z_max,i (rad·s, m·s) of `fuzzy_pid`.
    FuzzyPid,
    /// 21 variables: the 12 of fuzzy PD, then Λ 1..3 (1/s), the boundary layer φ 1..3
    /// (rad/s, m/s) and the margin η 1..3 (rad/s², m/s²) of `robust`; the θ box the robust
    /// term is sized from is fixed by the settings ([`StageFixed::robust_bounds`]).
    Robust,
    /// 14 variables: Λ 1..3 (1/s), K_D 1..3 (N·m·s/rad, N·s/m, N·s/m), then log10 Γ_k for
    /// the eight entries of θ (J_a, h, μ, m_lift, m_rad, b1, b2, b3): the adaptation gains
    /// span decades, so the swarm searches their logarithm; the projection box is fixed by
    /// the settings ([`StageFixed::adaptive_bounds`]).
    Adaptive,
    /// 12 variables as fuzzy PD, but in effort units: K_P (N·m/rad, N/m), K_D (N·m·s/rad,
    /// N·s/m) of `fuzzy_direct` (PD plus gravity compensation, no inverse dynamics).
    FuzzyDirect,
}

/// What a stage's gains need besides the decision vector: the θ boxes of `robust` and
/// `adaptive` (resolved against the controller's model).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageFixed {
    pub robust_bounds: ThetaBounds,
    pub adaptive_bounds: ThetaBounds,
}

impl StageFixed {
    /// Boxes that only hold for a zero θ (for the stages that do not use them).
    pub fn none() -> Self {
        let z = ThetaBounds {
            lower: Theta::zeros(),
            upper: Theta::zeros(),
        };
        Self {
            robust_bounds: z,
            adaptive_bounds: z,
        }
    }
}

impl Stage {
    /// Every stage, in `MODE_NAMES` order.
    pub const ALL: [Stage; 6] = [
        Stage::Pd,
        Stage::FuzzyPd,
        Stage::FuzzyPid,
        Stage::Robust,
        Stage::Adaptive,
        Stage::FuzzyDirect,
    ];

    /// The controller mode this stage tunes (`pd`, `fuzzy_pd`, …).
    pub fn mode_name(&self) -> &'static str {
        match self {
            Stage::Pd => "pd",
            Stage::FuzzyPd => "fuzzy_pd",
            Stage::FuzzyPid => "fuzzy_pid",
            Stage::Robust => "robust",
            Stage::Adaptive => "adaptive",
            Stage::FuzzyDirect => "fuzzy_direct",
        }
    }

    /// The stage of a mode name.
    pub fn from_mode_name(name: &str) -> Option<Stage> {
        Self::ALL.into_iter().find(|s| s.mode_name() == name)
    }

    pub fn dim(&self) -> usize {
        match self {
            Stage::Pd => 6,
            Stage::FuzzyPd | Stage::FuzzyDirect => 12,
            Stage::FuzzyPid => 18,
            Stage::Robust => 21,
            Stage::Adaptive => 14,
        }
    }

    /// Variable names in order.
    pub fn variable_names(&self) -> Vec<String> {
        let groups: &[&str] = match self {
            Stage::Pd => &["kp", "kd"],
            Stage::FuzzyPd | Stage::FuzzyDirect => &["kp_base", "kp_reg", "kd_base", "kd_reg"],
            Stage::FuzzyPid => &["kp_base", "kp_reg", "kd_base", "kd_reg", "ki", "integral_limit"],
            Stage::Robust => &[
                "kp_base",
                "kp_reg",
                "kd_base",
                "kd_reg",
                "lambda",
                "boundary_layer",
                "margin",
            ],
            Stage::Adaptive => &["lambda", "kd"],
        };
        let mut v: Vec<String> = groups
            .iter()
            .flat_map(|g| (1..=3).map(move |i| format!("{g}{i}")))
            .collect();
        if let Stage::Adaptive = self {
            v.extend(THETA_NAMES.iter().map(|n| format!("log10_gamma_{n}")));
        }
        v
    }

    /// Decision vector → gains (`fixed` supplies the θ boxes of robust and adaptive).
    pub fn decode(&self, x: &[f64], fixed: &StageFixed) -> Gains {
        let v = |k: usize| Vector3::new(x[3 * k], x[3 * k + 1], x[3 * k + 2]);
        let fz = || FuzzyPdGains {
            kp_base: v(0),
            kp_reg: v(1),
            kd_base: v(2),
            kd_reg: v(3),
        };
        match self {
            Stage::Pd => Gains::Pd(PdGains { kp: v(0), kd: v(1) }),
            Stage::FuzzyPd => Gains::FuzzyPd(fz()),
            Stage::FuzzyDirect => Gains::FuzzyDirect(fz()),
            Stage::FuzzyPid => Gains::FuzzyPid(FuzzyPidGains {
                pd: fz(),
                ki: v(4),
                integral_limit: v(5),
            }),
            Stage::Robust => Gains::Robust(RobustGains {
                pd: fz(),
                robust: RobustParams {
                    lambda: v(4),
                    boundary_layer: v(5),
                    margin: v(6),
                    bounds: fixed.robust_bounds,
                },
            }),
            Stage::Adaptive => Gains::Adaptive(AdaptiveGains {
                lambda: v(0),
                kd: v(1),
                gamma: Theta::from_iterator(x[6..6 + N_THETA].iter().map(|l| 10f64.powf(*l))),
                bounds: fixed.adaptive_bounds,
            }),
        }
    }

    /// Gains → decision vector (None if the gains belong to another mode). A zero Γ_k
    /// (frozen estimate) has no logarithm: it is encoded as −∞ (the swarm clamps it).
    pub fn encode(&self, g: &Gains) -> Option<Vec<f64>> {
        let fz = |f: &FuzzyPdGains| vec![f.kp_base, f.kp_reg, f.kd_base, f.kd_reg];
        let parts: Vec<Vector3<f64>> = match (self, g) {
            (Stage::Pd, Gains::Pd(p)) => vec![p.kp, p.kd],
            (Stage::FuzzyPd, Gains::FuzzyPd(f)) | (Stage::FuzzyDirect, Gains::FuzzyDirect(f)) => fz(f),
            (Stage::FuzzyPid, Gains::FuzzyPid(f)) => {
                let mut v = fz(&f.pd);
                v.extend([f.ki, f.integral_limit]);
                v
            }
            (Stage::Robust, Gains::Robust(r)) => {
                let mut v = fz(&r.pd);
                v.extend([r.robust.lambda, r.robust.boundary_layer, r.robust.margin]);
                v
            }
            (Stage::Adaptive, Gains::Adaptive(a)) => {
                let mut out: Vec<f64> = a.lambda.iter().chain(a.kd.iter()).copied().collect();
                out.extend(a.gamma.iter().map(|g| g.log10()));
                return Some(out);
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
    /// μ: weight of Σ_i |e_i(T)| (SI, θ1 in rad), the error left at the end of each episode
    /// (0 = not counted; the stages of the modes for a wrong model use it, see
    /// [`super::presets::ModeSettings`]).
    #[serde(default)]
    pub terminal_weight: f64,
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
            terminal_weight: 0.0,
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
    /// The θ boxes of robust / adaptive.
    pub fixed: StageFixed,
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
        if objective.terminal_weight != 0.0 {
            c += objective.terminal_weight * m.joints[i].final_error.abs();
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
            gains: self.stage.decode(x, &self.fixed),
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
