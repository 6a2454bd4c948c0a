//! The recording node: DDS readers that hand raw samples to a writer thread.
//!
//! * Discovery: every [`DISCOVERY_PERIOD`] the participant's discovered writers are
//!   looked at. A wanted topic is subscribed when its first publisher is seen (as
//!   rosbag2 does), with the QoS adapted to the offers: reliable unless a publisher is
//!   best-effort, transient-local only if every publisher is; KeepLast([`READER_DEPTH`]).
//!   Its `offered_qos_profiles` are those publishers' QoS. With `-a` every discovered
//!   ROS topic (`rt/…`) whose type is known here is wanted.
//! * Receive side (tokio current-thread + LocalSet, with the ros2-client spinner): every
//!   [`TAKE_PERIOD`] the readers are emptied (samples wait in the readers' reliable
//!   KeepLast([`READER_DEPTH`]) history meanwhile, so wake-ups do not grow with the
//!   message rate), each sample as raw bytes (RustDDS hands over the payload after the
//!   4-byte encapsulation header and its representation id; the header is rebuilt as
//!   `id, 0x00 0x00`), stamped (log time = RustDDS's receive time, publish time = the
//!   writer's source timestamp) and sent as one batch per pass to the writer thread;
//!   at most [`RecordOptions::queue_capacity`] samples wait for it, a sample beyond
//!   that is counted as dropped, the receive side never blocks.
//! * Writer thread: every [`WRITER_NAP`] takes what the queue holds (polling, so a send
//!   never has to wake it) and writes it with [`BagWriter`], which closes a chunk and
//!   flushes the file at least every [`RecordOptions::flush_interval`].
//! * Wake-ups and per-sample syscalls are what a recorder pays for on a small machine, so
//!   there are few: the DDS event loop takes datagrams in batches and answers the
//!   writers' per-sample HEARTBEATs at most once per batch ([`RECEIVE_COALESCING`],
//!   patches of ours in `third_party/rustdds`), discovery is looked at on every 2nd take
//!   pass, and samples go to the writer thread in batches.
//!
//! At 3 topics x 1 kHz the recorder uses ~4-5 % of one core here: `benches/record_bench.py`
//! (Cyclone DDS publishers) and `benches/bus_bench.py --recorder-pairs` (the live nodes);
//! two thirds of it in RustDDS's receive thread (per-packet parsing and cache bookkeeping),
//! the rest taking and writing. The readers keep 1 s of samples at 1 kHz
//! ([`READER_DEPTH`]): a take thread stalled longer than that would lose the oldest.
//!
//! Limitation: RustDDS does not hand over the two encapsulation *options* bytes, so they
//! are written as `00 00`; Fast DDS and the Python cyclonedds binding send `00 00`, C
//! Cyclone DDS may put the CDR padding length there. The readers are created on the
//! node's participant directly, so `ros2 node info /rpp_record` does not list them.

use std::cell::RefCell;
use std::collections::{BTreeMap, HashSet};
use std::convert::Infallible;
use std::path::PathBuf;
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering::Relaxed};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context as _, Result};
use ros2_client::dds::rustdds::{
    self, no_key, policy, DomainParticipant, QosPolicies, QosPolicyBuilder, RepresentationIdentifier, Timestamp,
    TopicKind,
};
use ros2_client::{NodeName, NodeOptions};
use tracing::{info, warn};

use super::metadata::BagMetadata;
use super::qos::QosProfileYaml;
use super::writer::{BagOptions, BagWriter, TopicDef};
use crate::ros::args::RosArgs;
use crate::ros::bus::make_context;
use crate::ros::msgs::{find_message, MessageInfo, ALL_MESSAGES};

/// The project's topics (bus.md), relative to the namespace, with their types.
pub const PROJECT_TOPICS: &[(&str, &str)] = &[
    ("joint_states", "sensor_msgs/msg/JointState"),
    ("joint_commands", "sensor_msgs/msg/JointState"),
    ("rpp_controller/joint_trajectory", "trajectory_msgs/msg/JointTrajectory"),
    (
        "rpp_controller/controller_state",
        "control_msgs/msg/JointTrajectoryControllerState",
    ),
    ("rpp_controller/fuzzy_state", "rpp_msgs/msg/FuzzyPdState"),
    ("rpp_controller/adaptive_state", "rpp_msgs/msg/AdaptiveState"),
    ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
    ("/clock", "rosgraph_msgs/msg/Clock"),
];

/// How often the readers are emptied into the writer's queue (samples wait in the
/// readers' history meanwhile; taking in batches keeps wake-ups at 1/period, not one per
/// sample).
pub const TAKE_PERIOD: Duration = Duration::from_millis(50);
/// The writer thread's pause between passes over the queue.
pub const WRITER_NAP: Duration = Duration::from_millis(100);
/// The DDS event loop's receive coalescing (patched RustDDS, `third_party/README.md`):
/// after handling what the sockets held it sleeps this long, so a wake-up takes ~60
/// datagrams at 3 topics x 1 kHz instead of one. Log times are RustDDS's receive times,
/// so they lag the arrival by up to this much.
pub const RECEIVE_COALESCING: Duration = Duration::from_millis(20);
/// Samples taken from one reader per tick, at most.
const MAX_TAKE_PER_TICK: usize = 20_000;
/// How often discovery is looked at (every 2nd take pass; rosbag2 polls every 100 ms).
pub const DISCOVERY_PERIOD: Duration = Duration::from_millis(100);
const TAKES_PER_DISCOVERY: u32 = (DISCOVERY_PERIOD.as_millis() / TAKE_PERIOD.as_millis()) as u32;
/// History depth of the readers (samples waiting to be taken, per topic).
pub const READER_DEPTH: i32 = 1000;
/// Default queue between the receive side and the writer: 10 s of 3 topics at 1 kHz.
pub const DEFAULT_QUEUE_CAPACITY: usize = 30_000;

/// What to record and where.
#[derive(Clone, Debug)]
pub struct RecordOptions {
    /// Topics as given (relative names resolve in the node's namespace); empty = the
    /// project's topics (unless `all`).
    pub topics: Vec<String>,
    /// Record every discovered topic of a known type.
    pub all: bool,
    pub output: PathBuf,
    pub max_bag_size: u64,
    pub max_bag_duration_s: f64,
    /// Stop after this long (else at SIGINT/SIGTERM).
    pub duration_s: Option<f64>,
    pub queue_capacity: usize,
    pub flush_interval: Duration,
    pub chunk_size: u64,
}

/// Counts at the end of a recording.
#[derive(Clone, Debug)]
pub struct RecordSummary {
    pub dir: PathBuf,
    /// `(topic, received, written)` in recording order.
    pub topics: Vec<(String, u64, u64)>,
    pub received: u64,
    pub written: u64,
    /// Received but not written (queue overflow or write error).
    pub dropped: u64,
    pub metadata: Option<BagMetadata>,
    pub error: Option<String>,
}

impl RecordSummary {
    /// The line printed at exit.
    pub fn line(&self) -> String {
        let per: Vec<String> = self.topics.iter().map(|(t, _, w)| format!("{t} {w}")).collect();
        format!(
            "rpp_record: {}: {} topic(s): {}; received: {}, written: {}, dropped: {}",
            self.dir.display(),
            self.topics.len(),
            if per.is_empty() {
                "none".to_string()
            } else {
                per.join(", ")
            },
            self.received,
            self.written,
            self.dropped
        )
    }
}

// ---------------------------------------------------------------------------------------
// raw samples

/// A sample as it came off the wire: encapsulation header + CDR body.
pub struct RawSample(pub Vec<u8>);

pub struct RawAdapter;

#[derive(Clone)]
pub struct RawDecoder;

impl no_key::DeserializerAdapter<RawSample> for RawAdapter {
    type Error = Infallible;
    type Decoded = RawSample;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
            RepresentationIdentifier::CDR2_LE,
            RepresentationIdentifier::CDR2_BE,
            RepresentationIdentifier::D_CDR_LE,
            RepresentationIdentifier::D_CDR_BE,
        ]
    }

    fn transform_decoded(decoded: RawSample) -> RawSample {
        decoded
    }
}

impl no_key::DefaultDecoder<RawSample> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl<'de> no_key::Decode<'de, RawSample> for RawDecoder {
    type Error = Infallible;

    fn decode_bytes(self, input: &'de [u8], encoding: RepresentationIdentifier) -> Result<RawSample, Infallible> {
        let mut v = Vec::with_capacity(input.len() + 4);
        v.extend_from_slice(&encoding.to_bytes());
        v.extend_from_slice(&[0, 0]);
        v.extend_from_slice(input);
        Ok(RawSample(v))
    }
}

/// Nanoseconds since the epoch of an RTPS timestamp (rounded).
pub fn timestamp_ns(t: Timestamp) -> i64 {
    let ticks = t.to_ticks() as u128;
    (((ticks * 1_000_000_000) + (1 << 31)) >> 32) as i64
}

// ---------------------------------------------------------------------------------------

/// One received sample on its way to the bag.
struct Sample {
    topic: usize,
    log_ns: i64,
    pub_ns: i64,
    seq: u32,
    data: Vec<u8>,
}

enum WriterMsg {
    Topic(TopicDef),
    /// What one take pass got, in order; `queued` counts these samples until written.
    Batch(Vec<Sample>),
    Stop,
}

fn writer_thread(
    rx: Receiver<WriterMsg>,
    mut bag: BagWriter,
    failed: Arc<AtomicBool>,
    queued: Arc<AtomicUsize>,
) -> (BagWriter, Option<String>) {
    let mut error: Option<String> = None;
    let fail = |e: anyhow::Error, error: &mut Option<String>| {
        warn!("writing the bag failed: {e:#}");
        *error = Some(format!("{e:#}"));
        failed.store(true, Relaxed);
    };
    'outer: loop {
        // Poll instead of blocking in recv: a nap lets each pass take what came meanwhile.
        std::thread::sleep(WRITER_NAP);
        loop {
            match rx.try_recv() {
                Ok(WriterMsg::Topic(def)) => {
                    bag.add_topic(def);
                }
                Ok(WriterMsg::Batch(samples)) => {
                    let n = samples.len();
                    for x in samples {
                        if error.is_none() {
                            if let Err(e) = bag.write(x.topic, x.log_ns, x.pub_ns, x.seq, &x.data) {
                                fail(e, &mut error);
                            }
                        }
                    }
                    queued.fetch_sub(n, Relaxed);
                }
                Ok(WriterMsg::Stop) | Err(TryRecvError::Disconnected) => break 'outer,
                Err(TryRecvError::Empty) => break,
            }
        }
        if error.is_none() {
            if let Err(e) = bag.tick() {
                fail(e, &mut error);
            }
        }
    }
    (bag, error)
}

/// A topic the recorder wants.
struct Wanted {
    /// Resolved ROS name.
    name: String,
    /// The type it must have, if known beforehand.
    expected: Option<&'static MessageInfo>,
    subscribed: bool,
    warned: bool,
}

struct Shared {
    participant: DomainParticipant,
    subscriber: rustdds::Subscriber,
    wanted: Vec<Wanted>,
    all: bool,
    tx: SyncSender<WriterMsg>,
    /// Samples sent to the writer and not yet written (bounded by `capacity`).
    queued: Arc<AtomicUsize>,
    capacity: usize,
    /// Names of the recorded topics, by writer topic index.
    names: Vec<String>,
    readers: Vec<ReaderSlot>,
    dropped: Arc<AtomicU64>,
}

struct ReaderSlot {
    topic: usize,
    reader: no_key::SimpleDataReader<RawSample, RawAdapter>,
    received: u64,
}

/// The ROS topics (DDS name `rt/…` without the `rt`) that discovered writers publish, each
/// with every writer's (DDS type name, offered QoS).
pub fn discovered_ros_topics(participant: &DomainParticipant) -> BTreeMap<String, Vec<(String, QosPolicies)>> {
    let mut by_topic: BTreeMap<String, Vec<(String, QosPolicies)>> = BTreeMap::new();
    for w in &participant.discovered_writers() {
        let d = &w.publication_topic_data;
        if let Some(ros) = d.topic_name.strip_prefix("rt") {
            if ros.starts_with('/') {
                by_topic
                    .entry(ros.to_string())
                    .or_default()
                    .push((d.type_name.clone(), d.qos()));
            }
        }
    }
    by_topic
}

/// The type to subscribe `name` with, and the offers of that type: the expected type when
/// there is one (refused when the publishers offer another known type), else the one
/// discovered. `Err`: why not, for the log (`tool` and `what`: "rpp_record", "recorded").
pub fn choose_type(
    name: &str,
    expected: Option<&'static MessageInfo>,
    offers: &[(String, QosPolicies)],
    tool: &str,
    what: &str,
) -> Result<(&'static MessageInfo, Vec<QosPolicies>), String> {
    let discovered = offers.iter().find_map(|(t, _)| message_for_dds_type(t));
    let info = match (expected, discovered) {
        (Some(e), Some(d)) if e.ros_type() != d.ros_type() => {
            return Err(format!(
                "{name}: published as {} but expected {}: not {what}",
                d.ros_type(),
                e.ros_type()
            ))
        }
        (Some(e), _) => e,
        (None, Some(d)) => d,
        (None, None) => {
            return Err(format!(
                "{name}: type {} is not known to {tool}: not {what}",
                offers.first().map(|o| o.0.as_str()).unwrap_or("?")
            ))
        }
    };
    let matching = offers
        .iter()
        .filter(|(t, _)| *t == info.dds_type_name())
        .map(|(_, q)| q.clone())
        .collect();
    Ok((info, matching))
}

/// The known message whose DDS type name is `dds_type`.
pub fn message_for_dds_type(dds_type: &str) -> Option<&'static MessageInfo> {
    ALL_MESSAGES.iter().find(|m| m.dds_type_name() == dds_type)
}

/// The reader QoS for a topic with these offers: reliable unless a publisher is best
/// effort, transient local only if every publisher is, KeepLast([`READER_DEPTH`]).
pub fn reader_qos(offers: &[QosPolicies]) -> QosPolicies {
    let reliable = offers
        .iter()
        .all(|q| !matches!(q.reliability(), Some(policy::Reliability::BestEffort)));
    let transient = !offers.is_empty()
        && offers.iter().all(|q| {
            matches!(
                q.durability(),
                Some(
                    policy::Durability::TransientLocal | policy::Durability::Transient | policy::Durability::Persistent
                )
            )
        });
    let b = QosPolicyBuilder::new()
        .reliability(if reliable {
            policy::Reliability::Reliable {
                max_blocking_time: rustdds::Duration::from_millis(100),
            }
        } else {
            policy::Reliability::BestEffort
        })
        .durability(if transient {
            policy::Durability::TransientLocal
        } else {
            policy::Durability::Volatile
        })
        .history(policy::History::KeepLast { depth: READER_DEPTH });
    b.build()
}

impl Shared {
    /// (topic, samples received) for every topic subscribed, in subscription order.
    fn received_per_topic(&self) -> Vec<(String, u64)> {
        self.names
            .iter()
            .enumerate()
            .map(|(i, n)| {
                (
                    n.clone(),
                    self.readers.iter().filter(|r| r.topic == i).map(|r| r.received).sum(),
                )
            })
            .collect()
    }

    /// Take every sample the readers hold and queue it for the writer; returns how many.
    fn take_all(&mut self) -> usize {
        let mut n = 0;
        let room = self.capacity.saturating_sub(self.queued.load(Relaxed));
        let mut batch = Vec::new();
        for slot in &mut self.readers {
            // Not drained: the readers are polled on a timer, never woken, and RustDDS's
            // notifications coalesce (one byte written until drained; a full channel is
            // "harmless"), so undrained they cost nothing. Draining cost a recvfrom per
            // reader per pass (1 050 a second in rpp_view) and re-armed a write in the
            // participant thread for the next sample.
            for _ in 0..MAX_TAKE_PER_TICK {
                let dcc = match slot.reader.try_take_one() {
                    Ok(Some(d)) => d,
                    Ok(None) => break,
                    Err(e) => {
                        warn!("reader error: {e:?}");
                        continue;
                    }
                };
                slot.received += 1;
                n += 1;
                let log_ns = timestamp_ns(dcc.receive_instant);
                let pub_ns = dcc.write_options.source_timestamp().map(timestamp_ns).unwrap_or(log_ns);
                if batch.len() >= room {
                    self.dropped.fetch_add(1, Relaxed);
                    continue;
                }
                batch.push(Sample {
                    topic: slot.topic,
                    log_ns,
                    pub_ns,
                    seq: i64::from(dcc.sequence_number) as u32,
                    data: dcc.sample.0,
                });
            }
        }
        if !batch.is_empty() {
            let len = batch.len();
            self.queued.fetch_add(len, Relaxed);
            if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) =
                self.tx.try_send(WriterMsg::Batch(batch))
            {
                self.queued.fetch_sub(len, Relaxed);
                self.dropped.fetch_add(len as u64, Relaxed);
            }
        }
        n
    }

    /// Look at discovery: add `-a` topics, subscribe wanted topics that have publishers.
    fn poll_discovery(&mut self) {
        let by_topic = discovered_ros_topics(&self.participant);
        if self.all {
            let known: HashSet<String> = self.wanted.iter().map(|w| w.name.clone()).collect();
            for (name, offers) in &by_topic {
                if known.contains(name) {
                    continue;
                }
                if let Some(info) = offers.iter().find_map(|(t, _)| message_for_dds_type(t)) {
                    self.wanted.push(Wanted {
                        name: name.clone(),
                        expected: Some(info),
                        subscribed: false,
                        warned: false,
                    });
                }
            }
        }
        for i in 0..self.wanted.len() {
            if self.wanted[i].subscribed {
                continue;
            }
            let Some(offers) = by_topic.get(&self.wanted[i].name) else {
                continue;
            };
            let w = &mut self.wanted[i];
            let (info, matching) = match choose_type(&w.name, w.expected, offers, "rpp_record", "recorded") {
                Ok(x) => x,
                Err(why) => {
                    if !w.warned {
                        warn!("{why}");
                        w.warned = true;
                    }
                    continue;
                }
            };
            let name = w.name.clone();
            match self.subscribe(&name, info, &matching) {
                Ok(()) => self.wanted[i].subscribed = true,
                Err(e) => {
                    warn!("{name}: cannot subscribe: {e:#}");
                    self.wanted[i].warned = true;
                }
            }
        }
    }

    fn subscribe(&mut self, name: &str, info: &'static MessageInfo, offers: &[QosPolicies]) -> Result<()> {
        let qos = reader_qos(offers);
        let dds_name = format!("rt{name}");
        let topic = self
            .participant
            .create_topic(dds_name.clone(), info.dds_type_name(), &qos, TopicKind::NoKey)
            .with_context(|| format!("topic {dds_name}"))?;
        let reader = self
            .subscriber
            .create_simple_datareader_no_key::<RawSample, RawAdapter>(&topic, Some(qos.clone()))
            .with_context(|| format!("reader on {dds_name}"))?;
        let offered: Vec<QosProfileYaml> = offers.iter().map(QosProfileYaml::from_discovered).collect();
        let def = TopicDef::known(name, &info.ros_type(), offered)?;
        let idx = self.names.len();
        // the Topic message must reach the writer before any of its samples
        self.tx
            .send(WriterMsg::Topic(def))
            .map_err(|_| anyhow::anyhow!("the writer thread has stopped"))?;
        self.names.push(name.to_string());
        info!(
            "recording {name} ({}, {})",
            info.ros_type(),
            if qos.is_reliable() { "reliable" } else { "best effort" }
        );
        self.readers.push(ReaderSlot {
            topic: idx,
            reader,
            received: 0,
        });
        Ok(())
    }
}

/// The topics to want: `(resolved name, expected type)`.
pub fn wanted_topics(opts: &RecordOptions, args: &RosArgs, ns: &str) -> Vec<(String, Option<&'static MessageInfo>)> {
    resolve_wanted(&opts.topics, opts.all, args, ns)
}

/// The topics to want for `topics` as given (empty: the project's topics unless `all`):
/// `(resolved name, expected type)`.
pub fn resolve_wanted(
    topics: &[String],
    all: bool,
    args: &RosArgs,
    ns: &str,
) -> Vec<(String, Option<&'static MessageInfo>)> {
    let project: Vec<(String, &'static MessageInfo)> = PROJECT_TOPICS
        .iter()
        .filter_map(|(t, ty)| Some((args.resolve_topic(t, ns), find_message(ty)?)))
        .collect();
    let mut out: Vec<(String, Option<&'static MessageInfo>)> = Vec::new();
    if topics.is_empty() {
        if !all {
            out.extend(project.iter().map(|(n, i)| (n.clone(), Some(*i))));
        }
    } else {
        for t in topics {
            let name = args.resolve_topic(t, ns);
            let expected = project.iter().find(|(n, _)| *n == name).map(|(_, i)| *i);
            if !out.iter().any(|(n, _)| *n == name) {
                out.push((name, expected));
            }
        }
    }
    out
}

/// Record until SIGINT/SIGTERM or `opts.duration_s`.
/// "all topics of known types" or the wanted topics' names, for the start-up line.
fn what_is_recorded(opts: &RecordOptions, wanted: &[(String, Option<&'static MessageInfo>)]) -> String {
    if opts.all && opts.topics.is_empty() {
        "all topics of known types".to_string()
    } else {
        wanted.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>().join(", ")
    }
}

/// What the bag's writer thread is fed through and reports by.
type WriterHandles = (
    SyncSender<WriterMsg>,
    std::thread::JoinHandle<(BagWriter, Option<String>)>,
    Arc<AtomicBool>,
    Arc<AtomicUsize>,
);

/// The writer thread (`rpp_record_writer`) over `bag`: its channel (batches, one per take
/// pass, at most `capacity` queued), its handle, its failure flag and the count of samples
/// queued for it.
fn spawn_writer(bag: BagWriter, capacity: usize) -> Result<WriterHandles> {
    let (tx, rx) = sync_channel::<WriterMsg>(capacity);
    let failed = Arc::new(AtomicBool::new(false));
    let queued = Arc::new(AtomicUsize::new(0));
    let writer = {
        let failed = failed.clone();
        let queued = queued.clone();
        std::thread::Builder::new()
            .name("rpp_record_writer".into())
            .spawn(move || writer_thread(rx, bag, failed, queued))?
    };
    Ok((tx, writer, failed, queued))
}

pub fn run(opts: RecordOptions, args: &RosArgs) -> Result<RecordSummary> {
    let name = args.node_name_or("rpp_record").to_string();
    let ns = args.namespace_or_root().to_string();
    let fqn = args.fully_qualified_node_name("rpp_record");
    let wanted = wanted_topics(&opts, args, &ns);
    // Process-wide, before the participant (and its event loop) exists.
    rustdds::set_receive_coalescing(RECEIVE_COALESCING);
    let (ctx, domain) = make_context(args)?;
    let bag = BagWriter::create(bag_options(&opts))?;
    let dir = bag.dir().to_path_buf();
    info!(
        "{fqn}: domain {domain}, recording to {}: {}",
        dir.display(),
        what_is_recorded(&opts, &wanted)
    );
    let node = ctx.new_node(
        NodeName::new(&ns, &name)?,
        NodeOptions::new().enable_rosout(false).start_parameter_services(false),
    )?;
    let participant = ctx.domain_participant();
    let sub_qos = QosPolicyBuilder::new().build();
    let subscriber = participant.create_subscriber(&sub_qos)?;

    let (tx, writer, failed, queued) = spawn_writer(bag, opts.queue_capacity.max(16))?;
    let dropped = Arc::new(AtomicU64::new(0));
    let shared = Rc::new(RefCell::new(Shared {
        participant,
        subscriber,
        wanted: wanted
            .into_iter()
            .map(|(name, expected)| Wanted {
                name,
                expected,
                subscribed: false,
                warned: false,
            })
            .collect(),
        all: opts.all,
        tx: tx.clone(),
        queued,
        capacity: opts.queue_capacity.max(16),
        names: Vec::new(),
        readers: Vec::new(),
        dropped: dropped.clone(),
    }));

    let (rt, local) = crate::ros::bus::runtime()?;
    let mut node = node;
    let loop_result: Result<()> = local.block_on(&rt, async {
        // one timer for both, so this thread wakes 20 times a second
        let mut passes = 0u32;
        crate::ros::bus::passes_until_stopped(&mut node, TAKE_PERIOD, opts.duration_s, || {
            if passes % TAKES_PER_DISCOVERY == 0 {
                shared.borrow_mut().poll_discovery();
                if failed.load(Relaxed) {
                    anyhow::bail!("the bag could not be written");
                }
            }
            passes = passes.wrapping_add(1);
            shared.borrow_mut().take_all();
            Ok(())
        })
        .await?;
        // what the readers hold already was received: record it too
        shared.borrow_mut().take_all();
        Ok(())
    });
    let _ = tx.send(WriterMsg::Stop);
    drop(tx);
    let received = shared.borrow().received_per_topic();
    // drop the node while its spinner task still exists, so it can be told to stop
    drop(node);
    drop(local);
    drop(shared);
    let (bag, write_error) = writer
        .join()
        .map_err(|_| anyhow::anyhow!("the writer thread panicked"))?;
    let error = loop_result.err().map(|e| format!("{e:#}")).or(write_error);
    Ok(summarize(bag, dir, &received, dropped.load(Relaxed), error))
}

/// The bag's options from the command line's.
fn bag_options(opts: &RecordOptions) -> BagOptions {
    let mut bag_opts = BagOptions::new(&opts.output);
    bag_opts.max_bag_size = opts.max_bag_size;
    bag_opts.max_bag_duration_ns = (opts.max_bag_duration_s.max(0.0) * 1e9) as u64;
    bag_opts.flush_interval = opts.flush_interval;
    bag_opts.chunk_size = opts.chunk_size;
    bag_opts
}

/// Finish the bag and count: per topic received (`received`) and written; dropped is what
/// was received and not written, at least what the take passes dropped (`dropped`). The
/// first error (the loop's, the writer's, then finishing the bag) is the summary's.
fn summarize(
    bag: BagWriter,
    dir: std::path::PathBuf,
    received: &[(String, u64)],
    dropped: u64,
    error: Option<String>,
) -> RecordSummary {
    let counts = bag.counts();
    let (metadata, finish_error) = match bag.finish() {
        Ok(m) => (Some(m), None),
        Err(e) => (None, Some(format!("{e:#}"))),
    };
    let topics: Vec<(String, u64, u64)> = received
        .iter()
        .map(|(n, r)| {
            let w = counts.iter().find(|(t, _)| t == n).map(|(_, c)| *c).unwrap_or(0);
            (n.clone(), *r, w)
        })
        .collect();
    let total_received: u64 = topics.iter().map(|t| t.1).sum();
    let written: u64 = topics.iter().map(|t| t.2).sum();
    RecordSummary {
        dir,
        topics,
        received: total_received,
        written,
        dropped: total_received.saturating_sub(written).max(dropped),
        metadata,
        error: error.or(finish_error),
    }
}
