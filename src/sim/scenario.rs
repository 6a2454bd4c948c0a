//! Closed-loop scenarios: initial state, setpoint, horizon, sampling, and the optional
//! realism the paper leaves out (model mismatch, measurement noise, disturbance force).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::model::{Dynamics, Friction, JointState};

/// One closed-loop experiment (serialisable: it goes into reports and provenance).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    /// Horizon T (s).
    pub duration_s: f64,
    /// Controller sample period (s); the plant integrates `substeps` RK4 steps per period.
    pub dt_s: f64,
    pub substeps: u32,
    /// q(0) (rad, m, m) and q̇(0).
    pub initial_position: [f64; 3],
    pub initial_velocity: [f64; 3],
    /// The step setpoint q_d (rad, m, m).
    pub target: [f64; 3],
    /// Mismatch: a point payload (kg) at the tool point that the plant has and the
    /// controller's model does not.
    #[serde(default)]
    pub plant_payload_kg: f64,
    /// Mismatch: the plant's masses and J0 are the model's times this factor.
    #[serde(default = "one")]
    pub plant_mass_scale: f64,
    /// Standard deviation of white measurement noise on positions (rad, m, m) and
    /// velocities; zero = none.
    #[serde(default)]
    pub noise_position_std: [f64; 3],
    #[serde(default)]
    pub noise_velocity_std: [f64; 3],
    /// Seed of the noise generator (ChaCha8).
    #[serde(default)]
    pub noise_seed: u64,
    /// A constant disturbance force (N·m, N, N) added to the plant's input from
    /// `disturbance_start_s` on.
    #[serde(default)]
    pub disturbance: [f64; 3],
    #[serde(default)]
    pub disturbance_start_s: f64,
    /// The plant's joint friction (unknown to the controller unless its model has the same);
    /// `None` keeps the nominal model's own (none for the presets).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_friction: Option<Friction>,
}

fn one() -> f64 {
    1.0
}

impl Scenario {
    /// Table 4 of the paper: q(0) = (30°, 0.1 m, 0.5 m), q̇(0) = 0, q_d = (10°, 0.5 m, 1 m),
    /// T = 5 s, dt = 1 ms, one RK4 substep, no mismatch, noise or disturbance.
    pub fn table4() -> Self {
        Self {
            name: "table4_step".into(),
            duration_s: 5.0,
            dt_s: 1e-3,
            substeps: 1,
            initial_position: [30f64.to_radians(), 0.1, 0.5],
            initial_velocity: [0.0; 3],
            target: [10f64.to_radians(), 0.5, 1.0],
            plant_payload_kg: 0.0,
            plant_mass_scale: 1.0,
            noise_position_std: [0.0; 3],
            noise_velocity_std: [0.0; 3],
            noise_seed: 0,
            disturbance: [0.0; 3],
            disturbance_start_s: 0.0,
            plant_friction: None,
        }
    }

    pub fn initial_state(&self) -> JointState {
        JointState::new(
            Vector3::from(self.initial_position),
            Vector3::from(self.initial_velocity),
        )
    }

    pub fn target_vector(&self) -> Vector3<f64> {
        Vector3::from(self.target)
    }

    /// Number of controller samples: round(T / dt).
    pub fn steps(&self) -> usize {
        (self.duration_s / self.dt_s).round() as usize
    }

    /// The plant's true dynamics given the nominal model: its masses scaled, the payload
    /// added, and the scenario's friction in place of the nominal's when it has one.
    pub fn plant_dynamics(&self, nominal: &Dynamics) -> Dynamics {
        let d = nominal
            .scaled_masses(self.plant_mass_scale)
            .with_payload(self.plant_payload_kg);
        match self.plant_friction {
            Some(f) => d.with_friction(f),
            None => d,
        }
    }

    pub fn has_noise(&self) -> bool {
        self.noise_position_std
            .iter()
            .chain(self.noise_velocity_std.iter())
            .any(|s| *s > 0.0)
    }

    /// Validate every field; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let pos = |v: f64, n: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("scenario `{}`: {n} = {v} must be finite and > 0", self.name))
            }
        };
        pos(self.duration_s, "duration_s")?;
        pos(self.dt_s, "dt_s")?;
        pos(self.plant_mass_scale, "plant_mass_scale")?;
        if self.dt_s > self.duration_s {
            return Err(format!("scenario `{}`: dt_s is longer than duration_s", self.name));
        }
        if self.substeps == 0 {
            return Err(format!("scenario `{}`: substeps must be >= 1", self.name));
        }
        let arrays: [(&[f64; 3], &str); 6] = [
            (&self.initial_position, "initial_position"),
            (&self.initial_velocity, "initial_velocity"),
            (&self.target, "target"),
            (&self.noise_position_std, "noise_position_std"),
            (&self.noise_velocity_std, "noise_velocity_std"),
            (&self.disturbance, "disturbance"),
        ];
        for (a, n) in arrays {
            for (i, v) in a.iter().enumerate() {
                if !v.is_finite() {
                    return Err(format!("scenario `{}`: {n}[{i}] = {v} is not finite", self.name));
                }
            }
        }
        for (i, v) in self
            .noise_position_std
            .iter()
            .chain(self.noise_velocity_std.iter())
            .enumerate()
        {
            if *v < 0.0 {
                return Err(format!("scenario `{}`: noise std #{i} = {v} is negative", self.name));
            }
        }
        if !(self.plant_payload_kg.is_finite() && self.plant_payload_kg >= 0.0) {
            return Err(format!(
                "scenario `{}`: plant_payload_kg must be finite and >= 0",
                self.name
            ));
        }
        if !self.disturbance_start_s.is_finite() {
            return Err(format!("scenario `{}`: disturbance_start_s is not finite", self.name));
        }
        if let Some(f) = &self.plant_friction {
            f.validate("plant_friction")
                .map_err(|e| format!("scenario `{}`: {e}", self.name))?;
        }
        Ok(())
    }
}
