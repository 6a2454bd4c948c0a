//! `rpp_view`'s command line (topic selection as `rpp_record`'s).

use std::time::Duration;

use anyhow::{bail, Result};
use clap::Parser;

use super::relay::{self, ViewOptions, DEFAULT_CLIENT_QUEUE, DEFAULT_MAX_RATE_HZ, DEFAULT_TAKE_PERIOD};
use crate::model::ModelParams;
use crate::ros::args::RosArgs;

#[derive(Parser, Debug, Clone)]
#[command(
    name = "rpp_view",
    version,
    about = "Foxglove WebSocket server: the rpp_control topics live (CDR as on the wire, ros2msg schemas), \
robot_description and /tf",
    after_help = "With no topics and no -a, relays the rpp_control topics: joint_states, joint_commands, \
rpp_controller/joint_trajectory, rpp_controller/controller_state, rpp_controller/fuzzy_state, rpp_controller/adaptive_state, \
/diagnostics, /clock (relative names in the namespace: --ns or --ros-args -r __ns:=/arm). Open Foxglove, \
\"Open connection\", Foxglove WebSocket, ws://127.0.0.1:8765."
)]
pub struct Cli {
    /// Topics to relay (relative names resolve in the namespace).
    pub topics: Vec<String>,
    /// More topics to relay.
    #[arg(long = "topics", num_args = 1.., value_name = "TOPIC")]
    pub topics_opt: Vec<String>,
    /// Relay every discovered topic whose type rpp_view knows.
    #[arg(short = 'a', long, alias = "all-topics")]
    pub all: bool,
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1")]
    pub address: String,
    /// Port to listen on (0: any free port, printed).
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// Namespace of relative topic names (default: the ROS arguments' __ns, else /).
    #[arg(long)]
    pub ns: Option<String>,
    /// Publish /tf at most this often (seconds).
    #[arg(long = "tf-period", default_value_t = 0.02, value_name = "SECONDS")]
    pub tf_period: f64,
    /// Parameter set of the running model (robot_description, /tf): physical, paper or a YAML file.
    #[arg(long, default_value = "physical")]
    pub model: String,
    /// At most this many messages per second per relayed topic, the newest sample kept
    /// (0: every message). /tf has its own bound (--tf-period).
    #[arg(long = "max-rate", default_value_t = DEFAULT_MAX_RATE_HZ, value_name = "HZ")]
    pub max_rate: f64,
    /// Messages each client may have queued before the oldest is dropped.
    #[arg(long = "client-queue", default_value_t = DEFAULT_CLIENT_QUEUE)]
    pub client_queue: usize,
    /// Stop after this many seconds (default: at SIGINT/SIGTERM).
    #[arg(long, value_name = "SECONDS")]
    pub duration: Option<f64>,
}

/// The pause between passes over the readers: [`DEFAULT_TAKE_PERIOD`], shorter when /tf or
/// the topics' bound asks for more (half the bound's period, so a topic can go out at its
/// rate), at least 1 ms.
pub fn take_period(tf_period: Duration, max_rate_hz: f64) -> Duration {
    let mut p = DEFAULT_TAKE_PERIOD.min(tf_period);
    if max_rate_hz > 0.0 {
        p = p.min(Duration::from_secs_f64(0.5 / max_rate_hz));
    }
    p.max(Duration::from_millis(1))
}

fn run(argv: Vec<String>) -> Result<i32> {
    let args = RosArgs::parse_for_node(argv, "rpp_view")?;
    let mut user = vec!["rpp_view".to_string()];
    user.extend(args.user_args.iter().cloned());
    let cli = match Cli::try_parse_from(user) {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return Ok(code);
        }
    };
    if !(cli.tf_period >= 0.0 && cli.tf_period.is_finite()) {
        bail!("--tf-period must be a non-negative number of seconds");
    }
    if !(cli.max_rate >= 0.0 && cli.max_rate.is_finite()) {
        bail!("--max-rate must be a non-negative number of messages per second (0: every message)");
    }
    if cli.duration.is_some_and(|d| !(d >= 0.0 && d.is_finite())) {
        bail!("--duration must be a non-negative number of seconds");
    }
    let model = ModelParams::load(&cli.model).map_err(|e| anyhow::anyhow!("--model: {e}"))?;
    let tf_period = Duration::from_secs_f64(cli.tf_period);
    let mut topics = cli.topics.clone();
    topics.extend(cli.topics_opt.iter().cloned());
    let opts = ViewOptions {
        address: cli.address.clone(),
        port: cli.port,
        ns: cli.ns.clone(),
        topics,
        all: cli.all,
        tf_period,
        take_period: take_period(tf_period, cli.max_rate),
        max_rate_hz: cli.max_rate,
        client_queue: cli.client_queue,
        model,
        duration_s: cli.duration,
    };
    let summary = relay::run(opts, &args)?;
    println!("{}", summary.line());
    Ok(0)
}

/// Entry point of the `rpp_view` binary; returns the exit code.
pub fn main() -> i32 {
    crate::record::cli::init_logging();
    match std::panic::catch_unwind(|| run(std::env::args().collect())) {
        Ok(Ok(code)) => code,
        Ok(Err(e)) => {
            eprintln!("rpp_view: error: {e:#}");
            crate::ros::security::exit_code(&e)
        }
        Err(_) => {
            eprintln!("rpp_view: internal error (panic)");
            101
        }
    }
}
