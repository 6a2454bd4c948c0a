//! DDS context, QoS profiles and topic creation shared by the nodes.
//!
//! QoS choices (bus.md): publishers are *reliable*, volatile, KeepLast(10), with
//! `WhenFull::Fail` so a slow subscriber can never block the publishing thread (the
//! sample is dropped and counted instead). Streaming subscriptions (`joint_states`,
//! `joint_commands`) are best-effort KeepLast(10): they match both reliable publishers
//! (rclpy's default, ros2_control) and best-effort sensor-data publishers, and the
//! newest sample wins anyway. Setpoints are reliable KeepLast(10), as rclpy publishes them.

use std::net::Ipv4Addr;

use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::dds::rustdds::DomainParticipantSecurityConfigFiles;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::ros2::Name;
use ros2_client::{Context, MessageTypeName, Node, QosProfile};

use super::args::domain_id_from_process_env;

/// True when discovery must stay on this host (`ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`,
/// Jazzy's variable, or the older `ROS_LOCALHOST_ONLY=1`).
pub fn localhost_only() -> bool {
    std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE")
        .map(|v| v.eq_ignore_ascii_case("LOCALHOST"))
        .unwrap_or(false)
        || std::env::var("ROS_LOCALHOST_ONLY").map(|v| v == "1").unwrap_or(false)
}

/// A DDS context on `ROS_DOMAIN_ID` (validated), loopback-only when asked, after SROS2's
/// environment is checked for this node's enclave (`args.enclave`, [`super::security`]):
/// under `ROS_SECURITY_STRATEGY=Enforce` a node that cannot be secured does not start.
///
/// Every endpoint created on it afterwards announces its ROS 2 type hash in USER_DATA
/// ([`super::type_hashes::announce_type_hashes`]).
pub fn make_context(args: &super::args::RosArgs) -> anyhow::Result<(Context, u16)> {
    use super::security::{plan_for_process, Plan, SecurityError};
    // the enclave and its directory when the participant is to be secured
    let secured = match plan_for_process(args.enclave.as_deref())? {
        Plan::Off => None,
        Plan::Unsecured { warning } => {
            tracing::warn!("{}: {warning}", args.fully_qualified_node_name("node"));
            None
        }
        Plan::Secured { enclave, dir, .. } => Some((enclave, dir)),
    };
    let domain = domain_id_from_process_env()?;
    super::type_hashes::announce_type_hashes()?;
    // what rmw_dds_common puts in every participant's USER_DATA, secured or not:
    // `enclave=<name>;` (the enclave in use, `/` by default)
    let enclave_in_use = super::security::enclave_name(&|k| std::env::var(k).ok(), args.enclave.as_deref());
    ros2_client::dds::rustdds::set_participant_user_data(format!("enclave={enclave_in_use};").into_bytes());
    let mut builder = DomainParticipantBuilder::new(domain);
    if localhost_only() {
        builder = builder.with_only_networks([Ipv4Addr::LOCALHOST]);
    }
    if let Some((_, dir)) = &secured {
        builder = builder.builtin_security(DomainParticipantSecurityConfigFiles::with_ros_default_names(
            dir,
            String::new(),
        ));
    }
    let dp = builder.build().map_err(|e| -> anyhow::Error {
        match &secured {
            Some((enclave, dir)) => SecurityError::Invalid {
                enclave: enclave.clone(),
                dir: dir.display().to_string(),
                why: e.to_string(),
            }
            .into(),
            None => e.into(),
        }
    })?;
    if let Some((enclave, _)) = &secured {
        tracing::info!(
            "{}: DDS Security on, enclave `{enclave}`",
            args.fully_qualified_node_name("node")
        );
    }
    Ok((Context::from_domain_participant(dp)?, domain))
}

/// Reliable, volatile, KeepLast(depth), never blocking.
pub fn qos_publisher(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Fail)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// Best-effort, volatile, KeepLast(depth): matches any publisher.
pub fn qos_stream_subscription(depth: usize) -> QosProfile {
    QosProfile::subscription_default().history(History::KeepLast { depth })
}

/// Reliable, volatile, KeepLast(depth) subscription (setpoints).
pub fn qos_reliable_subscription(depth: usize) -> QosProfile {
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::Fail)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// A ros2-client `Name` from a fully resolved topic name like `/arm/joint_states`.
pub fn topic_name(resolved: &str) -> anyhow::Result<Name> {
    let (ns, base) = match resolved.rfind('/') {
        Some(0) => ("/", &resolved[1..]),
        Some(i) => (&resolved[..i], &resolved[i + 1..]),
        None => ("/", resolved),
    };
    Ok(Name::new(ns, base)?)
}

/// Create a topic of ROS type `pkg/Type` on a resolved name.
pub fn topic(
    node: &mut Node,
    resolved: &str,
    pkg: &str,
    ty: &str,
    qos: &QosProfile,
) -> anyhow::Result<ros2_client::dds::rustdds::Topic> {
    Ok(node.create_topic(&topic_name(resolved)?, MessageTypeName::new(pkg, ty), qos)?)
}

/// A publisher of message type `M` (its ROS name from [`RosMessage`]: no type-name
/// strings at the call site) on a resolved topic name.
pub fn publisher<M: super::msgs::RosMessage + ros2_client::Message>(
    node: &mut Node,
    resolved: &str,
    qos: &QosProfile,
) -> anyhow::Result<ros2_client::Publisher<M>> {
    let t = topic(node, resolved, M::PACKAGE, M::NAME, qos)?;
    Ok(node.create_publisher::<M>(&t, None)?)
}

/// A subscription of message type `M` on a resolved topic name (see [`publisher`]).
pub fn subscription<M: super::msgs::RosMessage + ros2_client::Message + 'static>(
    node: &mut Node,
    resolved: &str,
    qos: &QosProfile,
) -> anyhow::Result<ros2_client::Subscription<M>> {
    let t = topic(node, resolved, M::PACKAGE, M::NAME, qos)?;
    Ok(node.create_subscription::<M>(&t, None)?)
}

/// The current-thread runtime and the local task set every node's I/O loop runs on.
pub fn runtime() -> anyhow::Result<(tokio::runtime::Runtime, tokio::task::LocalSet)> {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    Ok((rt, tokio::task::LocalSet::new()))
}

/// Start `node`'s ros2-client spinner (discovery, `ros_discovery_info`, parameters) as a
/// local task. Call inside the [`runtime`]'s local set.
pub fn spin(node: &mut Node) -> anyhow::Result<()> {
    let spinner = node.spinner()?;
    tokio::task::spawn_local(async move {
        let _ = spinner.spin().await;
    });
    Ok(())
}

/// A tool's loop (`rpp_record`, `rpp_view`): `node`'s spinner started, then `pass` every
/// `period` (a late tick delays the next, none are replayed) until SIGINT, SIGTERM or
/// `duration_s`; an error from `pass` ends it with that error. Call inside the
/// [`runtime`]'s local set.
pub async fn passes_until_stopped(
    node: &mut Node,
    period: std::time::Duration,
    duration_s: Option<f64>,
    mut pass: impl FnMut() -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    use tokio::signal::unix::{signal, SignalKind};
    spin(node)?;
    let mut sigint = signal(SignalKind::interrupt())?;
    let mut sigterm = signal(SignalKind::terminate())?;
    let mut tick = tokio::time::interval(period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let stop_at = duration_s.map(|s| tokio::time::Instant::now() + std::time::Duration::from_secs_f64(s.max(0.0)));
    let until = async move {
        match stop_at {
            Some(t) => tokio::time::sleep_until(t).await,
            None => std::future::pending::<()>().await,
        }
    };
    tokio::pin!(until);
    loop {
        tokio::select! {
            _ = sigint.recv() => { tracing::info!("SIGINT: stopping"); return Ok(()); }
            _ = sigterm.recv() => { tracing::info!("SIGTERM: stopping"); return Ok(()); }
            _ = &mut until => { tracing::info!("duration reached: stopping"); return Ok(()); }
            _ = tick.tick() => pass()?,
        }
    }
}
