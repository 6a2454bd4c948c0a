//! The nodes' imperative shells: threads, the bus and signals around the pure core.

pub mod controller;
pub mod iae;
pub mod loop_core;
pub mod sim;

/// `tracing` to stderr, filtered by `RUST_LOG` (default `info`, with the DDS stack's
/// chatter at `warn`).
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,rustdds=error,ros2_client=error"));
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(filter)
        .try_init();
}
