//! Pure simulation: the plant, closed-loop episodes, scenarios and metrics.

pub mod episode;
pub mod metrics;
pub mod plant;
pub mod scenario;

pub use episode::{
    run_episode, run_episode_observed, run_episode_with_reference, Recorder, ReferenceSource, Sample, Trace,
};
pub use metrics::{EpisodeMetrics, JointMetrics};
pub use plant::Plant;
pub use scenario::Scenario;
