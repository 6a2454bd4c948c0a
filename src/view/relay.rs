//! The relay: DDS raw readers (the recorder's, [`crate::record::recorder`]) feeding a
//! Foxglove WebSocket server (the official SDK, crate `foxglove`).
//!
//! * DDS side (tokio current-thread + LocalSet with the ros2-client spinner, as the
//!   recorder): discovery is looked at every [`DISCOVERY_PERIOD`]; a wanted topic is
//!   subscribed when its first publisher is seen, with the recorder's QoS rule
//!   ([`reader_qos`]), and advertised to the clients as a raw channel: encoding `cdr`,
//!   schema `pkg/msg/Name` with encoding `ros2msg` and the text `rpp_record` writes
//!   ([`ros2msg_schema`]). Every [`ViewOptions::take_period`] the readers are emptied and
//!   each sample's bytes — encapsulation header + CDR, as they came off the wire — are
//!   logged on its channel with the DDS receive time as log time. Nothing is decoded or
//!   re-encoded on the relayed path. With [`ViewOptions::max_rate_hz`] > 0 each topic goes
//!   out at most that often ([`super::rate::RateGate`]): a pass keeps only the newest
//!   sample of a topic and sends it when the topic's gate opens, so the clients get the
//!   newest sample at a rate a browser can draw (never an average, never a queue); every
//!   client gets the same stream.
//! * Served by the view itself: `robot_description` (std_msgs/String, the URDF of
//!   [`ViewOptions::model`], sent to each client when it subscribes — Foxglove has no
//!   latching, so this stands in for transient local) and `/tf` (tf2_msgs/TFMessage,
//!   [`super::tf::link_transforms`] of the newest `joint_states`, at most every
//!   [`ViewOptions::tf_period`]; plus the controller's reference as frame
//!   `tool0_setpoint` when `controller_state` is seen). `joint_states` is read for `/tf`
//!   even when it is not relayed.
//! * WebSocket side: the SDK's server on its own one-worker tokio runtime. Each client has
//!   a bounded queue of [`ViewOptions::client_queue`] messages; when it is full the oldest
//!   message is dropped (the SDK logs `outbox for client … full`, at most every 30 s) and a
//!   client whose control queue fills is disconnected, so a stalled or vanished client
//!   never blocks the DDS side or another client. A malformed client message is answered
//!   with an error status by the SDK. Logging a sample to a channel nobody subscribes to
//!   costs one atomic load.

use std::cell::RefCell;
use std::rc::Rc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering::Relaxed};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{ChannelBuilder, PartialMetadata, RawChannel, Schema, WebSocketServer};
use nalgebra::Vector3 as NVector3;
use ros2_client::dds::rustdds::{self, no_key, DomainParticipant, QosPolicies, QosPolicyBuilder, TopicKind};
use ros2_client::{NodeName, NodeOptions};
use tracing::{info, warn};

use super::rate::RateGate;
use super::tf;
use crate::model::{urdf, ModelParams};
use crate::record::recorder::{
    choose_type, discovered_ros_topics, message_for_dds_type, reader_qos, resolve_wanted, timestamp_ns, RawAdapter,
    RawSample, RECEIVE_COALESCING,
};
use crate::record::schema::ros2msg_schema;
use crate::ros::args::RosArgs;
use crate::ros::bus::make_context;
use crate::ros::msgs::{
    find_message, JointState, JointTrajectoryControllerState, MessageInfo, RosMessage, StringMsg, TfMessage, Time,
};

/// How often discovery is looked at.
pub const DISCOVERY_PERIOD: Duration = Duration::from_millis(100);
/// Default pause between passes over the readers.
pub const DEFAULT_TAKE_PERIOD: Duration = Duration::from_millis(20);
/// Default bound on `/tf`'s rate.
pub const DEFAULT_TF_PERIOD: Duration = Duration::from_millis(20);
/// Default per-client queue (messages): 0.34 s of 3 topics at 1 kHz.
pub const DEFAULT_CLIENT_QUEUE: usize = 1024;
/// Default bound on each relayed topic's rate (Hz): what a browser plots without falling
/// behind (Foxglove and Lichtblick warn of "high frequency topics" above 60 Hz).
pub const DEFAULT_MAX_RATE_HZ: f64 = 60.0;
/// Samples taken from one reader per pass, at most.
const MAX_TAKE_PER_PASS: usize = 20_000;

/// What to serve and where.
#[derive(Clone, Debug)]
pub struct ViewOptions {
    pub address: String,
    /// 0: any free port (printed).
    pub port: u16,
    /// Namespace for relative topic names (else the ROS arguments' `__ns`).
    pub ns: Option<String>,
    /// Topics as given; empty = the project's topics (unless `all`).
    pub topics: Vec<String>,
    pub all: bool,
    pub tf_period: Duration,
    pub take_period: Duration,
    /// At most this many messages per second per relayed topic (0: every message).
    pub max_rate_hz: f64,
    pub client_queue: usize,
    pub model: ModelParams,
    /// Stop after this long (else at SIGINT/SIGTERM).
    pub duration_s: Option<f64>,
}

/// Counts at exit.
#[derive(Clone, Debug, Default)]
pub struct ViewSummary {
    /// `(topic, received, sent to the clients)`: sent < received under `--max-rate` (and
    /// 0 for a topic read only for `/tf`).
    pub topics: Vec<(String, u64, u64)>,
    pub tf_published: u64,
    pub clients_seen: u64,
    /// Messages dropped for clients whose outbox (`--client-queue`) was full.
    pub dropped_for_slow_clients: u64,
}

impl ViewSummary {
    /// The line printed at exit.
    pub fn line(&self) -> String {
        let per: Vec<String> = self
            .topics
            .iter()
            .map(|(t, n, sent)| format!("{t} {n} (relayed {sent})"))
            .collect();
        format!(
            "rpp_view: received: {}; tf published: {}; clients: {}; dropped for slow clients: {}",
            if per.is_empty() { "none".into() } else { per.join(", ") },
            self.tf_published,
            self.clients_seen,
            self.dropped_for_slow_clients
        )
    }
}

/// The channel of `ros_type` on `topic`: `cdr` with its `ros2msg` schema.
pub fn raw_channel(ctx: &Arc<foxglove::Context>, topic: &str, ros_type: &str) -> Result<Arc<RawChannel>> {
    let schema = ros2msg_schema(ros_type).map_err(|e| anyhow::anyhow!("{e}"))?;
    ChannelBuilder::new(topic)
        .context(ctx)
        .message_encoding("cdr")
        .schema(Schema::new(ros_type, "ros2msg", schema.into_bytes()))
        .build_raw()
        .map_err(|e| anyhow::anyhow!("channel {topic}: {e}"))
}

/// Sends the latched messages (robot_description, the newest /tf) to a new subscriber.
struct Listener {
    description_topic: String,
    description: Arc<RawChannel>,
    description_cdr: Vec<u8>,
    tf: Arc<RawChannel>,
    last_tf: Arc<Mutex<Option<Vec<u8>>>>,
    clients: AtomicUsize,
    clients_seen: Arc<AtomicU64>,
}

impl ServerListener for Listener {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        let Some(sink) = client.sink_id() else {
            return;
        };
        if channel.topic() == self.description_topic {
            self.description.log_to_sink(&self.description_cdr, Some(sink));
        } else if channel.topic() == self.tf.topic() {
            let last = self.last_tf.lock().ok().and_then(|g| g.clone());
            if let Some(bytes) = last {
                self.tf.log_to_sink(&bytes, Some(sink));
            }
        }
    }

    fn on_client_connect(&self) {
        let n = self.clients.fetch_add(1, Relaxed) + 1;
        self.clients_seen.fetch_add(1, Relaxed);
        info!("client connected ({n} connected)");
    }

    fn on_client_disconnect(&self) {
        let n = self.clients.fetch_sub(1, Relaxed).saturating_sub(1);
        info!("client disconnected ({n} connected)");
    }
}

struct Wanted {
    name: String,
    expected: Option<&'static MessageInfo>,
    /// Relayed to the clients (else read only for `/tf`).
    relay: bool,
    subscribed: bool,
    warned: bool,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Role {
    Plain,
    JointStates,
    ControllerState,
}

struct Slot {
    name: String,
    reader: no_key::SimpleDataReader<RawSample, RawAdapter>,
    channel: Option<Arc<RawChannel>>,
    role: Role,
    received: u64,
    /// Relayed to the clients (after the rate bound).
    sent: u64,
    gate: RateGate,
    /// The newest sample not yet sent (bytes, log time ns) while the gate is shut.
    pending: Option<(Vec<u8>, u64)>,
}

struct Relay {
    participant: DomainParticipant,
    subscriber: rustdds::Subscriber,
    ctx: Arc<foxglove::Context>,
    wanted: Vec<Wanted>,
    all: bool,
    slots: Vec<Slot>,
    joint_states_topic: String,
    controller_state_topic: String,
    description_topic: String,
    base_height_m: f64,
    joint_names: [String; 3],
    tf_channel: Arc<RawChannel>,
    last_tf: Arc<Mutex<Option<Vec<u8>>>>,
    /// The bound on `/tf`'s rate.
    tf_gate: RateGate,
    max_rate_hz: f64,
    /// The TIME_BASED_FILTER the rate-bound readers ask for ([`view_reader_qos`]).
    time_filter: Option<Duration>,
    newest_js: Option<Vec<u8>>,
    newest_reference: Option<(Time, NVector3<f64>)>,
    tf_published: u64,
    bad_js_warned: bool,
}

impl Relay {
    fn take_all(&mut self) {
        let now = Instant::now();
        for slot in &mut self.slots {
            // Not drained: the readers are polled on a timer, never woken, and RustDDS's
            // notifications coalesce (one byte written until drained; a full channel is
            // "harmless"), so undrained they cost nothing. Draining cost a recvfrom per
            // reader per pass (1 050 a second in rpp_view) and re-armed a write in the
            // participant thread for the next sample.
            for _ in 0..MAX_TAKE_PER_PASS {
                let dcc = match slot.reader.try_take_one() {
                    Ok(Some(d)) => d,
                    Ok(None) => break,
                    Err(e) => {
                        warn!("{}: reader error: {e:?}", slot.name);
                        continue;
                    }
                };
                slot.received += 1;
                let data = dcc.sample.0;
                match slot.role {
                    Role::JointStates => self.newest_js = Some(data.clone()),
                    Role::ControllerState => {
                        if let Ok(cs) = tf::decode_cdr::<JointTrajectoryControllerState>(&data) {
                            let js = JointState {
                                name: cs.joint_names.clone(),
                                position: cs.reference.positions.clone(),
                                ..Default::default()
                            };
                            if let Some(q) = tf::joint_positions(&js, &self.joint_names) {
                                self.newest_reference = Some((cs.header.stamp, q));
                            }
                        }
                    }
                    Role::Plain => {}
                }
                if let Some(ch) = &slot.channel {
                    let log_ns = timestamp_ns(dcc.receive_instant).max(0) as u64;
                    if slot.gate.period().is_zero() {
                        ch.log_with_meta(&data, PartialMetadata::with_log_time(log_ns));
                        slot.sent += 1;
                    } else {
                        // rate-bound: the newest sample waits for the gate
                        slot.pending = Some((data, log_ns));
                    }
                }
            }
            if let (Some(ch), true) = (&slot.channel, slot.gate.ready(now)) {
                if let Some((data, log_ns)) = slot.pending.take() {
                    ch.log_with_meta(&data, PartialMetadata::with_log_time(log_ns));
                    slot.sent += 1;
                    slot.gate.sent(now);
                }
            }
        }
        self.maybe_publish_tf();
    }

    fn maybe_publish_tf(&mut self) {
        let now = Instant::now();
        if !self.tf_gate.ready(now) {
            return;
        }
        let Some(raw) = self.newest_js.take() else {
            return;
        };
        let js = match tf::decode_cdr::<JointState>(&raw) {
            Ok(js) => js,
            Err(e) => {
                if !self.bad_js_warned {
                    warn!("{}: cannot decode a joint state: {e}", self.joint_states_topic);
                    self.bad_js_warned = true;
                }
                return;
            }
        };
        let Some(q) = tf::joint_positions(&js, &self.joint_names) else {
            if !self.bad_js_warned {
                warn!(
                    "{}: a joint state without finite positions of {:?}: no /tf",
                    self.joint_states_topic, self.joint_names
                );
                self.bad_js_warned = true;
            }
            return;
        };
        let mut msg = TfMessage {
            transforms: tf::link_transforms(self.base_height_m, &q, js.header.stamp),
        };
        if let Some((_, q_ref)) = &self.newest_reference {
            msg.transforms
                .push(tf::setpoint_transform(self.base_height_m, q_ref, js.header.stamp));
        }
        match tf::encode_cdr(&msg) {
            Ok(bytes) => {
                self.tf_channel.log(&bytes);
                if let Ok(mut g) = self.last_tf.lock() {
                    *g = Some(bytes);
                }
                self.tf_published += 1;
                self.tf_gate.sent(now);
            }
            Err(e) => warn!("/tf: {e}"),
        }
    }

    fn poll_discovery(&mut self) {
        let by_topic = discovered_ros_topics(&self.participant);
        if self.all {
            for (name, offers) in &by_topic {
                // the view serves /tf and robot_description itself
                if self.wanted.iter().any(|w| w.name == *name)
                    || name == self.tf_channel.topic()
                    || *name == self.description_topic
                {
                    continue;
                }
                if let Some(info) = offers.iter().find_map(|(t, _)| message_for_dds_type(t)) {
                    self.wanted.push(Wanted {
                        name: name.clone(),
                        expected: Some(info),
                        relay: true,
                        subscribed: false,
                        warned: false,
                    });
                }
            }
        }
        for i in 0..self.wanted.len() {
            if self.wanted[i].subscribed || self.wanted[i].warned {
                continue;
            }
            let Some(offers) = by_topic.get(&self.wanted[i].name) else {
                continue;
            };
            let w = &mut self.wanted[i];
            let (info, matching) = match choose_type(&w.name, w.expected, offers, "rpp_view", "relayed") {
                Ok(x) => x,
                Err(why) => {
                    warn!("{why}");
                    w.warned = true;
                    continue;
                }
            };
            let (name, relay) = (w.name.clone(), w.relay);
            match self.subscribe(&name, info, &matching, relay) {
                Ok(()) => self.wanted[i].subscribed = true,
                Err(e) => {
                    warn!("{name}: cannot subscribe: {e:#}");
                    self.wanted[i].warned = true;
                }
            }
        }
    }

    fn subscribe(&mut self, name: &str, info: &'static MessageInfo, offers: &[QosPolicies], relay: bool) -> Result<()> {
        let qos = view_reader_qos(offers, self.time_filter);
        let dds_name = format!("rt{name}");
        let topic = self
            .participant
            .create_topic(dds_name.clone(), info.dds_type_name(), &qos, TopicKind::NoKey)
            .with_context(|| format!("topic {dds_name}"))?;
        let reader = self
            .subscriber
            .create_simple_datareader_no_key::<RawSample, RawAdapter>(&topic, Some(qos.clone()))
            .with_context(|| format!("reader on {dds_name}"))?;
        let channel = if relay {
            Some(raw_channel(&self.ctx, name, &info.ros_type())?)
        } else {
            None
        };
        let role = if name == self.joint_states_topic && info.ros_type() == JointState::ros_type() {
            Role::JointStates
        } else if name == self.controller_state_topic && info.ros_type() == JointTrajectoryControllerState::ros_type() {
            Role::ControllerState
        } else {
            Role::Plain
        };
        info!(
            "{} {name} ({}, {})",
            if relay { "relaying" } else { "reading (for /tf)" },
            info.ros_type(),
            if qos.is_reliable() { "reliable" } else { "best effort" }
        );
        self.slots.push(Slot {
            name: name.to_string(),
            reader,
            channel,
            role,
            received: 0,
            sent: 0,
            gate: RateGate::per_second(self.max_rate_hz),
            pending: None,
        });
        Ok(())
    }
}

/// The view's reader QoS: the recorder's rule ([`reader_qos`]); with a rate bound
/// (`time_filter` = the pause between passes, [`ViewOptions::take_period`]) a volatile
/// topic is read best-effort with TIME_BASED_FILTER `minimum_separation` = that pause. A
/// view relays only the newest sample per pass, so more would be taken and dropped, and a
/// lost sample is replaced by the next. RustDDS writers (the rpp nodes; patch 22 in
/// third_party/README.md) then send this reader at most one sample per separation: at the
/// defaults (60 Hz, a pass every 8.3 ms) 120 of the 1 kHz topics' 1 000 datagrams a second.
/// Other DDS writers may send every sample; the view's gate still bounds what it relays.
/// Transient-local topics keep the recorder's QoS (their history matters).
pub fn view_reader_qos(offers: &[QosPolicies], time_filter: Option<Duration>) -> QosPolicies {
    use rustdds::policy;
    let qos = reader_qos(offers);
    match time_filter {
        Some(t) if !t.is_zero() && matches!(qos.durability(), None | Some(policy::Durability::Volatile)) => qos
            .modify_by(
                &QosPolicyBuilder::new()
                    .reliability(policy::Reliability::BestEffort)
                    .time_based_filter(policy::TimeBasedFilter {
                        minimum_separation: rustdds::Duration::from(t),
                    })
                    .build(),
            ),
        _ => qos,
    }
}

/// Serve until SIGINT/SIGTERM or `opts.duration_s`: the topics to relay, the WebSocket
/// server, the DDS side, then the pass loop ([`serve`]).
pub fn run(opts: ViewOptions, args: &RosArgs) -> Result<ViewSummary> {
    let name = args.node_name_or("rpp_view").to_string();
    let ns = match &opts.ns {
        Some(ns) => crate::ros::args::normalize_namespace(ns).map_err(|e| anyhow::anyhow!("--ns: {e}"))?,
        None => args.namespace_or_root().to_string(),
    };
    let topics = Topics::resolve(&opts, args, &ns);
    let server = Server::start(&opts, &topics)?;

    // --- the DDS side
    rustdds::set_receive_coalescing(RECEIVE_COALESCING.min(opts.take_period));
    let (ros_ctx, domain) = make_context(args)?;
    info!("{}: domain {domain}", args.fully_qualified_node_name("rpp_view"));
    let node = ros_ctx.new_node(
        NodeName::new(&ns, &name)?,
        NodeOptions::new().enable_rosout(false).start_parameter_services(false),
    )?;
    let participant = ros_ctx.domain_participant();
    let subscriber = participant.create_subscriber(&QosPolicyBuilder::new().build())?;
    let Topics {
        mut wanted,
        joint_states,
        controller_state,
        description,
        tf,
    } = topics;
    wanted.retain(|w| w.name != tf && w.name != description);
    let relay = Rc::new(RefCell::new(Relay {
        participant,
        subscriber,
        ctx: server.ctx.clone(),
        wanted,
        all: opts.all,
        slots: Vec::new(),
        joint_states_topic: joint_states,
        controller_state_topic: controller_state,
        description_topic: description,
        base_height_m: opts.model.base_height_m,
        joint_names: opts.model.joint_names(),
        tf_channel: server.tf_channel.clone(),
        last_tf: server.last_tf.clone(),
        tf_gate: RateGate::new(opts.tf_period),
        max_rate_hz: opts.max_rate_hz,
        time_filter: (opts.max_rate_hz > 0.0).then_some(opts.take_period),
        newest_js: None,
        newest_reference: None,
        tf_published: 0,
        bad_js_warned: false,
    }));

    let (rt, local) = crate::ros::bus::runtime()?;
    let mut node = node;
    let loop_result: Result<()> = local.block_on(&rt, serve(&relay, &mut node, &opts));
    let summary = {
        let r = relay.borrow();
        ViewSummary {
            topics: r.slots.iter().map(|s| (s.name.clone(), s.received, s.sent)).collect(),
            tf_published: r.tf_published,
            clients_seen: server.clients_seen.load(Relaxed),
            dropped_for_slow_clients: foxglove::websocket::dropped_message_count(),
        }
    };
    drop(node);
    drop(local);
    drop(relay);
    server.stop();
    loop_result?;
    Ok(summary)
}

/// The topics of a view: those asked for (relayed), the joint states and the controller's
/// state (read for `/tf` and the setpoint frame, relayed only when asked for), and the two it
/// serves itself.
struct Topics {
    wanted: Vec<Wanted>,
    joint_states: String,
    controller_state: String,
    description: String,
    tf: String,
}

impl Topics {
    fn resolve(opts: &ViewOptions, args: &RosArgs, ns: &str) -> Self {
        let mut wanted: Vec<Wanted> = resolve_wanted(&opts.topics, opts.all, args, ns)
            .into_iter()
            .map(|(name, expected)| Wanted {
                name,
                expected,
                relay: true,
                subscribed: false,
                warned: false,
            })
            .collect();
        let joint_states = args.resolve_topic("joint_states", ns);
        let controller_state = args.resolve_topic("rpp_controller/controller_state", ns);
        for (topic, ty) in [
            (&joint_states, JointState::ros_type()),
            (&controller_state, JointTrajectoryControllerState::ros_type()),
        ] {
            if !wanted.iter().any(|w| w.name == *topic) {
                wanted.push(Wanted {
                    name: topic.clone(),
                    expected: find_message(&ty),
                    relay: false,
                    subscribed: false,
                    warned: false,
                });
            }
        }
        Self {
            wanted,
            joint_states,
            controller_state,
            description: args.resolve_topic("robot_description", ns),
            tf: "/tf".to_string(),
        }
    }

    /// What the start-up line says is relayed.
    fn relayed(&self, opts: &ViewOptions) -> String {
        if opts.all && opts.topics.is_empty() {
            return "all topics of known types".to_string();
        }
        self.wanted
            .iter()
            .filter(|w| w.relay)
            .map(|w| w.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The Foxglove WebSocket server, on its own runtime, with the channels the view serves
/// itself (`robot_description`, `/tf`).
struct Server {
    ws_rt: tokio::runtime::Runtime,
    handle: foxglove::WebSocketServerHandle,
    ctx: Arc<foxglove::Context>,
    tf_channel: Arc<foxglove::RawChannel>,
    last_tf: Arc<Mutex<Option<Vec<u8>>>>,
    clients_seen: Arc<AtomicU64>,
}

impl Server {
    fn start(opts: &ViewOptions, topics: &Topics) -> Result<Self> {
        let ws_rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("rpp_view_ws")
            .enable_all()
            .build()?;
        let ctx = foxglove::Context::new();
        let description = raw_channel(&ctx, &topics.description, &StringMsg::ros_type())?;
        let description_cdr = tf::encode_cdr(&StringMsg {
            data: urdf::to_urdf(&opts.model),
        })
        .map_err(|e| anyhow::anyhow!("robot_description: {e}"))?;
        let tf_channel = raw_channel(&ctx, &topics.tf, &TfMessage::ros_type())?;
        let last_tf = Arc::new(Mutex::new(None));
        let clients_seen = Arc::new(AtomicU64::new(0));
        let listener = Arc::new(Listener {
            description_topic: topics.description.clone(),
            description: description.clone(),
            description_cdr,
            tf: tf_channel.clone(),
            last_tf: last_tf.clone(),
            clients: AtomicUsize::new(0),
            clients_seen: clients_seen.clone(),
        });
        let server = WebSocketServer::new()
            .name("rpp_view")
            .bind(opts.address.clone(), opts.port)
            .context(&ctx)
            .message_backlog_size(opts.client_queue.max(1))
            .listener(listener)
            .tokio_runtime(ws_rt.handle());
        let handle = ws_rt
            .block_on(server.start())
            .map_err(|e| anyhow::anyhow!("cannot serve on {}:{}: {e}", opts.address, opts.port))?;
        let port = handle.port();
        // the line scripts and tests wait for
        println!("rpp_view: serving ws://{}:{port}", opts.address);
        info!(
            "relaying {} (+ {}, {}) with the {} model",
            topics.relayed(opts),
            topics.description,
            topics.tf,
            opts.model.name
        );
        Ok(Self {
            ws_rt,
            handle,
            ctx,
            tf_channel,
            last_tf,
            clients_seen,
        })
    }

    /// Stop serving (the clients are told), at most ~3 s.
    fn stop(self) {
        let shutdown = self.handle.stop();
        let _ = self
            .ws_rt
            .block_on(async { tokio::time::timeout(Duration::from_secs(2), shutdown.wait()).await });
        self.ws_rt.shutdown_timeout(Duration::from_secs(1));
    }
}

/// The pass loop: every `take_period` the newest samples relayed, discovery polled every
/// [`DISCOVERY_PERIOD`], drops for slow clients reported; until a signal or `duration_s`.
async fn serve(relay: &RefCell<Relay>, node: &mut ros2_client::Node, opts: &ViewOptions) -> Result<()> {
    let mut last_discovery: Option<Instant> = None;
    let mut drops = DropReport::default();
    let period = opts.take_period.max(Duration::from_millis(1));
    crate::ros::bus::passes_until_stopped(node, period, opts.duration_s, || {
        if last_discovery.is_none_or(|t| t.elapsed() >= DISCOVERY_PERIOD) {
            relay.borrow_mut().poll_discovery();
            last_discovery = Some(Instant::now());
        }
        drops.report(foxglove::websocket::dropped_message_count());
        relay.borrow_mut().take_all();
        Ok(())
    })
    .await
}

/// Drops for slow clients (counted by the SDK, patched): reported at most once a second.
struct DropReport {
    reported: u64,
    at: Instant,
}

impl Default for DropReport {
    fn default() -> Self {
        Self {
            reported: 0,
            at: Instant::now(),
        }
    }
}

impl DropReport {
    fn report(&mut self, dropped: u64) {
        if dropped > self.reported && self.at.elapsed() >= Duration::from_secs(1) {
            warn!(
                "dropped {} messages for slow clients (outbox of --client-queue full; {dropped} in all)",
                dropped - self.reported
            );
            self.reported = dropped;
            self.at = Instant::now();
        }
    }
}
