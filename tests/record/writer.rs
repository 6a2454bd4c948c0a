//! The bag writer and `--reindex` without DDS: bags written from known payloads are read
//! back with the `mcap` crate (every message, summary, statistics, indexes); split files;
//! files cut off at arbitrary bytes are repaired; metadata.yaml has the fixture's
//! structure.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use crate::common::{fixture_dir, joints, tmpdir};
use ros2_client::dds::rustdds::serialization::{deserialize_from_cdr_with_rep_id, to_writer_with_rep_id};
use ros2_client::dds::rustdds::RepresentationIdentifier;
use rpp_control::record::mcap_scan;
use rpp_control::record::qos::QosProfileYaml;
use rpp_control::record::reindex::reindex;
use rpp_control::record::writer::{BagOptions, BagWriter, TopicDef};
use rpp_control::ros::msgs::{DiagnosticArray, DiagnosticStatus, Header, JointState, KeyValue, Time};
use serde_yaml::Value;

fn cdr<T: serde::Serialize>(v: &T) -> Vec<u8> {
    let mut out = vec![0x00, 0x01, 0x00, 0x00];
    to_writer_with_rep_id(&mut out, v, RepresentationIdentifier::CDR_LE).unwrap();
    out
}

fn decode<T: serde::de::DeserializeOwned>(data: &[u8]) -> T {
    assert_eq!(&data[..4], &[0, 1, 0, 0]);
    deserialize_from_cdr_with_rep_id::<T>(&data[4..], RepresentationIdentifier::CDR_LE)
        .unwrap()
        .0
}

fn joint_state(k: u32) -> JointState {
    JointState {
        header: Header {
            stamp: Time::new(100, k),
            frame_id: "base".into(),
        },
        name: joints().to_vec(),
        position: vec![0.5 - k as f64 * 1e-3, 0.1 + k as f64 * 1e-3, 0.5],
        velocity: vec![0.1, 0.2, 0.3],
        effort: vec![1.5, 49.05, 0.25],
    }
}

fn diagnostics(k: u32) -> DiagnosticArray {
    DiagnosticArray {
        header: Header {
            stamp: Time::new(100, k),
            frame_id: String::new(),
        },
        status: vec![DiagnosticStatus {
            level: DiagnosticStatus::OK,
            name: "rpp_controller: loop".into(),
            message: "ok".into(),
            hardware_id: "rpp".into(),
            values: vec![KeyValue::new("rate_hz", "1000.0"), KeyValue::new("k", k.to_string())],
        }],
    }
}

const T0: i64 = 1_797_080_448_000_000_000;

/// Writes `n` messages on two topics: joint_states every ms, diagnostics every 100th.
/// Returns the expected (topic, log time, publish time, sequence, data) in write order.
fn write_known(w: &mut BagWriter, n: u32) -> Vec<(String, i64, i64, u32, Vec<u8>)> {
    let js = w.add_topic(
        TopicDef::known(
            "/joint_states",
            "sensor_msgs/msg/JointState",
            vec![QosProfileYaml::default()],
        )
        .unwrap(),
    );
    let dg = w.add_topic(
        TopicDef::known(
            "/diagnostics",
            "diagnostic_msgs/msg/DiagnosticArray",
            vec![QosProfileYaml::default()],
        )
        .unwrap(),
    );
    let mut expected = Vec::new();
    let mut dseq = 0;
    for k in 0..n {
        let t = T0 + k as i64 * 1_000_000;
        let data = cdr(&joint_state(k));
        w.write(js, t + 50_000, t, k + 1, &data).unwrap();
        expected.push(("/joint_states".to_string(), t + 50_000, t, k + 1, data));
        if k % 100 == 0 {
            dseq += 1;
            let data = cdr(&diagnostics(k));
            w.write(dg, t + 60_000, t + 10_000, dseq, &data).unwrap();
            expected.push(("/diagnostics".to_string(), t + 60_000, t + 10_000, dseq, data));
        }
    }
    expected
}

type Msg = (String, i64, i64, u32, Vec<u8>);

fn read_all(path: &Path) -> (Vec<Msg>, mcap::Summary) {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
    let msgs = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (
                m.channel.topic.clone(),
                m.log_time as i64,
                m.publish_time as i64,
                m.sequence,
                m.data.to_vec(),
            )
        })
        .collect();
    (msgs, summary)
}

#[test]
fn a_written_bag_reads_back_with_every_message_and_its_summary() {
    let dir_tmp = tmpdir("roundtrip");
    let dir = dir_tmp.join("bag");
    let mut opts = BagOptions::new(&dir);
    opts.chunk_size = 64 * 1024; // several chunks
    let mut w = BagWriter::create(opts).unwrap();
    let expected = write_known(&mut w, 2000);
    let meta = w.finish().unwrap();
    let file = dir.join("bag_0.mcap");
    let (msgs, summary) = read_all(&file);
    assert_eq!(msgs, expected, "messages, in write order, byte for byte");
    // payloads decode to what was serialized
    assert_eq!(decode::<JointState>(&msgs[0].4), joint_state(0));
    assert_eq!(decode::<DiagnosticArray>(&msgs[1].4), diagnostics(0));
    // summary and statistics
    let stats = summary.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, 2020);
    assert_eq!(stats.schema_count, 2);
    assert_eq!(stats.channel_count, 2);
    assert_eq!(stats.metadata_count, 2);
    assert_eq!(stats.message_start_time as i64, T0 + 50_000);
    assert_eq!(stats.message_end_time as i64, T0 + 1999 * 1_000_000 + 50_000);
    let by_topic: BTreeMap<String, u64> = stats
        .channel_message_counts
        .iter()
        .map(|(id, n)| (summary.channels[id].topic.clone(), *n))
        .collect();
    assert_eq!(by_topic["/joint_states"], 2000);
    assert_eq!(by_topic["/diagnostics"], 20);
    assert!(
        summary.chunk_indexes.len() >= 3,
        "{} chunks",
        summary.chunk_indexes.len()
    );
    assert_eq!(stats.chunk_count as usize, summary.chunk_indexes.len());
    assert!(summary.chunk_indexes.iter().all(|c| c.compression.is_empty()));
    // message indexes cover every message
    let bytes = std::fs::read(&file).unwrap();
    let mut indexed = 0;
    for ci in &summary.chunk_indexes {
        let idx = summary.read_message_indexes(&bytes, ci).unwrap();
        indexed += idx.values().map(|v| v.len()).sum::<usize>();
    }
    assert_eq!(indexed, 2020);
    // schemas and channels as rosbag2 writes them
    for ch in summary.channels.values() {
        assert_eq!(ch.message_encoding, "cdr");
        let schema = ch.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(
            String::from_utf8(schema.data.to_vec()).unwrap(),
            rpp_control::record::schema::ros2msg_schema(&schema.name).unwrap()
        );
        assert_eq!(
            ch.metadata["topic_type_hash"],
            rpp_control::record::typehash::type_hash(&schema.name).unwrap()
        );
        assert!(ch.metadata["offered_qos_profiles"].starts_with("- history: unknown\n"));
    }
    // metadata
    assert_eq!(meta.message_count, 2020);
    assert_eq!(meta.files.len(), 1);
    assert_eq!(meta.starting_time_ns, T0 + 50_000);
    assert_eq!(meta.duration_ns, 1999 * 1_000_000);
    let on_disk = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
    assert_eq!(on_disk, meta.metadata_yaml());
    // the Header
    let first = mcap::read::LinearReader::new(&bytes).unwrap().next().unwrap().unwrap();
    match first {
        mcap::records::Record::Header(h) => {
            assert_eq!(h.profile, "ros2");
            assert!(h.library.starts_with("rpp_record"));
        }
        other => panic!("{other:?}"),
    }
    // the scanner agrees and sees a complete file
    let scan = mcap_scan::scan(&bytes).unwrap();
    assert!(scan.complete);
    assert_eq!(scan.message_count(), 2020);
}

/// Compare two YAML trees: same keys in the same order, same values except where
/// `varies(path)` says the value may differ.
fn same_structure(a: &Value, b: &Value, path: &str, varies: &dyn Fn(&str) -> bool) {
    match (a, b) {
        (Value::Mapping(x), Value::Mapping(y)) => {
            let kx: Vec<&Value> = x.keys().collect();
            let ky: Vec<&Value> = y.keys().collect();
            assert_eq!(kx, ky, "keys at {path}");
            for (k, v) in x {
                let key = k.as_str().unwrap_or("?");
                same_structure(v, &y[k], &format!("{path}/{key}"), varies);
            }
        }
        (Value::Sequence(x), Value::Sequence(y)) => {
            assert_eq!(x.len(), y.len(), "length at {path}");
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                same_structure(p, q, &format!("{path}[{i}]"), varies);
            }
        }
        _ => {
            if varies(path) {
                assert_eq!(
                    std::mem::discriminant(a),
                    std::mem::discriminant(b),
                    "kind of value at {path}: {a:?} vs {b:?}"
                );
            } else {
                assert_eq!(a, b, "value at {path}");
            }
        }
    }
}

#[test]
fn metadata_yaml_has_the_fixtures_structure_field_by_field() {
    // the fixture's topics, written by our writer (only times, counts and names differ)
    let fixture: Value =
        serde_yaml::from_str(&std::fs::read_to_string(fixture_dir().join("metadata.yaml")).unwrap()).unwrap();
    let topics = fixture["rosbag2_bagfile_information"]["topics_with_message_count"]
        .as_sequence()
        .unwrap()
        .clone();
    let dir_tmp = tmpdir("structure");
    let dir = dir_tmp.join("fixture_bag");
    let mut w = BagWriter::create(BagOptions::new(&dir)).unwrap();
    for t in &topics {
        let m = &t["topic_metadata"];
        let idx = w.add_topic(
            TopicDef::known(
                m["name"].as_str().unwrap(),
                m["type"].as_str().unwrap(),
                vec![QosProfileYaml::default()],
            )
            .unwrap(),
        );
        w.write(idx, T0 + idx as i64, T0, 1, &[0, 1, 0, 0, 0, 0, 0, 0]).unwrap();
    }
    w.finish().unwrap();
    let ours: Value = serde_yaml::from_str(&std::fs::read_to_string(dir.join("metadata.yaml")).unwrap()).unwrap();
    let varies = |p: &str| {
        p.ends_with("nanoseconds")
            || p.ends_with("nanoseconds_since_epoch")
            || p.ends_with("message_count")
            || p.contains("relative_file_paths")
            || p.ends_with("/path")
    };
    same_structure(&ours, &fixture, "", &varies);
    assert_eq!(
        ours["rosbag2_bagfile_information"]["files"][0]["path"].as_str(),
        Some("fixture_bag_0.mcap")
    );
}

#[test]
fn split_by_size_and_duration_lists_every_file() {
    for (name, size, dur) in [("size", 40_000u64, 0u64), ("duration", 0, 500_000_000)] {
        let dir_tmp = tmpdir(&format!("split_{name}"));
        let dir = dir_tmp.join("bag");
        let mut opts = BagOptions::new(&dir);
        opts.max_bag_size = size;
        opts.max_bag_duration_ns = dur;
        let mut w = BagWriter::create(opts).unwrap();
        let expected = write_known(&mut w, 2000);
        let meta = w.finish().unwrap();
        assert!(meta.files.len() >= 3, "{name}: {} files", meta.files.len());
        assert_eq!(meta.relative_file_paths.len(), meta.files.len());
        let mut all = Vec::new();
        for (i, f) in meta.files.iter().enumerate() {
            assert_eq!(f.path, format!("bag_{i}.mcap"));
            let (msgs, summary) = read_all(&dir.join(&f.path));
            assert_eq!(msgs.len() as u64, f.message_count);
            assert_eq!(summary.stats.as_ref().unwrap().message_count, f.message_count);
            if size > 0 && i + 1 < meta.files.len() {
                let len = std::fs::metadata(dir.join(&f.path)).unwrap().len();
                assert!(len < size * 2, "file {i}: {len} bytes");
            }
            if dur > 0 {
                assert!(f.duration_ns < dur as i64, "file {i}: {} ns", f.duration_ns);
            }
            // every file carries its own schemas and channels
            assert_eq!(summary.schemas.len(), 2);
            all.extend(msgs);
        }
        assert_eq!(all, expected, "{name}: all messages across the files");
        assert_eq!(meta.message_count, 2020);
    }
}

#[test]
fn a_cut_off_bag_is_repaired_up_to_its_last_complete_chunk() {
    // a complete bag, then copies of it cut at many byte positions
    let dir_tmp = tmpdir("cut");
    let dir = dir_tmp.join("bag");
    let mut opts = BagOptions::new(&dir);
    opts.chunk_size = 32 * 1024;
    let mut w = BagWriter::create(opts).unwrap();
    let expected = write_known(&mut w, 1500);
    w.finish().unwrap();
    let full = std::fs::read(dir.join("bag_0.mcap")).unwrap();
    let summary = mcap::Summary::read(&full).unwrap().unwrap();
    let data_end = summary
        .chunk_indexes
        .last()
        .map(|c| c.chunk_start_offset + c.chunk_length)
        .unwrap();
    let cuts: Vec<usize> = (1..40)
        .map(|i| (data_end as usize * i) / 40)
        .chain([data_end as usize, data_end as usize + 5, full.len() - 3])
        .collect();
    for cut in cuts {
        let bag_tmp = tmpdir(&format!("cut_{cut}"));
        let bag = bag_tmp.join("bag");
        std::fs::create_dir_all(&bag).unwrap();
        std::fs::write(bag.join("bag_0.mcap"), &full[..cut]).unwrap();
        // messages in the chunks that end before the cut
        let complete_chunks: Vec<_> = summary
            .chunk_indexes
            .iter()
            .filter(|c| (c.chunk_start_offset + c.chunk_length) as usize <= cut)
            .collect();
        let survivors: u64 = complete_chunks
            .iter()
            .map(|c| {
                summary
                    .read_message_indexes(&full, c)
                    .unwrap()
                    .values()
                    .map(|v| v.len() as u64)
                    .sum::<u64>()
            })
            .sum();
        assert!(mcap::Summary::read(&full[..cut]).is_err() || cut == full.len());
        let report = reindex(&bag).unwrap();
        assert!(report.files[0].repaired, "cut {cut}");
        let (msgs, s) = read_all(&bag.join("bag_0.mcap"));
        assert_eq!(msgs.len() as u64, survivors, "cut at {cut}");
        assert_eq!(
            &msgs[..],
            &expected[..msgs.len()],
            "cut at {cut}: the surviving messages"
        );
        assert_eq!(s.stats.as_ref().unwrap().message_count, survivors);
        assert_eq!(s.chunk_indexes.len(), complete_chunks.len());
        // metadata.yaml written and consistent
        let meta: Value = serde_yaml::from_str(&std::fs::read_to_string(bag.join("metadata.yaml")).unwrap()).unwrap();
        let info = &meta["rosbag2_bagfile_information"];
        assert_eq!(info["message_count"].as_u64(), Some(survivors));
        assert_eq!(info["version"].as_u64(), Some(9));
        if survivors > 0 {
            let names: Vec<&str> = info["topics_with_message_count"]
                .as_sequence()
                .unwrap()
                .iter()
                .map(|t| t["topic_metadata"]["name"].as_str().unwrap())
                .collect();
            assert!(names.contains(&"/joint_states"));
            assert!(info["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"].is_sequence());
        }
        // a second reindex leaves the now complete file alone
        let again = reindex(&bag).unwrap();
        assert!(!again.files[0].repaired);
    }
}

#[test]
fn a_bag_being_written_is_readable_up_to_the_last_flush() {
    // what a SIGKILL leaves: the file as it is on disk while the writer is still open
    let dir_tmp = tmpdir("live");
    let dir = dir_tmp.join("bag");
    let mut opts = BagOptions::new(&dir);
    opts.flush_interval = Duration::from_millis(20);
    let mut w = BagWriter::create(opts).unwrap();
    let js = w.add_topic(TopicDef::known("/joint_states", "sensor_msgs/msg/JointState", vec![]).unwrap());
    for k in 0..300u32 {
        w.write(js, T0 + k as i64, T0 + k as i64, k + 1, &cdr(&joint_state(k)))
            .unwrap();
        if k == 149 {
            std::thread::sleep(Duration::from_millis(30));
            w.tick().unwrap();
        }
    }
    // 150 messages are flushed, 150 wait in the open chunk
    let snapshot = std::fs::read(dir.join("bag_0.mcap")).unwrap();
    drop(w); // never finished, like a killed recorder
    let bag_tmp = tmpdir("live_copy");
    let bag = bag_tmp.join("bag");
    std::fs::create_dir_all(&bag).unwrap();
    std::fs::write(bag.join("bag_0.mcap"), &snapshot).unwrap();
    let scan = mcap_scan::scan(&snapshot).unwrap();
    assert!(!scan.complete);
    assert_eq!(scan.message_count(), 150);
    let report = reindex(&bag).unwrap();
    assert_eq!(report.metadata.message_count, 150);
    let (msgs, _) = read_all(&bag.join("bag_0.mcap"));
    assert_eq!(msgs.len(), 150);
    assert_eq!(decode::<JointState>(&msgs[149].4), joint_state(149));
    assert_eq!(report.metadata.topics[0].topic.offered_qos_profiles.emit(), "[]");
}

#[test]
fn reindex_of_the_rosbag2_fixture_keeps_its_mcap_and_rebuilds_its_metadata() {
    let src = fixture_dir();
    let bag_tmp = tmpdir("fixture");
    let bag = bag_tmp.join("fixture_bag");
    std::fs::create_dir_all(&bag).unwrap();
    let mcap_bytes = std::fs::read(src.join("fixture_bag_0.mcap")).unwrap();
    std::fs::write(bag.join("fixture_bag_0.mcap"), &mcap_bytes).unwrap();
    let report = reindex(&bag).unwrap();
    assert!(!report.files[0].repaired);
    assert_eq!(std::fs::read(bag.join("fixture_bag_0.mcap")).unwrap(), mcap_bytes);
    let ours: Value = serde_yaml::from_str(&std::fs::read_to_string(bag.join("metadata.yaml")).unwrap()).unwrap();
    let theirs: Value = serde_yaml::from_str(&std::fs::read_to_string(src.join("metadata.yaml")).unwrap()).unwrap();
    let (o, t) = (
        &ours["rosbag2_bagfile_information"],
        &theirs["rosbag2_bagfile_information"],
    );
    for key in [
        "version",
        "storage_identifier",
        "duration",
        "starting_time",
        "message_count",
        "relative_file_paths",
        "files",
        "compression_format",
        "compression_mode",
        "custom_data",
        "ros_distro",
    ] {
        assert_eq!(o[key], t[key], "{key}");
    }
    // the same topics (rosbag2 lists them in hash-map order)
    let by_name = |v: &Value| -> BTreeMap<String, Value> {
        v["topics_with_message_count"]
            .as_sequence()
            .unwrap()
            .iter()
            .map(|x| (x["topic_metadata"]["name"].as_str().unwrap().to_string(), x.clone()))
            .collect()
    };
    assert_eq!(by_name(o), by_name(t));
    // and cut off, it is repaired to its single chunk's 603 messages
    let cut_tmp = tmpdir("fixture_cut");
    let cut = cut_tmp.join("fixture_bag");
    std::fs::create_dir_all(&cut).unwrap();
    let summary = mcap::Summary::read(&mcap_bytes).unwrap().unwrap();
    let c = &summary.chunk_indexes[0];
    let end = (c.chunk_start_offset + c.chunk_length + 20) as usize; // into the message indexes
    std::fs::write(cut.join("fixture_bag_0.mcap"), &mcap_bytes[..end]).unwrap();
    let report = reindex(&cut).unwrap();
    assert!(report.files[0].repaired);
    assert_eq!(report.metadata.message_count, 603);
    let (msgs, s) = read_all(&cut.join("fixture_bag_0.mcap"));
    assert_eq!(msgs.len(), 603);
    assert_eq!(s.schemas.len(), 4);
}
