//! rosbag2's bag metadata (`metadata.yaml`, version 9 as ROS 2 Jazzy writes it) and its
//! copy in the MCAP `rosbag2` metadata record (`serialized_metadata`).
//!
//! Both are the same yaml-cpp emission of `rosbag2_storage::BagMetadata`; the file wraps
//! it under `rosbag2_bagfile_information:`. Key order, indentation, `[]`/`""`/`~` and the
//! missing final newline follow the Jazzy fixture (`tests/record/fixture.rs` rebuilds the
//! fixture's `metadata.yaml` byte for byte from its values).

use super::yaml::Yaml;

/// `starting_time` of a bag or file without messages (`time_point::max()`).
pub const NO_START: i64 = i64::MAX;

/// One recorded topic.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicMetadata {
    /// Fully resolved, e.g. `/joint_states`.
    pub name: String,
    /// `pkg/msg/Type`.
    pub type_name: String,
    /// Always `cdr` here.
    pub serialization_format: String,
    /// The offered QoS profiles as a YAML sequence.
    pub offered_qos_profiles: Yaml,
    /// `RIHS01_…`.
    pub type_description_hash: String,
}

#[derive(Clone, Debug, PartialEq)]
pub struct TopicCount {
    pub topic: TopicMetadata,
    pub message_count: u64,
}

/// One storage file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FileInfo {
    /// Relative to the bag directory.
    pub path: String,
    pub starting_time_ns: i64,
    pub duration_ns: i64,
    pub message_count: u64,
}

/// `rosbag2_storage::BagMetadata` (version 9).
#[derive(Clone, Debug, PartialEq)]
pub struct BagMetadata {
    pub version: u32,
    pub storage_identifier: String,
    pub duration_ns: i64,
    pub starting_time_ns: i64,
    pub message_count: u64,
    pub topics: Vec<TopicCount>,
    pub compression_format: String,
    pub compression_mode: String,
    pub relative_file_paths: Vec<String>,
    pub files: Vec<FileInfo>,
    pub ros_distro: String,
}

impl Default for BagMetadata {
    fn default() -> Self {
        Self {
            version: 9,
            storage_identifier: "mcap".into(),
            duration_ns: 0,
            starting_time_ns: NO_START,
            message_count: 0,
            topics: Vec::new(),
            compression_format: String::new(),
            compression_mode: String::new(),
            relative_file_paths: Vec::new(),
            files: Vec::new(),
            ros_distro: "jazzy".into(),
        }
    }
}

impl BagMetadata {
    /// The YAML tree, keys in rosbag2's order.
    pub fn to_yaml(&self) -> Yaml {
        let topics = self
            .topics
            .iter()
            .map(|t| {
                Yaml::map([
                    (
                        "topic_metadata",
                        Yaml::map([
                            ("name", Yaml::str(&t.topic.name)),
                            ("type", Yaml::str(&t.topic.type_name)),
                            ("serialization_format", Yaml::str(&t.topic.serialization_format)),
                            ("offered_qos_profiles", t.topic.offered_qos_profiles.clone()),
                            ("type_description_hash", Yaml::str(&t.topic.type_description_hash)),
                        ]),
                    ),
                    ("message_count", Yaml::int(t.message_count)),
                ])
            })
            .collect();
        let files = self
            .files
            .iter()
            .map(|f| {
                Yaml::map([
                    ("path", Yaml::str(&f.path)),
                    (
                        "starting_time",
                        Yaml::map([("nanoseconds_since_epoch", Yaml::int(f.starting_time_ns))]),
                    ),
                    ("duration", Yaml::map([("nanoseconds", Yaml::int(f.duration_ns))])),
                    ("message_count", Yaml::int(f.message_count)),
                ])
            })
            .collect();
        Yaml::map([
            ("version", Yaml::int(self.version)),
            ("storage_identifier", Yaml::str(&self.storage_identifier)),
            ("duration", Yaml::map([("nanoseconds", Yaml::int(self.duration_ns))])),
            (
                "starting_time",
                Yaml::map([("nanoseconds_since_epoch", Yaml::int(self.starting_time_ns))]),
            ),
            ("message_count", Yaml::int(self.message_count)),
            ("topics_with_message_count", Yaml::Seq(topics)),
            ("compression_format", Yaml::str(&self.compression_format)),
            ("compression_mode", Yaml::str(&self.compression_mode)),
            (
                "relative_file_paths",
                Yaml::Seq(self.relative_file_paths.iter().map(|p| Yaml::str(p)).collect()),
            ),
            ("files", Yaml::Seq(files)),
            ("custom_data", Yaml::null()),
            ("ros_distro", Yaml::str(&self.ros_distro)),
        ])
    }

    /// The text of the MCAP `rosbag2` metadata record's `serialized_metadata`.
    pub fn serialized_metadata(&self) -> String {
        self.to_yaml().emit()
    }

    /// The text of `metadata.yaml`.
    pub fn metadata_yaml(&self) -> String {
        Yaml::Map(vec![("rosbag2_bagfile_information".into(), self.to_yaml())]).emit()
    }

    /// Recompute the bag-level totals (start, duration, count) from `files`.
    pub fn recompute_totals(&mut self) {
        let with_msgs: Vec<&FileInfo> = self.files.iter().filter(|f| f.message_count > 0).collect();
        self.message_count = self.files.iter().map(|f| f.message_count).sum();
        if with_msgs.is_empty() {
            self.starting_time_ns = NO_START;
            self.duration_ns = 0;
        } else {
            let start = with_msgs.iter().map(|f| f.starting_time_ns).min().unwrap_or(NO_START);
            let end = with_msgs
                .iter()
                .map(|f| f.starting_time_ns.saturating_add(f.duration_ns))
                .max()
                .unwrap_or(start);
            self.starting_time_ns = start;
            self.duration_ns = end - start;
        }
    }
}

/// Write `metadata.yaml` into `dir` atomically (temporary file, then rename).
pub fn write_metadata_file(dir: &std::path::Path, meta: &BagMetadata) -> std::io::Result<()> {
    let tmp = dir.join(".metadata.yaml.tmp");
    std::fs::write(&tmp, meta.metadata_yaml())?;
    std::fs::rename(&tmp, dir.join("metadata.yaml"))
}
