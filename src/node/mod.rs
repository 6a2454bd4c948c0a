//! The nodes' imperative shells: threads, the bus and signals around the pure core.

pub mod controller;
pub mod iae;
pub mod log_throttle;
pub mod loop_core;
pub mod params;
pub mod plant_core;
pub mod shell;
pub mod sim;

/// A `KeyValue` of a diagnostic status.
pub(crate) fn kv(k: &str, v: impl ToString) -> crate::ros::msgs::KeyValue {
    crate::ros::msgs::KeyValue {
        key: k.to_string(),
        value: v.to_string(),
    }
}

/// A `/diagnostics` message of one status, stamped with the wall clock.
pub(crate) fn diagnostic_array(status: crate::ros::msgs::DiagnosticStatus) -> crate::ros::msgs::DiagnosticArray {
    use crate::ros::msgs as m;
    let (sec, nanosec) = crate::rt::clock::wall_time();
    m::DiagnosticArray {
        header: m::Header {
            stamp: m::Time { sec, nanosec },
            frame_id: String::new(),
        },
        status: vec![status],
    }
}

/// A `/tf` publisher and `robot_description` on `description_topic` (transient local,
/// published once: a late RViz still gets the URDF of `model`).
pub(crate) fn create_tf_and_description(
    node: &mut ros2_client::Node,
    description_topic: &str,
    model: &crate::model::ModelParams,
) -> anyhow::Result<(
    ros2_client::Publisher<crate::ros::msgs::TfMessage>,
    ros2_client::Publisher<crate::ros::msgs::StringMsg>,
)> {
    use crate::ros::bus::{publisher, qos_publisher};
    use crate::ros::msgs::{StringMsg, TfMessage};
    let tf = publisher::<TfMessage>(node, "/tf", &qos_publisher(10))?;
    let desc_qos = qos_publisher(1).durability(ros2_client::qos::Durability::TransientLocal);
    let description = publisher::<StringMsg>(node, description_topic, &desc_qos)?;
    let _ = description.publish(StringMsg {
        data: crate::model::urdf::to_urdf(model),
    });
    Ok((tf, description))
}

/// `tracing` to stderr, filtered by `RUST_LOG` (default `info`, with the DDS stack's
/// chatter at `warn`).
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,rustdds=error,ros2_client=error"));
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(filter)
        .try_init();
}

/// Who a node is and what it was started with: its ROS arguments, name, namespace,
/// fully qualified name, and its parameters (defaults < params files < `-p`), validated into
/// the node's typed view `P` — a refusal names the parameter and where its value came from.
pub struct NodeStart<P> {
    pub args: crate::ros::args::RosArgs,
    pub name: String,
    pub ns: String,
    pub fqn: String,
    pub map: crate::gains::ParamMap,
    pub params: P,
}

impl<P> NodeStart<P> {
    /// Parse `argv` for the node `default_name` and validate its parameters with `validate`.
    pub fn from_argv(
        argv: Vec<String>,
        default_name: &str,
        defaults: crate::gains::ParamMap,
        validate: impl Fn(&crate::gains::ParamMap) -> Result<P, crate::ros::node_params::NodeParamError>,
    ) -> anyhow::Result<Self> {
        Self::from_argv_completed(argv, default_name, defaults, |_, _| Vec::new(), validate)
    }

    /// [`NodeStart::from_argv`], with `complete` filling in defaults that depend on other
    /// parameters (e.g. on the model) after files and `-p` were applied; it returns the
    /// names it filled in.
    pub fn from_argv_completed(
        argv: Vec<String>,
        default_name: &str,
        defaults: crate::gains::ParamMap,
        complete: impl Fn(&mut crate::gains::ParamMap, &crate::ros::node_params::ParamSources) -> Vec<String>,
        validate: impl Fn(&crate::gains::ParamMap) -> Result<P, crate::ros::node_params::NodeParamError>,
    ) -> anyhow::Result<Self> {
        use crate::ros::node_params as np;
        let args = crate::ros::args::RosArgs::parse_for_node(argv, default_name)?;
        let name = args.node_name_or(default_name).to_string();
        let ns = args.namespace_or_root().to_string();
        let fqn = args.fully_qualified_node_name(default_name);
        let (mut map, mut sources) = np::collect_with_sources(defaults, &args, &fqn)?;
        for k in complete(&mut map, &sources) {
            sources.insert(k, "defaults (around the model)".to_string());
        }
        let params =
            validate(&map).map_err(|e| anyhow::anyhow!("{fqn}: invalid parameters: {}", np::explain(&e, &sources)))?;
        Ok(Self {
            args,
            name,
            ns,
            fqn,
            map,
            params,
        })
    }

    /// Log the start-up parameters `schema` does not know (from a file or `-p`): they are
    /// declared as given, but nothing reads them.
    pub fn warn_unknown(&self, schema: &crate::params::Schema) {
        let unknown = schema.unknown(&self.map);
        if !unknown.is_empty() {
            tracing::warn!(
                "{}: not parameters of {} (declared as given, unused): {}",
                self.fqn,
                schema.node,
                unknown.join(", ")
            );
        }
    }
}
