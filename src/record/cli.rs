//! `rpp_record`'s command line (follows `ros2 bag record` where they overlap).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Result};
use clap::Parser;

use super::recorder::{self, RecordOptions, DEFAULT_QUEUE_CAPACITY};
use super::reindex;
use super::writer::DEFAULT_CHUNK_SIZE;
use crate::ros::args::RosArgs;

#[derive(Parser, Debug, Clone)]
#[command(
    name = "rpp_record",
    version,
    about = "Record ROS 2 topics to a rosbag2 directory (MCAP, as ROS 2 Jazzy writes it)",
    after_help = "With no topics and no -a, records the rpp_control topics: joint_states, joint_commands, \
rpp_controller/joint_trajectory, rpp_controller/controller_state, rpp_controller/fuzzy_state, rpp_controller/adaptive_state, /diagnostics, \
/clock (relative names in the node's namespace, -r __ns:=/arm). ROS arguments go after --ros-args."
)]
pub struct Cli {
    /// Topics to record (relative names resolve in the node's namespace).
    pub topics: Vec<String>,
    /// More topics to record (as in `ros2 bag record --topics`).
    #[arg(long = "topics", num_args = 1.., value_name = "TOPIC")]
    pub topics_opt: Vec<String>,
    /// Record every discovered topic whose type rpp_record knows.
    #[arg(short = 'a', long, alias = "all-topics")]
    pub all: bool,
    /// Bag directory (default rosbag2_YYYY_MM_DD-HH_MM_SS).
    #[arg(short = 'o', long)]
    pub output: Option<PathBuf>,
    /// Split the bag when a file reaches this many bytes (0: never).
    #[arg(short = 'b', long = "max-bag-size", default_value_t = 0, value_name = "BYTES")]
    pub max_bag_size: u64,
    /// Split the bag when a file spans this many seconds (0: never).
    #[arg(
        short = 'd',
        long = "max-bag-duration",
        default_value_t = 0.0,
        value_name = "SECONDS"
    )]
    pub max_bag_duration: f64,
    /// Stop after this many seconds (default: at SIGINT/SIGTERM).
    #[arg(long, value_name = "SECONDS")]
    pub duration: Option<f64>,
    /// Repair a bag cut off by a killed recorder (rebuild the MCAP index up to the last
    /// complete chunk, rewrite metadata.yaml) and exit.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["topics", "all", "output", "duration"])]
    pub reindex: Option<PathBuf>,
    /// Storage plugin (only `mcap`).
    #[arg(short = 's', long, default_value = "mcap")]
    pub storage: String,
    /// Samples the receive side may queue for the writer before it drops (and counts) one.
    #[arg(long, default_value_t = DEFAULT_QUEUE_CAPACITY)]
    pub queue: usize,
    /// Close a chunk and flush the file at least this often (seconds).
    #[arg(long = "flush-interval", default_value_t = 1.0, value_name = "SECONDS")]
    pub flush_interval: f64,
    /// Target chunk size in bytes.
    #[arg(long = "chunk-size", default_value_t = DEFAULT_CHUNK_SIZE, value_name = "BYTES")]
    pub chunk_size: u64,
}

/// `rosbag2_YYYY_MM_DD-HH_MM_SS` in local time, as `ros2 bag record` names bags.
pub fn default_bag_name() -> String {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as libc::time_t)
        .unwrap_or(0);
    // SAFETY: localtime_r writes only into `tm`, which lives on this stack frame.
    let mut tm: libc::tm = unsafe { std::mem::zeroed() };
    let ok = unsafe { !libc::localtime_r(&now, &mut tm).is_null() };
    if !ok {
        return format!("rosbag2_{now}");
    }
    format!(
        "rosbag2_{:04}_{:02}_{:02}-{:02}_{:02}_{:02}",
        tm.tm_year + 1900,
        tm.tm_mon + 1,
        tm.tm_mday,
        tm.tm_hour,
        tm.tm_min,
        tm.tm_sec
    )
}

fn run(argv: Vec<String>) -> Result<i32> {
    let args = RosArgs::parse_for_node(argv, "rpp_record")?;
    let mut user = vec!["rpp_record".to_string()];
    user.extend(args.user_args.iter().cloned());
    let cli = match Cli::try_parse_from(user) {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return Ok(code);
        }
    };
    if cli.storage != "mcap" {
        bail!("storage `{}` is not supported (only mcap)", cli.storage);
    }
    if let Some(dir) = &cli.reindex {
        let report = reindex::reindex(dir)?;
        for f in &report.files {
            println!(
                "rpp_record: {}: {}{}, {} messages in {} chunks{}",
                f.path.display(),
                if f.repaired { "repaired" } else { "complete, left as is" },
                if f.repaired {
                    format!(" (dropped {} bytes after the last complete chunk)", f.bytes_dropped)
                } else {
                    String::new()
                },
                f.messages,
                f.chunks,
                f.note.as_ref().map(|n| format!(" [{n}]")).unwrap_or_default()
            );
        }
        let m = &report.metadata;
        let per: Vec<String> = m
            .topics
            .iter()
            .map(|t| format!("{} {}", t.topic.name, t.message_count))
            .collect();
        println!(
            "rpp_record: reindexed {}: {} file(s), {} messages: {}",
            dir.display(),
            m.files.len(),
            m.message_count,
            per.join(", ")
        );
        return Ok(0);
    }
    if !(cli.flush_interval > 0.0 && cli.flush_interval.is_finite()) {
        bail!("--flush-interval must be a positive number of seconds");
    }
    if cli.duration.is_some_and(|d| !(d >= 0.0 && d.is_finite())) {
        bail!("--duration must be a non-negative number of seconds");
    }
    if !(cli.max_bag_duration >= 0.0 && cli.max_bag_duration.is_finite()) {
        bail!("--max-bag-duration must be a non-negative number of seconds");
    }
    let mut topics = cli.topics.clone();
    topics.extend(cli.topics_opt.iter().cloned());
    let opts = RecordOptions {
        topics,
        all: cli.all,
        output: cli.output.clone().unwrap_or_else(|| PathBuf::from(default_bag_name())),
        max_bag_size: cli.max_bag_size,
        max_bag_duration_s: cli.max_bag_duration,
        duration_s: cli.duration,
        queue_capacity: cli.queue,
        flush_interval: Duration::from_secs_f64(cli.flush_interval),
        chunk_size: cli.chunk_size.max(1024),
    };
    let summary = recorder::run(opts, &args)?;
    println!("{}", summary.line());
    if let Some(e) = &summary.error {
        eprintln!("rpp_record: error: {e}");
        return Ok(1);
    }
    Ok(0)
}

/// `tracing` to stderr for the tools (`rpp_record`, `rpp_view`), filtered by `RUST_LOG`
/// (default `info`). The DDS stack's chatter is off unless RUST_LOG names it: RustDDS logs
/// from its event-loop thread, and a flood of warnings into a slow stderr would stall reception.
pub fn init_logging() {
    let env = std::env::var("RUST_LOG").unwrap_or_default();
    let mut spec = if env.trim().is_empty() {
        "info".to_string()
    } else {
        env.clone()
    };
    if !env.contains("rustdds") {
        spec.push_str(",rustdds=off");
    }
    if !env.contains("ros2_client") {
        spec.push_str(",ros2_client=error");
    }
    let filter = tracing_subscriber::EnvFilter::try_new(&spec)
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,rustdds=off,ros2_client=error"));
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(filter)
        .try_init();
}

/// Entry point of the `rpp_record` binary; returns the exit code.
pub fn main() -> i32 {
    init_logging();
    match run(std::env::args().collect()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("rpp_record: error: {e:#}");
            crate::ros::security::exit_code(&e)
        }
    }
}
