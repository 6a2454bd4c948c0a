//! The closed-loop episode: the sampled-data loop every host runs.
//!
//! For k = 0 … N−1 (t_k = k dt): measure y_k = x_k + noise; u_k = controller.update(y_k,
//! r(t_k), dt); x_{k+1} = plant.step(x_k, u_k + disturbance, dt). Metrics use the true
//! state x_k at every sample, k = 0 … N.

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::metrics::{EpisodeMetrics, MetricsAccumulator};
use super::plant::Plant;
use super::scenario::Scenario;
use crate::control::trajectory::Trajectory;
use crate::control::{Command, Controller, Reference};
use crate::model::JointState;

/// Where the reference comes from at time t (a step setpoint, a trajectory …).
pub trait ReferenceSource {
    fn reference(&self, t: f64) -> Reference;
}

impl ReferenceSource for Vector3<f64> {
    /// A constant setpoint.
    fn reference(&self, _t: f64) -> Reference {
        Reference::hold(*self)
    }
}

impl ReferenceSource for Trajectory {
    /// The trajectory sampled at t (it must be activated: its start knot filled in).
    fn reference(&self, t: f64) -> Reference {
        self.sample(t)
    }
}

/// One recorded sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub t: f64,
    pub state: JointState,
    pub measured: JointState,
    pub reference: Reference,
    pub command: Command,
}

/// Receives every sample of an episode (plots, CSV traces, bus mirrors).
pub trait Recorder {
    fn record(&mut self, sample: &Sample);
}

impl Recorder for () {
    #[inline]
    fn record(&mut self, _sample: &Sample) {}
}

/// Collects all samples in memory.
#[derive(Clone, Debug, Default)]
pub struct Trace {
    pub samples: Vec<Sample>,
}

impl Recorder for Trace {
    fn record(&mut self, sample: &Sample) {
        self.samples.push(*sample);
    }
}

/// Measurement noise generator (seeded, reproducible).
#[derive(Clone, Debug)]
pub struct Noise {
    rng: ChaCha8Rng,
    position_std: Vector3<f64>,
    velocity_std: Vector3<f64>,
}

impl Noise {
    pub fn new(seed: u64, position_std: Vector3<f64>, velocity_std: Vector3<f64>) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            position_std,
            velocity_std,
        }
    }

    /// x plus independent Gaussian noise on each component.
    #[inline]
    pub fn measure(&mut self, x: &JointState) -> JointState {
        let mut y = *x;
        for i in 0..3 {
            let n: f64 = StandardNormal.sample(&mut self.rng);
            y.position[i] += self.position_std[i] * n;
            let n: f64 = StandardNormal.sample(&mut self.rng);
            y.velocity[i] += self.velocity_std[i] * n;
        }
        y
    }
}

/// Run one episode of `scenario` with a step setpoint; returns its metrics.
pub fn run_episode<R: Recorder>(
    controller: &mut Controller,
    plant: &Plant,
    scenario: &Scenario,
    names: &[String; 3],
    recorder: &mut R,
) -> EpisodeMetrics {
    let target = scenario.target_vector();
    run_episode_with_reference(controller, plant, scenario, &target, names, recorder)
}

/// Run one episode with any reference source (metrics' step size is q_d(T) − q(0)).
pub fn run_episode_with_reference<R: Recorder, S: ReferenceSource>(
    controller: &mut Controller,
    plant: &Plant,
    scenario: &Scenario,
    reference: &S,
    names: &[String; 3],
    recorder: &mut R,
) -> EpisodeMetrics {
    run_episode_observed(controller, plant, scenario, reference, names, recorder, |_, _| {})
}

/// [`run_episode_with_reference`] that also hands the controller to `after_update` right
/// after every step (time t_k, controller), e.g. to record the adaptive estimates.
pub fn run_episode_observed<R: Recorder, S: ReferenceSource, F: FnMut(f64, &Controller)>(
    controller: &mut Controller,
    plant: &Plant,
    scenario: &Scenario,
    reference: &S,
    names: &[String; 3],
    recorder: &mut R,
    mut after_update: F,
) -> EpisodeMetrics {
    // every episode starts from a fresh controller state (integral, estimates)
    controller.reset();
    let dt = scenario.dt_s;
    let n = scenario.steps();
    let mut x = scenario.initial_state();
    let final_ref = reference.reference(n as f64 * dt).position;
    let mut metrics = MetricsAccumulator::new(dt, &x.position, &final_ref);
    let mut noise = scenario.has_noise().then(|| {
        Noise::new(
            scenario.noise_seed,
            Vector3::from(scenario.noise_position_std),
            Vector3::from(scenario.noise_velocity_std),
        )
    });
    let disturbance = Vector3::from(scenario.disturbance);
    for k in 0..n {
        let t = k as f64 * dt;
        let r = reference.reference(t);
        let y = match noise.as_mut() {
            Some(nz) => nz.measure(&x),
            None => x,
        };
        let cmd = controller.update(&y, &r, dt);
        after_update(t, controller);
        recorder.record(&Sample {
            t,
            state: x,
            measured: y,
            reference: r,
            command: cmd,
        });
        metrics.add(t, &(x.position - r.position), Some((&cmd.effort, &cmd.saturated)));
        let force = if t >= scenario.disturbance_start_s {
            cmd.effort + disturbance
        } else {
            cmd.effort
        };
        x = plant.step(&x, &force, dt);
        if !x.is_finite() {
            metrics.mark_diverged();
            return metrics.finish(names);
        }
    }
    let t = n as f64 * dt;
    metrics.add(t, &(x.position - reference.reference(t).position), None);
    metrics.finish(names)
}
