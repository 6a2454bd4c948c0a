//! ROS 2 services served in both request/reply mappings of the Jazzy RMWs: the raw
//! endpoints under the parameter services ([`super::param_services`]) and the lifecycle
//! services ([`super::lifecycle_services`]).
//!
//! `ros2-client` serves services only in one mapping at a time, so `ros2 param` or
//! `ros2 lifecycle` would hang under one of the RMWs. [`DualServices`] creates one request
//! reader and one reply writer per service and answers every request in the mapping it
//! came in (see `shared/design/bus.md`, "ros2 param under both Jazzy RMWs"):
//!
//! * **Cyclone** (`rmw_cyclonedds_cpp`): the payload is a 16-byte header (`u64` client
//!   guid = the client's request-writer instance handle, `i64` sequence number) followed
//!   by the CDR body; the reply echoes both before the reply body.
//! * **Enhanced** (`rmw_fastrtps_cpp`, RTI Connext, `ros2-client`): no header; the reply
//!   names the request in the `related_sample_identity` inline QoS.
//!
//! # Telling the mappings apart
//!
//! A request is read in the mapping of the RTPS vendor that sent it: Eclipse Cyclone DDS
//! (vendor id `01.10`) → Cyclone mapping; every other vendor (eProsima Fast DDS `01.0F`,
//! RustDDS `01.12`, Connext, ...) → Enhanced mapping. The vendor id is read from the
//! request writer's GUID as RustDDS hands it over with every sample
//! (`DeserializedCacheChange::writer_guid`, taken from the RTPS message header, not from
//! the payload or an inline QoS the client chose): DDSI-RTPS 2.3+ (§8.2.4.2)
//! requires the first two bytes of a participant's GUID prefix to be its vendor id, and
//! Cyclone, Fast DDS and RustDDS all do so (checked with the Python `cyclonedds` 11 peer:
//! prefix `01 10 ...`). The SPDP `vendorId` itself is not reachable through the public
//! API: RustDDS reports it only in `DomainParticipantStatusEvent::ParticipantDiscovered`
//! on the participant's single status queue, which `ros2-client`'s `Spinner` drains (and
//! whose matching events it needs), and its discovery database is private.
//!
//! Decoding is strict: the service's handler decodes the body with [`decode_exact`] as
//! the service's request type, which must consume the whole payload (up to 3 bytes of
//! CDR end padding). A request that does not decode in its mapping is dropped with a
//! `tracing::warn!` and never acted on, so a misread `set_parameters` or `change_state`
//! cannot change anything. (So a non-Cyclone client speaking the Cyclone mapping, e.g.
//! `ros2-client` with `ServiceMapping::Cyclone`, is not served: its header makes the
//! request fail the strict Enhanced decode.)
//!
//! # Design
//!
//! Raw RustDDS endpoints, one request reader and one reply writer per service, with byte
//! payloads — not two `ros2-client` `Server`s per service: a `Server` decodes in its own
//! mapping before its caller sees anything, exposes the sender only as an `RmwRequestId`
//! (for Enhanced that is the client-chosen `related_sample_identity`, for Cyclone it is
//! half rebuilt from the payload), and two servers on one name means two readers each
//! receiving, and trying to decode, every request. With one raw reader each request is
//! read once, classified by the transport-level writer GUID, decoded once in the right
//! mapping, and answered through a writer that serves both mappings (a Cyclone client
//! ignores replies whose header guid is not its own, a Fast DDS client those whose
//! `related_sample_identity` is not its own; Cyclone replies also carry
//! `related_sample_identity`, as `ros2-client` does, so its Enhanced clients skip them).
//!
//! A request is held back (at most [`REPLY_READER_WAIT`]) until the reply writer has
//! *matched* a reply reader of the requester's participant (its `PublicationMatched`
//! status), so that the volatile reply is not written before it can be delivered — the
//! race `rmw_cyclonedds` and `rmw_fastrtps` themselves guard against in
//! `rmw_send_response`. Discovery alone is not enough: the discovery database learns of
//! the reader before the writer's event loop has added it as a matched reader proxy, and
//! a reply written in between reaches nobody (seen as a hung `ros2 param get` under
//! Cyclone with default discovery, 1 in 72 runs, before this check).
//!
//! The endpoints are created on the node's DDS participant and listed in the node's
//! `ros_discovery_info` (vendored ros2-client's `register_external_endpoints`), so
//! `ros2 service list`, `ros2 lifecycle nodes` and the graph attribute them to the node.

use std::collections::{BTreeSet, VecDeque};
use std::convert::Infallible;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::{
    self, no_key, policy, DomainParticipant, QosPolicies, QosPolicyBuilder, RTPSEntity, RepresentationIdentifier,
    SampleIdentity, SequenceNumber, Timestamp, TopicDescription, TopicKind, WriteOptionsBuilder, GUID,
};
use ros2_client::{MessageTypeName, Name, Node, QosProfile};
use serde::de::DeserializeOwned;
use serde::Serialize;

/// RTPS vendor id of Eclipse Cyclone DDS.
pub const VENDOR_ECLIPSE_CYCLONE_DDS: [u8; 2] = [0x01, 0x10];
/// RTPS vendor id of eProsima Fast DDS.
pub const VENDOR_EPROSIMA_FAST_DDS: [u8; 2] = [0x01, 0x0F];
/// RTPS vendor id of RustDDS (what `ros2-client` speaks).
pub const VENDOR_RUSTDDS: [u8; 2] = [0x01, 0x12];

/// Longest a request waits for its requester's reply reader to be matched. Only a request
/// whose requester is not matched yet waits at all; the requester waits for the reply
/// anyway. (500 ms until a fresh-clone CI run, with a build beside it, had two of five
/// parallel `ros2 param dump` runs under Fast DDS hang silently for their 15 s: a reply
/// written before the match is one way to get that.)
pub const REPLY_READER_WAIT: Duration = Duration::from_secs(2);

/// Size of the Cyclone request/reply header: `u64` guid + `i64` sequence number.
const CYCLONE_HEADER_LEN: usize = 16;
/// CDR end padding a sender may leave after the last field.
const MAX_END_PADDING: usize = 3;
/// Samples taken from one reader per [`DualServices::poll`] call.
const MAX_TAKE_PER_POLL: usize = 64;
/// Requests held back waiting for their reply reader, at most.
const MAX_PENDING: usize = 256;
/// QoS history depth of the request readers and reply writers
/// (`rmw_qos_profile_services_default`: reliable, volatile, keep last 10).
const SERVICE_HISTORY_DEPTH: i32 = 10;
/// Longest a reply write may block on a full reliable send window.
const REPLY_MAX_BLOCKING: Duration = Duration::from_millis(10);

/// Errors creating a node's service endpoints.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// A DDS topic, reader or writer could not be created.
    #[error("cannot create {what}: {reason}")]
    Create {
        /// What was being created.
        what: String,
        /// The DDS error.
        reason: String,
    },
}

fn create_err(what: impl Into<String>, reason: impl std::fmt::Display) -> ServiceError {
    ServiceError::Create {
        what: what.into(),
        reason: reason.to_string(),
    }
}

/// Request/reply mapping of a service request.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RequestMapping {
    /// `rmw_cyclonedds_cpp`: 16-byte header in the payload.
    Cyclone,
    /// `rmw_fastrtps_cpp` / RPC over DDS "enhanced": `related_sample_identity` inline QoS.
    Enhanced,
}

/// The RTPS vendor id carried in the first two bytes of a GUID (prefix).
pub fn vendor_of(guid: GUID) -> [u8; 2] {
    let bytes = guid.to_bytes();
    [bytes[0], bytes[1]]
}

/// The vendor of the participant that wrote `writer`'s samples: what it announced in SPDP
/// (RustDDS patch 15), else the first two bytes of its GUID. Under DDS Security the GUID
/// prefix is derived from the participant's certificate and says nothing about the vendor
/// (a secured Cyclone client's prefix starts `9c 1f`, say), so the announcement decides.
pub fn writer_vendor(writer: GUID) -> [u8; 2] {
    let b = writer.to_bytes();
    let mut prefix = [0u8; 12];
    prefix.copy_from_slice(&b[..12]);
    ros2_client::dds::rustdds::remote_participant_vendor(prefix).unwrap_or_else(|| vendor_of(writer))
}

/// The mapping in which a request written by `writer` is read: Cyclone for the Eclipse
/// Cyclone DDS vendor id, Enhanced for every other vendor.
pub fn mapping_for_vendor(vendor: [u8; 2]) -> RequestMapping {
    if vendor == VENDOR_ECLIPSE_CYCLONE_DDS {
        RequestMapping::Cyclone
    } else {
        RequestMapping::Enhanced
    }
}
// ---------------------------------------------------------------------------------------
// Raw byte payloads for RustDDS.

/// A received request payload, undecoded.
pub struct RawSample {
    pub bytes: Vec<u8>,
    pub encoding: RepresentationIdentifier,
}

struct RawDeserializer;

#[derive(Clone)]
struct RawDecoder;

impl no_key::DeserializerAdapter<RawSample> for RawDeserializer {
    type Error = Infallible;
    type Decoded = RawSample;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[RepresentationIdentifier::CDR_LE, RepresentationIdentifier::CDR_BE]
    }

    fn transform_decoded(decoded: RawSample) -> RawSample {
        decoded
    }
}

impl no_key::DefaultDecoder<RawSample> for RawDeserializer {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl<'de> no_key::Decode<'de, RawSample> for RawDecoder {
    type Error = Infallible;

    fn decode_bytes(self, input_bytes: &'de [u8], encoding: RepresentationIdentifier) -> Result<RawSample, Infallible> {
        Ok(RawSample {
            bytes: input_bytes.to_vec(),
            encoding,
        })
    }
}

/// An encoded reply payload (always CDR little endian).
struct RawReply(rustdds::bytes::Bytes);

struct RawSerializer;

impl no_key::SerializerAdapter<RawReply> for RawSerializer {
    type Error = Infallible;

    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }

    fn to_bytes(value: &RawReply) -> Result<rustdds::bytes::Bytes, Infallible> {
        Ok(value.0.clone())
    }
}

// ---------------------------------------------------------------------------------------

/// One service of a node: `~/<name>` of type `<pkg>/srv/<ty>`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ServiceSpec {
    /// Base name under the node (`get_parameters`, `change_state`, ...).
    pub name: &'static str,
    /// Interface package (`rcl_interfaces`, `lifecycle_msgs`).
    pub pkg: &'static str,
    /// `srv`, or `action` for an action's services (`control_msgs::action::dds_::…`).
    pub namespace: &'static str,
    /// Service type name (`GetParameters`, `ChangeState`; an action's
    /// `FollowJointTrajectory_SendGoal`).
    pub ty: &'static str,
}

/// A request of service `index` (in the order the specs were given), its CDR body (any
/// Cyclone header already stripped) and encoding, handed to the caller's handler.
pub struct Request<'a> {
    pub index: usize,
    pub body: &'a [u8],
    pub encoding: RepresentationIdentifier,
    /// The name to answer it later with ([`DualServices::reply_later`]), if the handler
    /// defers it ([`Answer::Later`]).
    pub token: u64,
}

/// What a handler does with a request.
pub enum Answer {
    /// Reply now with this encoded body.
    Now(Vec<u8>),
    /// Reply later, with [`DualServices::reply_later`] and the request's `token` (an
    /// action's `get_result` for a goal still running).
    Later,
}

/// Request reader and reply writer of one service.
struct Endpoint {
    index: usize,
    /// `<node fqn>/<service>`, for logs.
    full_name: String,
    reader: no_key::SimpleDataReader<RawSample, RawDeserializer>,
    writer: no_key::DataWriter<RawReply, RawSerializer>,
    /// Remote readers the reply writer is matched with (from its status events).
    matched: Mutex<BTreeSet<GUID>>,
}

impl Endpoint {
    /// Apply the reply writer's pending `PublicationMatched` events to `matched`.
    fn update_matched(&self) {
        use ros2_client::dds::rustdds::StatusEvented as _;
        let mut matched = self.matched.lock().unwrap_or_else(|e| e.into_inner());
        while let Some(status) = self.writer.try_recv_status() {
            if let rustdds::dds::statusevents::DataWriterStatus::PublicationMatched { current, reader, .. } = status {
                if current.count_change() > 0 {
                    matched.insert(reader);
                } else if current.count_change() < 0 {
                    matched.remove(&reader);
                }
            }
        }
    }

    /// Whether the reply writer is matched with a reader of `requester`'s participant.
    fn matched_with(&self, requester: GUID) -> bool {
        let matched = self.matched.lock().unwrap_or_else(|e| e.into_inner());
        matched.iter().any(|g| g.prefix == requester.prefix)
    }
}

/// A request taken from DDS, not answered yet.
struct Pending {
    endpoint: usize,
    writer_guid: GUID,
    sequence_number: SequenceNumber,
    related: Option<SampleIdentity>,
    sample: RawSample,
    received: Instant,
}

/// How a request is to be answered.
#[derive(Clone, Copy)]
enum ReplyTo {
    Cyclone {
        guid: u64,
        seq: i64,
        identity: SampleIdentity,
    },
    Enhanced {
        identity: SampleIdentity,
    },
}

/// The services of one node, each served in both request mappings. See the module docs.
pub struct DualServices {
    participant: DomainParticipant,
    endpoints: Vec<Endpoint>,
    pending: Mutex<VecDeque<Pending>>,
    /// Requests whose handler deferred the reply: token → (endpoint, how to reply).
    deferred: Mutex<Vec<(u64, usize, ReplyTo)>>,
    next_token: AtomicU64,
    dropped: AtomicU64,
    answered: AtomicU64,
}

impl DualServices {
    /// Create the request reader and reply writer of every service in `specs` on `node`
    /// (`rq/<fqn>/<name>Request`, `rr/<fqn>/<name>Reply`, types
    /// `<pkg>::srv::dds_::<Ty>_Request_` / `_Response_`), and list them in the node's
    /// `ros_discovery_info`. A node serving the parameter services this way is created
    /// with `NodeOptions::start_parameter_services(false)`.
    pub fn new(node: &mut Node, specs: &[ServiceSpec]) -> Result<Self, ServiceError> {
        let participant = node_participant(node)?;
        let fqn = node.fully_qualified_name();
        let qos = service_qos();
        let subscriber = participant
            .create_subscriber(&qos)
            .map_err(|e| create_err("service subscriber", e))?;
        let publisher = participant
            .create_publisher(&qos)
            .map_err(|e| create_err("service publisher", e))?;
        let mut endpoints = Vec::with_capacity(specs.len());
        for (index, spec) in specs.iter().enumerate() {
            let full_name = format!("{}/{}", fqn.trim_end_matches('/'), spec.name);
            let request_topic = format!("rq{full_name}Request");
            let reply_topic = format!("rr{full_name}Reply");
            let rq = participant
                .create_topic(
                    request_topic.clone(),
                    format!("{}::{}::dds_::{}_Request_", spec.pkg, spec.namespace, spec.ty),
                    &qos,
                    TopicKind::NoKey,
                )
                .map_err(|e| create_err(format!("topic {request_topic}"), e))?;
            let rr = participant
                .create_topic(
                    reply_topic.clone(),
                    format!("{}::{}::dds_::{}_Response_", spec.pkg, spec.namespace, spec.ty),
                    &qos,
                    TopicKind::NoKey,
                )
                .map_err(|e| create_err(format!("topic {reply_topic}"), e))?;
            let reader = subscriber
                .create_simple_datareader_no_key::<RawSample, RawDeserializer>(&rq, Some(qos.clone()))
                .map_err(|e| create_err(format!("reader on {request_topic}"), e))?;
            let writer = publisher
                .create_datawriter_no_key::<RawReply, RawSerializer>(&rr, Some(qos.clone()))
                .map_err(|e| create_err(format!("writer on {reply_topic}"), e))?;
            endpoints.push(Endpoint {
                index,
                full_name,
                reader,
                writer,
                matched: Mutex::new(BTreeSet::new()),
            });
        }
        let readers: Vec<ros2_client::Gid> = endpoints
            .iter()
            .map(|e| ros2_client::Gid::from(e.reader.guid()))
            .collect();
        let writers: Vec<ros2_client::Gid> = endpoints
            .iter()
            .map(|e| ros2_client::Gid::from(e.writer.guid()))
            .collect();
        node.register_external_endpoints(&readers, &writers);
        tracing::debug!(node = %fqn, services = specs.len(), "services created (Cyclone + Enhanced mappings)");
        Ok(DualServices {
            participant,
            endpoints,
            pending: Mutex::new(VecDeque::new()),
            deferred: Mutex::new(Vec::new()),
            next_token: AtomicU64::new(1),
            dropped: AtomicU64::new(0),
            answered: AtomicU64::new(0),
        })
    }

    /// Call `wake` (on RustDDS's event-loop thread, RustDDS patch 24) whenever a request
    /// arrives for any of these services, so the node's loop can answer it then instead
    /// of polling: keep `wake` cheap and non-blocking (a `Notify`). A request already in
    /// a reader before this call wakes nobody: poll once after it.
    pub fn set_wake(&self, wake: &rustdds::DataListener) {
        for endpoint in &self.endpoints {
            endpoint.reader.set_data_listener(Some(wake.clone()));
        }
    }

    /// Whether a poll has work left that no arrival will announce: requests kept back
    /// while their requester's reply reader is not matched yet (they are answered within
    /// [`REPLY_READER_WAIT`]), or deferred replies ([`Answer::Later`]). Poll such services
    /// on a short period until it is false.
    pub fn busy(&self) -> bool {
        let pending = !self.pending.lock().unwrap_or_else(|e| e.into_inner()).is_empty();
        pending || !self.deferred.lock().unwrap_or_else(|e| e.into_inner()).is_empty()
    }

    /// Handle every pending request without blocking (a reply write waits at most
    /// 10 ms on a full reliable send window) and return how many were answered. `handle`
    /// decodes a request (with [`decode_exact`]), acts on it and returns the encoded reply
    /// body ([`encode`]), or why the request does not decode (it is dropped, unanswered).
    /// Call it from the node's loop when [`set_wake`](Self::set_wake)'s listener fired, and
    /// on a short period while [`busy`](Self::busy).
    pub fn poll(&self, handle: &mut dyn FnMut(Request<'_>) -> Result<Vec<u8>, String>) -> usize {
        self.poll_deferring(&mut |r| handle(r).map(Answer::Now))
    }

    /// [`DualServices::poll`] with handlers that may defer a reply ([`Answer::Later`]).
    pub fn poll_deferring(&self, handle: &mut dyn FnMut(Request<'_>) -> Result<Answer, String>) -> usize {
        let mut pending = self.pending.lock().unwrap_or_else(|e| e.into_inner());
        self.take_new(&mut pending);
        if pending.is_empty() {
            return 0;
        }
        let now = Instant::now();
        for endpoint in &self.endpoints {
            endpoint.update_matched();
        }
        let own_prefix = self.participant.guid().prefix;
        // Requesters still waiting for their reply reader: their later requests wait too,
        // so that each client's requests are handled in order.
        let mut waiting: Vec<GUID> = Vec::new();
        let mut answered = 0;
        let mut kept = VecDeque::with_capacity(pending.len());
        while let Some(request) = pending.pop_front() {
            let endpoint = &self.endpoints[request.endpoint];
            let requester = requester_guid(&request);
            let blocked = waiting.iter().any(|g| g.prefix == requester.prefix);
            let reader_known = requester.prefix == own_prefix || endpoint.matched_with(requester);
            let expired = now.duration_since(request.received) >= REPLY_READER_WAIT;
            if !expired && (blocked || !reader_known) {
                if !blocked {
                    waiting.push(requester);
                }
                kept.push_back(request);
                continue;
            }
            if !reader_known {
                tracing::debug!(
                    service = %endpoint.full_name,
                    "no reply reader of the requester matched yet; answering anyway"
                );
            }
            let waited = now.duration_since(request.received);
            if self.handle(endpoint, request, waited, handle) {
                answered += 1;
            }
        }
        *pending = kept;
        self.answered.fetch_add(answered as u64, Ordering::Relaxed);
        answered
    }

    /// Move every request DDS has for us into `pending`.
    fn take_new(&self, pending: &mut VecDeque<Pending>) {
        for (index, endpoint) in self.endpoints.iter().enumerate() {
            endpoint.reader.drain_read_notifications();
            for _ in 0..MAX_TAKE_PER_POLL {
                match endpoint.reader.try_take_one() {
                    Ok(None) => break,
                    Ok(Some(dcc)) => {
                        if pending.len() >= MAX_PENDING {
                            self.drop_request(endpoint, dcc.writer_guid, "too many pending requests");
                            continue;
                        }
                        let related = dcc.related_sample_identity();
                        pending.push_back(Pending {
                            endpoint: index,
                            writer_guid: dcc.writer_guid,
                            sequence_number: dcc.sequence_number,
                            related,
                            sample: dcc.into_value(),
                            received: Instant::now(),
                        });
                    }
                    Err(e) => {
                        self.dropped.fetch_add(1, Ordering::Relaxed);
                        tracing::warn!(service = %endpoint.full_name, "dropping an unreadable service request: {e}");
                    }
                }
            }
        }
    }

    /// Requests dropped so far (undecodable, wrong mapping, unreadable, overflow).
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Requests answered so far.
    pub fn answered(&self) -> u64 {
        self.answered.load(Ordering::Relaxed)
    }

    fn drop_request(&self, endpoint: &Endpoint, writer: GUID, reason: &str) {
        self.dropped.fetch_add(1, Ordering::Relaxed);
        tracing::warn!(
            service = %endpoint.full_name,
            writer = ?writer,
            vendor = %format_vendor(writer_vendor(writer)),
            "dropping service request: {reason}"
        );
    }

    /// Decode, act on and answer one request. Returns whether a reply was written.
    fn handle(
        &self,
        endpoint: &Endpoint,
        request: Pending,
        waited: Duration,
        handle: &mut dyn FnMut(Request<'_>) -> Result<Answer, String>,
    ) -> bool {
        let vendor = writer_vendor(request.writer_guid);
        let mapping = mapping_for_vendor(vendor);
        let RawSample { bytes, encoding } = &request.sample;
        let (reply_to, body) = match mapping {
            RequestMapping::Cyclone => {
                if bytes.len() < CYCLONE_HEADER_LEN {
                    let reason = format!(
                        "Cyclone-mapped request of {} bytes is shorter than its {CYCLONE_HEADER_LEN}-byte header",
                        bytes.len()
                    );
                    self.drop_request(endpoint, request.writer_guid, &reason);
                    return false;
                }
                let (guid, seq) = read_cyclone_header(&bytes[..CYCLONE_HEADER_LEN], *encoding);
                let identity = SampleIdentity {
                    writer_guid: request.writer_guid,
                    sequence_number: SequenceNumber::from(seq),
                };
                (ReplyTo::Cyclone { guid, seq, identity }, &bytes[CYCLONE_HEADER_LEN..])
            }
            RequestMapping::Enhanced => (
                ReplyTo::Enhanced {
                    identity: enhanced_identity(&request),
                },
                &bytes[..],
            ),
        };
        tracing::debug!(
            service = %endpoint.full_name,
            writer = ?request.writer_guid,
            vendor = %format_vendor(vendor),
            ?mapping,
            waited_ms = waited.as_millis() as u64,
            "service request"
        );
        let token = self.next_token.fetch_add(1, Ordering::Relaxed);
        let reply_body = match handle(Request {
            index: endpoint.index,
            body,
            encoding: *encoding,
            token,
        }) {
            Ok(Answer::Now(b)) => b,
            Ok(Answer::Later) => {
                let mut d = self.deferred.lock().unwrap_or_else(|e| e.into_inner());
                if d.len() >= MAX_PENDING {
                    d.remove(0);
                }
                d.push((token, request.endpoint, reply_to));
                return false;
            }
            Err(reason) => {
                let reason = format!("does not decode in the {mapping:?} mapping: {reason}");
                self.drop_request(endpoint, request.writer_guid, &reason);
                return false;
            }
        };
        self.write_reply(endpoint, reply_to, reply_body)
    }

    /// Answer the deferred request `token` with `body`; false if it is not (or no longer)
    /// waiting.
    pub fn reply_later(&self, token: u64, body: Vec<u8>) -> bool {
        let entry = {
            let mut d = self.deferred.lock().unwrap_or_else(|e| e.into_inner());
            let i = d.iter().position(|(t, _, _)| *t == token);
            i.map(|i| d.remove(i))
        };
        let Some((_, endpoint, reply_to)) = entry else {
            return false;
        };
        let ok = self.write_reply(&self.endpoints[endpoint], reply_to, body);
        if ok {
            self.answered.fetch_add(1, Ordering::Relaxed);
        }
        ok
    }

    /// Write `reply_body` as the reply `reply_to` says (Cyclone header or not).
    fn write_reply(&self, endpoint: &Endpoint, reply_to: ReplyTo, reply_body: Vec<u8>) -> bool {
        let (payload, identity) = match reply_to {
            ReplyTo::Cyclone { guid, seq, identity } => {
                let mut payload = Vec::with_capacity(CYCLONE_HEADER_LEN + reply_body.len());
                payload.extend_from_slice(&guid.to_le_bytes());
                payload.extend_from_slice(&seq.to_le_bytes());
                payload.extend_from_slice(&reply_body);
                (payload, identity)
            }
            ReplyTo::Enhanced { identity } => (reply_body, identity),
        };
        let options = WriteOptionsBuilder::new()
            .source_timestamp(Timestamp::now())
            .related_sample_identity(identity)
            .build();
        match endpoint.writer.write_with_options(RawReply(payload.into()), options) {
            Ok(_) => true,
            Err(e) => {
                tracing::warn!(service = %endpoint.full_name, "service reply not sent: {e}");
                false
            }
        }
    }
}

/// A topic writer of CDR bodies encoded by the caller, on a DDS type name of its choice
/// (an action's feedback and status topics: `pkg::action::dds_::…`), listed in the node's
/// `ros_discovery_info`.
pub struct RawWriter {
    writer: no_key::DataWriter<RawReply, RawSerializer>,
    topic: String,
}

impl RawWriter {
    /// A writer on DDS topic `topic` (`rt/…`) of DDS type `dds_type`; `transient_local`
    /// keeps the last `depth` samples for late readers, else volatile. Reliable.
    pub fn new(
        node: &mut Node,
        topic: &str,
        dds_type: &str,
        depth: i32,
        transient_local: bool,
    ) -> Result<Self, ServiceError> {
        let participant = node_participant(node)?;
        let qos = QosPolicyBuilder::new()
            .reliability(policy::Reliability::Reliable {
                max_blocking_time: rustdds::Duration::from_std(REPLY_MAX_BLOCKING),
            })
            .durability(if transient_local {
                policy::Durability::TransientLocal
            } else {
                policy::Durability::Volatile
            })
            .history(policy::History::KeepLast { depth })
            .build();
        let t = participant
            .create_topic(topic.to_string(), dds_type.to_string(), &qos, TopicKind::NoKey)
            .map_err(|e| create_err(format!("topic {topic}"), e))?;
        let writer = participant
            .create_publisher(&qos)
            .map_err(|e| create_err("publisher", e))?
            .create_datawriter_no_key::<RawReply, RawSerializer>(&t, Some(qos.clone()))
            .map_err(|e| create_err(format!("writer on {topic}"), e))?;
        node.register_external_endpoints(&[], &[ros2_client::Gid::from(writer.guid())]);
        Ok(Self {
            writer,
            topic: topic.to_string(),
        })
    }

    /// Write one sample (a CDR body, [`encode`]); a failure is logged.
    pub fn write(&self, body: Vec<u8>) {
        if let Err(e) = self.writer.write(RawReply(body.into()), None) {
            tracing::warn!(topic = %self.topic, "not sent: {e}");
        }
    }
}

/// The node's DDS participant, found through a topic the node already has
/// (`rt/parameter_events`, same type and QoS), as `Node` does not expose its `Context`.
fn node_participant(node: &Node) -> Result<DomainParticipant, ServiceError> {
    let name =
        Name::new("/", "parameter_events").map_err(|e| create_err("topic name /parameter_events", format!("{e:?}")))?;
    let qos = QosProfile::from(&*ros2_client::builtin_topics::parameter_events::QOS);
    let topic = node
        .create_topic(&name, MessageTypeName::new("rcl_interfaces", "ParameterEvent"), &qos)
        .map_err(|e| create_err("topic rt/parameter_events", e))?;
    topic
        .participant()
        .ok_or_else(|| create_err("services", "the node's DDS participant is gone"))
}

/// Reliable, volatile, keep last 10 (`rmw_qos_profile_services_default`).
fn service_qos() -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(policy::Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_std(REPLY_MAX_BLOCKING),
        })
        .durability(policy::Durability::Volatile)
        .history(policy::History::KeepLast {
            depth: SERVICE_HISTORY_DEPTH,
        })
        .build()
}

/// Who the reply is for: the client's reply reader if the request names it
/// (`rmw_fastrtps_cpp` puts it in `related_sample_identity`), else the request writer.
fn requester_guid(request: &Pending) -> GUID {
    match request.related {
        Some(r) if r.writer_guid != GUID::GUID_UNKNOWN => r.writer_guid,
        _ => request.writer_guid,
    }
}

/// The identity an Enhanced-mapping reply names in `related_sample_identity`, as
/// `rmw_fastrtps_cpp` and `ros2-client` servers build it: the request's
/// `related_sample_identity` where given, else the request sample's own identity.
fn enhanced_identity(request: &Pending) -> SampleIdentity {
    let own = SampleIdentity {
        writer_guid: request.writer_guid,
        sequence_number: request.sequence_number,
    };
    match request.related {
        None => own,
        Some(mut related) => {
            if related.writer_guid == GUID::GUID_UNKNOWN {
                related.writer_guid = own.writer_guid;
            }
            if related.sequence_number == SequenceNumber::UNKNOWN {
                related.sequence_number = own.sequence_number;
            }
            related
        }
    }
}

/// `(guid, seq)` of a Cyclone header, in the request's byte order.
fn read_cyclone_header(header: &[u8], encoding: RepresentationIdentifier) -> (u64, i64) {
    let mut guid = [0u8; 8];
    let mut seq = [0u8; 8];
    guid.copy_from_slice(&header[..8]);
    seq.copy_from_slice(&header[8..16]);
    if encoding == RepresentationIdentifier::CDR_BE {
        (u64::from_be_bytes(guid), i64::from_be_bytes(seq))
    } else {
        (u64::from_le_bytes(guid), i64::from_le_bytes(seq))
    }
}

/// Decode `T` from the whole of `bytes` (up to [`MAX_END_PADDING`] bytes may follow).
pub fn decode_exact<T: DeserializeOwned>(bytes: &[u8], encoding: RepresentationIdentifier) -> Result<T, String> {
    let (value, used) =
        rustdds::serialization::deserialize_from_cdr_with_rep_id::<T>(bytes, encoding).map_err(|e| e.to_string())?;
    let rest = bytes.len().saturating_sub(used);
    if rest > MAX_END_PADDING {
        return Err(format!("{rest} bytes left over after the {used}-byte message"));
    }
    Ok(value)
}

/// CDR little-endian bytes of a reply body.
pub fn encode<T: Serialize>(value: &T) -> Result<Vec<u8>, String> {
    let mut buffer = Vec::new();
    rustdds::serialization::to_writer_with_rep_id(&mut buffer, value, RepresentationIdentifier::CDR_LE)
        .map_err(|e| format!("cannot encode the reply: {e}"))?;
    Ok(buffer)
}

fn format_vendor(vendor: [u8; 2]) -> String {
    let name = match vendor {
        VENDOR_ECLIPSE_CYCLONE_DDS => " (Eclipse Cyclone DDS)",
        VENDOR_EPROSIMA_FAST_DDS => " (eProsima Fast DDS)",
        VENDOR_RUSTDDS => " (RustDDS)",
        _ => "",
    };
    format!("{:02x}.{:02x}{name}", vendor[0], vendor[1])
}
