//! `rpp_record --reindex DIR`: repair a bag whose recorder was killed.
//!
//! Every `*.mcap` file of the directory is scanned ([`super::mcap_scan::scan`]). A file
//! without a valid summary is cut after its last good record (the last complete chunk
//! and its Message Indexes) and completed in place: Message Indexes the last chunk lacks,
//! a final `rosbag2` Metadata record, DataEnd, summary, Footer. Files that are complete are
//! not touched. Then `metadata.yaml` is (re)written from what the files hold: topics from
//! the channels (type = schema name, `offered_qos_profiles` and `topic_type_hash` from the
//! channel metadata), counts and times from the messages — like `ros2 bag reindex`.

use std::collections::BTreeMap;
use std::fs::OpenOptions;
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context as _, Result};

use super::mcap_scan::{repair_tail, scan, ScannedFile};
use super::metadata::{write_metadata_file, BagMetadata, FileInfo, TopicCount, TopicMetadata, NO_START};
use super::yaml::Yaml;

/// What happened to one file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FileReport {
    pub path: PathBuf,
    /// False: the file had a valid summary and was left as it was.
    pub repaired: bool,
    /// Bytes dropped from the end (a partial chunk or record).
    pub bytes_dropped: u64,
    pub messages: u64,
    pub chunks: usize,
    pub note: Option<String>,
}

#[derive(Clone, Debug)]
pub struct ReindexReport {
    pub files: Vec<FileReport>,
    pub metadata: BagMetadata,
}

/// `<base>_<N>.mcap` files of `dir`, by N (other `*.mcap` files after them, by name).
pub fn bag_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<(u64, String, PathBuf)> = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("cannot read {}", dir.display()))? {
        let path = e?.path();
        let Some(name) = path.file_name().map(|n| n.to_string_lossy().into_owned()) else {
            continue;
        };
        let Some(stem) = name.strip_suffix(".mcap") else {
            continue;
        };
        let n = stem
            .rsplit_once('_')
            .and_then(|(_, n)| n.parse::<u64>().ok())
            .unwrap_or(u64::MAX);
        files.push((n, name, path));
    }
    files.sort();
    Ok(files.into_iter().map(|(_, _, p)| p).collect())
}

fn file_info(name: &str, s: &ScannedFile) -> FileInfo {
    match s.time_range() {
        Some((a, b)) => FileInfo {
            path: name.to_string(),
            starting_time_ns: a as i64,
            duration_ns: (b - a) as i64,
            message_count: s.message_count(),
        },
        None => FileInfo {
            path: name.to_string(),
            starting_time_ns: NO_START,
            duration_ns: 0,
            message_count: 0,
        },
    }
}

/// The bag metadata described by the scanned files.
pub fn metadata_from_scans(scans: &[(String, ScannedFile)]) -> BagMetadata {
    let mut topics: Vec<TopicCount> = Vec::new();
    let mut index: BTreeMap<String, usize> = BTreeMap::new();
    for (_, s) in scans {
        let counts = s.channel_counts();
        for ch in s.channels.values() {
            let i = *index.entry(ch.topic.clone()).or_insert_with(|| {
                let type_name = s.schemas.get(&ch.schema_id).map(|x| x.name.clone()).unwrap_or_default();
                let qos = ch
                    .metadata
                    .get("offered_qos_profiles")
                    .and_then(|q| serde_yaml::from_str::<serde_yaml::Value>(q).ok())
                    .map(|v| match v {
                        serde_yaml::Value::Null => Yaml::Seq(Vec::new()),
                        v => Yaml::from_value(&v),
                    })
                    .unwrap_or(Yaml::Seq(Vec::new()));
                topics.push(TopicCount {
                    topic: TopicMetadata {
                        name: ch.topic.clone(),
                        type_name,
                        serialization_format: ch.message_encoding.clone(),
                        offered_qos_profiles: qos,
                        type_description_hash: ch.metadata.get("topic_type_hash").cloned().unwrap_or_default(),
                    },
                    message_count: 0,
                });
                topics.len() - 1
            });
            topics[i].message_count += counts.get(&ch.id).copied().unwrap_or(0);
        }
    }
    let files: Vec<FileInfo> = scans.iter().map(|(name, s)| file_info(name, s)).collect();
    let mut m = BagMetadata {
        relative_file_paths: files.iter().map(|f| f.path.clone()).collect(),
        files,
        topics,
        ..BagMetadata::default()
    };
    m.recompute_totals();
    m
}

/// Repair the bag in `dir` and rewrite its `metadata.yaml`.
pub fn reindex(dir: &Path) -> Result<ReindexReport> {
    if !dir.is_dir() {
        bail!("{} is not a directory", dir.display());
    }
    let paths = bag_files(dir)?;
    if paths.is_empty() {
        bail!("no .mcap files in {}", dir.display());
    }
    let mut scans: Vec<(String, ScannedFile)> = Vec::new();
    let mut reports = Vec::new();
    for path in &paths {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        match scan(&bytes) {
            Ok(s) => {
                reports.push(FileReport {
                    path: path.clone(),
                    repaired: !s.complete,
                    bytes_dropped: if s.complete { 0 } else { bytes.len() as u64 - s.good_end },
                    messages: s.message_count(),
                    chunks: s.chunks.len(),
                    note: s.stopped_because.clone().filter(|_| !s.complete),
                });
                scans.push((name, s));
            }
            Err(e) => {
                tracing::warn!("{}: skipped: {e:#}", path.display());
                reports.push(FileReport {
                    path: path.clone(),
                    repaired: false,
                    bytes_dropped: 0,
                    messages: 0,
                    chunks: 0,
                    note: Some(format!("skipped: {e:#}")),
                });
            }
        }
    }
    let meta = metadata_from_scans(&scans);
    for (name, s) in &scans {
        if s.complete {
            continue;
        }
        let path = dir.join(name);
        let mut record = BTreeMap::new();
        record.insert("serialized_metadata".to_string(), meta.serialized_metadata());
        let tail = repair_tail(s, &[("rosbag2".to_string(), record)]);
        let mut f = OpenOptions::new()
            .write(true)
            .open(&path)
            .with_context(|| format!("cannot open {} for writing", path.display()))?;
        f.set_len(s.good_end)?;
        f.seek(SeekFrom::Start(s.good_end))?;
        f.write_all(&tail)?;
        f.sync_all()?;
    }
    write_metadata_file(dir, &meta)?;
    Ok(ReindexReport {
        files: reports,
        metadata: meta,
    })
}
