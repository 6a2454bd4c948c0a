//! Pure tuning: the PSO solver, the objective (a cost over closed-loop episodes) and
//! the two tuning stages.

pub mod compare;
pub mod eval;
pub mod job;
pub mod objective;
pub mod presets;
pub mod pso;
