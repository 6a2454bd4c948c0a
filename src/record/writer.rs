//! Writing a rosbag2 directory: `metadata.yaml` and `<dir>_<N>.mcap` files.
//!
//! Each MCAP file is laid out as the Jazzy rosbag2 MCAP plugin (libmcap) lays it out:
//! magic, Header (`ros2` profile), a `rosbag2` Metadata record with the bag's metadata at
//! open, the chunks (each channel's Schema and Channel records inside the chunk that holds
//! its first message, then its Messages), each chunk followed by its Message Indexes, the
//! final `rosbag2` Metadata record, DataEnd, and a summary section (Schemas, Channels,
//! Statistics, Chunk Indexes, Metadata Indexes, Summary Offsets) and Footer. Chunks are
//! uncompressed, as in the fixture.
//!
//! Chunks are assembled in memory and written in one piece when they are closed: when
//! they reach [`BagOptions::chunk_size`] or when [`BagOptions::flush_interval`] has passed
//! since the last one (checked on every write and [`BagWriter::tick`]), and the file is
//! flushed then, so a recorder killed at any moment leaves a file whose data section is
//! whole up to the last closed chunk (see `reindex`).
//!
//! Differences from rosbag2's bytes, none of which a reader depends on: the Header's
//! `library` names this writer; chunk and data-section CRCs are computed (libmcap in
//! rosbag2 leaves them 0); Message Indexes are written in channel-id order; `sequence`
//! is the RTPS sequence number the publisher gave the sample (rosbag2 Jazzy writes 0).

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use mcap::records::{MessageHeader, Metadata};

use super::metadata::{write_metadata_file, BagMetadata, FileInfo, TopicCount, TopicMetadata};
use super::qos::{profiles_yaml, QosProfileYaml};

/// The MCAP Header's `library` string.
pub const LIBRARY: &str = concat!("rpp_record ", env!("CARGO_PKG_VERSION"), " (mcap-rs 0.26)");

/// libmcap's default target chunk size, which rosbag2 uses.
pub const DEFAULT_CHUNK_SIZE: u64 = 768 * 1024;

/// A topic to record.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicDef {
    /// Fully resolved name.
    pub name: String,
    /// `pkg/msg/Type`.
    pub type_name: String,
    /// QoS of the publishers seen when the topic was added.
    pub offered_qos: Vec<QosProfileYaml>,
    /// `RIHS01_…`.
    pub type_hash: String,
    /// The `ros2msg` schema text.
    pub schema_text: String,
}

impl TopicDef {
    /// A topic of a known type, schema and hash from `msgs/`.
    pub fn known(name: &str, type_name: &str, offered_qos: Vec<QosProfileYaml>) -> Result<Self> {
        let info = crate::ros::msgs::find_message(type_name)
            .with_context(|| format!("topic {name}: type {type_name} is not known"))?;
        let ros_type = info.ros_type();
        Ok(Self {
            name: name.to_string(),
            type_hash: crate::ros::typehash::type_hash(&ros_type)?,
            schema_text: super::schema::ros2msg_schema(&ros_type)?,
            type_name: ros_type,
            offered_qos,
        })
    }

    fn qos_text(&self) -> String {
        profiles_yaml(&self.offered_qos).emit()
    }
}

/// Where and how to write.
#[derive(Clone, Debug)]
pub struct BagOptions {
    /// The bag directory (created; must not exist or be empty).
    pub dir: PathBuf,
    /// Split when a file reaches this many bytes (0: never).
    pub max_bag_size: u64,
    /// Split when a file spans this long (0: never).
    pub max_bag_duration_ns: u64,
    /// Close a chunk at this many bytes of records.
    pub chunk_size: u64,
    /// Close a chunk (and flush the file) at least this often while messages arrive.
    pub flush_interval: Duration,
}

impl BagOptions {
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self {
            dir: dir.into(),
            max_bag_size: 0,
            max_bag_duration_ns: 0,
            chunk_size: DEFAULT_CHUNK_SIZE,
            flush_interval: Duration::from_secs(1),
        }
    }
}

struct TopicState {
    def: TopicDef,
    count: u64,
}

struct OpenFile {
    writer: mcap::Writer<BufWriter<File>>,
    info: FileInfo,
    end_ns: i64,
    channels: HashMap<usize, u16>,
    schemas: HashMap<String, u16>,
    bytes: u64,
    last_flush: Instant,
    unflushed: bool,
}

/// Writes one bag directory.
pub struct BagWriter {
    opts: BagOptions,
    base: String,
    topics: Vec<TopicState>,
    closed_files: Vec<FileInfo>,
    current: Option<OpenFile>,
}

/// MCAP record overhead of one message (opcode, length, channel, sequence, two times) plus
/// its message-index entry.
const MESSAGE_OVERHEAD: u64 = 1 + 8 + 2 + 4 + 8 + 8 + 16;

impl BagWriter {
    /// Create the directory and open `<dir>_0.mcap`.
    pub fn create(opts: BagOptions) -> Result<Self> {
        let dir = &opts.dir;
        if dir.exists() {
            let non_empty = std::fs::read_dir(dir)
                .with_context(|| format!("cannot read {}", dir.display()))?
                .next()
                .is_some();
            if non_empty {
                bail!("output directory {} already exists and is not empty", dir.display());
            }
        }
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let base = bag_base_name(dir)?;
        let mut w = Self {
            opts,
            base,
            topics: Vec::new(),
            closed_files: Vec::new(),
            current: None,
        };
        w.open_next()?;
        write_metadata_file(&w.opts.dir, &w.metadata())?;
        Ok(w)
    }

    /// The bag directory.
    pub fn dir(&self) -> &Path {
        &self.opts.dir
    }

    /// Add a topic; returns its index for [`BagWriter::write`].
    pub fn add_topic(&mut self, def: TopicDef) -> usize {
        self.topics.push(TopicState { def, count: 0 });
        self.topics.len() - 1
    }

    /// Replace a topic's offered QoS (used for channels opened after this and metadata).
    pub fn set_offered_qos(&mut self, topic: usize, qos: Vec<QosProfileYaml>) {
        if let Some(t) = self.topics.get_mut(topic) {
            t.def.offered_qos = qos;
        }
    }

    /// Messages written per topic, in [`BagWriter::add_topic`] order.
    pub fn counts(&self) -> Vec<(String, u64)> {
        self.topics.iter().map(|t| (t.def.name.clone(), t.count)).collect()
    }

    /// Write one message: `data` is the whole CDR payload (encapsulation header first).
    pub fn write(
        &mut self,
        topic: usize,
        log_time_ns: i64,
        publish_time_ns: i64,
        sequence: u32,
        data: &[u8],
    ) -> Result<()> {
        if topic >= self.topics.len() {
            bail!("unknown topic index {topic}");
        }
        if self.should_split(log_time_ns) {
            self.split()?;
        }
        let opts_interval = self.opts.flush_interval;
        let cur = self.current.as_mut().context("bag writer is closed")?;
        let channel_id = match cur.channels.get(&topic) {
            Some(id) => *id,
            None => {
                let def = &self.topics[topic].def;
                let schema_id = match cur.schemas.get(&def.type_name) {
                    Some(id) => *id,
                    None => {
                        let id = cur
                            .writer
                            .add_schema(&def.type_name, "ros2msg", def.schema_text.as_bytes())?;
                        cur.schemas.insert(def.type_name.clone(), id);
                        id
                    }
                };
                let mut meta = BTreeMap::new();
                meta.insert("offered_qos_profiles".to_string(), def.qos_text());
                meta.insert("topic_type_hash".to_string(), def.type_hash.clone());
                let id = cur.writer.add_channel(schema_id, &def.name, "cdr", &meta)?;
                cur.channels.insert(topic, id);
                id
            }
        };
        let header = MessageHeader {
            channel_id,
            sequence,
            log_time: log_time_ns.max(0) as u64,
            publish_time: publish_time_ns.max(0) as u64,
        };
        if !cur.unflushed {
            // the flush interval runs from the first message of a chunk
            cur.last_flush = Instant::now();
        }
        cur.writer.write_to_known_channel(&header, data)?;
        cur.unflushed = true;
        cur.bytes += data.len() as u64 + MESSAGE_OVERHEAD;
        if cur.info.message_count == 0 {
            cur.info.starting_time_ns = log_time_ns;
            cur.end_ns = log_time_ns;
        } else {
            cur.info.starting_time_ns = cur.info.starting_time_ns.min(log_time_ns);
            cur.end_ns = cur.end_ns.max(log_time_ns);
        }
        cur.info.duration_ns = cur.end_ns - cur.info.starting_time_ns;
        cur.info.message_count += 1;
        self.topics[topic].count += 1;
        if cur.last_flush.elapsed() >= opts_interval {
            Self::flush_file(cur)?;
        }
        Ok(())
    }

    /// Close the open chunk and flush if the flush interval has passed. Call regularly.
    pub fn tick(&mut self) -> Result<()> {
        let interval = self.opts.flush_interval;
        if let Some(cur) = self.current.as_mut() {
            if cur.unflushed && cur.last_flush.elapsed() >= interval {
                Self::flush_file(cur)?;
            }
        }
        Ok(())
    }

    /// Close the open chunk and flush the file now.
    pub fn flush(&mut self) -> Result<()> {
        if let Some(cur) = self.current.as_mut() {
            Self::flush_file(cur)?;
        }
        Ok(())
    }

    fn flush_file(cur: &mut OpenFile) -> Result<()> {
        cur.writer.flush()?;
        cur.last_flush = Instant::now();
        cur.unflushed = false;
        Ok(())
    }

    fn should_split(&self, log_time_ns: i64) -> bool {
        let Some(cur) = self.current.as_ref() else {
            return false;
        };
        if cur.info.message_count == 0 {
            return false;
        }
        let size = self.opts.max_bag_size > 0 && cur.bytes >= self.opts.max_bag_size;
        let duration = self.opts.max_bag_duration_ns > 0
            && log_time_ns.saturating_sub(cur.info.starting_time_ns) >= self.opts.max_bag_duration_ns as i64;
        size || duration
    }

    /// Close the current file and open the next one.
    pub fn split(&mut self) -> Result<()> {
        self.close_current()?;
        self.open_next()?;
        write_metadata_file(&self.opts.dir, &self.metadata())?;
        Ok(())
    }

    fn open_next(&mut self) -> Result<()> {
        let index = self.closed_files.len();
        let name = format!("{}_{index}.mcap", self.base);
        let path = self.opts.dir.join(&name);
        let file = File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        let options = mcap::WriteOptions::new()
            .profile("ros2")
            .library(LIBRARY)
            .compression(None)
            .chunk_size(Some(self.opts.chunk_size))
            .use_chunks(true)
            .disable_seeking(true)
            .calculate_chunk_crcs(true)
            .calculate_data_section_crc(true)
            .calculate_summary_section_crc(true);
        let writer = options.create(BufWriter::with_capacity(256 * 1024, file))?;
        self.current = Some(OpenFile {
            writer,
            info: FileInfo {
                path: name,
                starting_time_ns: super::metadata::NO_START,
                duration_ns: 0,
                message_count: 0,
            },
            end_ns: 0,
            channels: HashMap::new(),
            schemas: HashMap::new(),
            bytes: 0,
            last_flush: Instant::now(),
            unflushed: false,
        });
        let meta = self.metadata();
        let cur = self.current.as_mut().context("no open file")?;
        cur.writer.write_metadata(&rosbag2_metadata_record(&meta))?;
        cur.writer.flush()?;
        Ok(())
    }

    fn close_current(&mut self) -> Result<()> {
        let meta = self.metadata();
        let Some(mut cur) = self.current.take() else {
            return Ok(());
        };
        cur.writer.write_metadata(&rosbag2_metadata_record(&meta))?;
        cur.writer.finish()?;
        let mut inner = cur.writer.into_inner();
        inner.flush()?;
        let file = inner.into_inner().map_err(|e| e.into_error())?;
        file.sync_data()?;
        self.closed_files.push(cur.info);
        Ok(())
    }

    /// The bag's metadata as of now (the open file included).
    pub fn metadata(&self) -> BagMetadata {
        let mut files = self.closed_files.clone();
        if let Some(cur) = self.current.as_ref() {
            files.push(cur.info.clone());
        }
        let mut m = BagMetadata {
            relative_file_paths: files.iter().map(|f| f.path.clone()).collect(),
            files,
            topics: self
                .topics
                .iter()
                .map(|t| TopicCount {
                    topic: TopicMetadata {
                        name: t.def.name.clone(),
                        type_name: t.def.type_name.clone(),
                        serialization_format: "cdr".into(),
                        offered_qos_profiles: profiles_yaml(&t.def.offered_qos),
                        type_description_hash: t.def.type_hash.clone(),
                    },
                    message_count: t.count,
                })
                .collect(),
            ..BagMetadata::default()
        };
        m.recompute_totals();
        m
    }

    /// Close the last file and write the final `metadata.yaml`.
    pub fn finish(mut self) -> Result<BagMetadata> {
        self.close_current()?;
        let meta = self.metadata();
        write_metadata_file(&self.opts.dir, &meta)?;
        Ok(meta)
    }
}

/// The `rosbag2` metadata record rosbag2's MCAP plugin writes.
pub fn rosbag2_metadata_record(meta: &BagMetadata) -> Metadata {
    let mut metadata = BTreeMap::new();
    metadata.insert("serialized_metadata".to_string(), meta.serialized_metadata());
    Metadata {
        name: "rosbag2".into(),
        metadata,
    }
}

/// The last path component of the (existing) bag directory: files are `<base>_<N>.mcap`.
pub fn bag_base_name(dir: &Path) -> Result<String> {
    let abs = std::fs::canonicalize(dir).with_context(|| format!("cannot resolve {}", dir.display()))?;
    let name = abs
        .file_name()
        .with_context(|| format!("cannot name a bag after {}", dir.display()))?
        .to_string_lossy()
        .into_owned();
    Ok(name)
}
