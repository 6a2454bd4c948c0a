//! `rpp_record`'s bag format against a bag written by the real ROS 2 Jazzy rosbag2 0.26.5
//! (`tests/fixtures/rosbag2-jazzy-mcap`, see `common::fixture_dir`; override the folder
//! with `RPP_ROSBAG2_FIXTURE`): type hashes, `ros2msg` schemas, channel metadata, the
//! `rosbag2` metadata records and `metadata.yaml`, byte for byte where the values are
//! the same.

use crate::common::fixture_dir;
use rpp_control::record::metadata::{BagMetadata, FileInfo, TopicCount, TopicMetadata, NO_START};
use rpp_control::record::qos::{profiles_yaml, QosProfileYaml};
use rpp_control::record::schema::ros2msg_schema;
use rpp_control::record::typehash::{parse_field_type, type_description_json, type_hash};
use rpp_control::record::writer::rosbag2_metadata_record;
use rpp_control::record::yaml::Yaml;
use serde_yaml::Value;

fn fixture_mcap() -> Vec<u8> {
    std::fs::read(fixture_dir().join("fixture_bag_0.mcap")).expect("fixture mcap")
}

fn fixture_metadata_text() -> String {
    std::fs::read_to_string(fixture_dir().join("metadata.yaml")).expect("fixture metadata.yaml")
}

fn fixture_metadata() -> Value {
    let v: Value = serde_yaml::from_str(&fixture_metadata_text()).expect("fixture yaml");
    v["rosbag2_bagfile_information"].clone()
}

fn summary() -> mcap::Summary {
    mcap::Summary::read(&fixture_mcap())
        .expect("read")
        .expect("fixture has a summary")
}

/// The five topics of the fixture, in its metadata.yaml order: (name, type, hash, count).
fn fixture_topics() -> Vec<(String, String, String, u64)> {
    fixture_metadata()["topics_with_message_count"]
        .as_sequence()
        .expect("topics")
        .iter()
        .map(|t| {
            let m = &t["topic_metadata"];
            (
                m["name"].as_str().unwrap().to_string(),
                m["type"].as_str().unwrap().to_string(),
                m["type_description_hash"].as_str().unwrap().to_string(),
                t["message_count"].as_u64().unwrap(),
            )
        })
        .collect()
}

#[test]
fn type_hashes_equal_the_fixtures_five() {
    let topics = fixture_topics();
    assert_eq!(topics.len(), 5);
    for (name, ty, hash, _) in &topics {
        assert!(hash.starts_with("RIHS01_") && hash.len() == 7 + 64, "{name}: {hash}");
        assert_eq!(&type_hash(ty).unwrap(), hash, "{name} ({ty})");
    }
    // and the channels' topic_type_hash metadata
    let s = summary();
    assert_eq!(s.channels.len(), 5);
    for ch in s.channels.values() {
        let ty = &ch.schema.as_ref().unwrap().name;
        assert_eq!(ch.metadata["topic_type_hash"], type_hash(ty).unwrap(), "{}", ch.topic);
    }
}

#[test]
fn type_description_json_is_rosidls_form() {
    let json = type_description_json("rosgraph_msgs/msg/Clock").unwrap();
    assert_eq!(
        json,
        "{\"type_description\": {\"type_name\": \"rosgraph_msgs/msg/Clock\", \"fields\": [{\"name\": \"clock\", \
         \"type\": {\"type_id\": 1, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \
         \"builtin_interfaces/msg/Time\"}}]}, \"referenced_type_descriptions\": [{\"type_name\": \
         \"builtin_interfaces/msg/Time\", \"fields\": [{\"name\": \"sec\", \"type\": {\"type_id\": 6, \"capacity\": 0, \
         \"string_capacity\": 0, \"nested_type_name\": \"\"}}, {\"name\": \"nanosec\", \"type\": {\"type_id\": 7, \
         \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"\"}}]}]}"
    );
    // field type ids (type_description_interfaces/FieldType)
    let id = |t: &str| parse_field_type(t).unwrap();
    assert_eq!(id("float64[]").type_id, 155);
    assert_eq!(id("string[]").type_id, 161);
    assert_eq!(id("byte").type_id, 16);
    assert_eq!(id("bool[]").type_id, 159);
    assert_eq!(id("char").type_id, 3);
    assert_eq!(id("int32[3]").type_id, 54);
    assert_eq!(id("int32[3]").capacity, 3);
    assert_eq!(id("float32[<=5]").type_id, 106);
    assert_eq!(id("float32[<=5]").capacity, 5);
    let bs = id("string<=10");
    assert_eq!((bs.type_id, bs.string_capacity), (21, 10));
    let n = id("std_msgs/Header");
    assert_eq!((n.type_id, n.nested_type_name.as_str()), (1, "std_msgs/msg/Header"));
    assert_eq!(id("trajectory_msgs/JointTrajectoryPoint[]").type_id, 145);
    // every type the recorder knows has a hash
    for m in rpp_control::ros::msgs::ALL_MESSAGES {
        assert!(type_hash(&m.ros_type()).is_ok(), "{}", m.ros_type());
    }
}

#[test]
fn ros2msg_schemas_equal_the_fixtures_byte_for_byte() {
    let s = summary();
    assert_eq!(s.schemas.len(), 4);
    for schema in s.schemas.values() {
        assert_eq!(schema.encoding, "ros2msg");
        let ours = ros2msg_schema(&schema.name).unwrap();
        let theirs = String::from_utf8(schema.data.to_vec()).unwrap();
        // the vendored .msg files themselves (msgs/ros2_std) give the same text
        assert_eq!(
            rpp_control::ros::msgs::ros2msg_full_text(&schema.name).unwrap(),
            theirs,
            "{}: msgs/ text",
            schema.name
        );
        if ours != theirs {
            let line = ours
                .lines()
                .zip(theirs.lines())
                .position(|(a, b)| a != b)
                .unwrap_or(ours.lines().count().min(theirs.lines().count()));
            panic!(
                "{}: schema differs at line {}: ours {:?} / rosbag2 {:?}",
                schema.name,
                line + 1,
                ours.lines().nth(line),
                theirs.lines().nth(line)
            );
        }
    }
    // every known type has a schema whose first part is its own definition
    for m in rpp_control::ros::msgs::ALL_MESSAGES {
        let text = ros2msg_schema(&m.ros_type()).unwrap();
        assert!(text.starts_with(rpp_control::record::schema::jazzy_definition(m)));
    }
}

#[test]
fn channel_metadata_equals_the_fixtures() {
    let s = summary();
    let qos = profiles_yaml(&[QosProfileYaml::default()]).emit();
    for ch in s.channels.values() {
        assert_eq!(ch.message_encoding, "cdr");
        let keys: Vec<&String> = ch.metadata.keys().collect();
        assert_eq!(keys, ["offered_qos_profiles", "topic_type_hash"], "{}", ch.topic);
        assert_eq!(ch.metadata["offered_qos_profiles"], qos, "{}", ch.topic);
    }
}

/// Our metadata for the fixture's values.
fn our_metadata_for_fixture() -> BagMetadata {
    let f = fixture_metadata();
    let file = &f["files"][0];
    let mut m = BagMetadata {
        topics: fixture_topics()
            .into_iter()
            .map(|(name, ty, _, count)| TopicCount {
                topic: TopicMetadata {
                    type_description_hash: type_hash(&ty).unwrap(),
                    name,
                    type_name: ty,
                    serialization_format: "cdr".into(),
                    offered_qos_profiles: profiles_yaml(&[QosProfileYaml::default()]),
                },
                message_count: count,
            })
            .collect(),
        relative_file_paths: vec!["fixture_bag_0.mcap".into()],
        files: vec![FileInfo {
            path: "fixture_bag_0.mcap".into(),
            starting_time_ns: file["starting_time"]["nanoseconds_since_epoch"].as_i64().unwrap(),
            duration_ns: file["duration"]["nanoseconds"].as_i64().unwrap(),
            message_count: file["message_count"].as_u64().unwrap(),
        }],
        ..BagMetadata::default()
    };
    m.recompute_totals();
    m
}

#[test]
fn metadata_yaml_reproduces_the_fixture_byte_for_byte() {
    let ours = our_metadata_for_fixture();
    assert_eq!(ours.metadata_yaml(), fixture_metadata_text());
    // and parsed, field by field
    let parsed: Value = serde_yaml::from_str(&ours.metadata_yaml()).unwrap();
    assert_eq!(parsed["rosbag2_bagfile_information"], fixture_metadata());
}

#[test]
fn rosbag2_metadata_records_equal_the_fixtures() {
    let bytes = fixture_mcap();
    let s = summary();
    assert_eq!(s.metadata_indexes.len(), 2);
    let records: Vec<mcap::records::Metadata> = s
        .metadata_indexes
        .iter()
        .map(|i| mcap::read::metadata(&bytes, i).unwrap())
        .collect();
    for r in &records {
        assert_eq!(r.name, "rosbag2");
        assert_eq!(r.metadata.keys().collect::<Vec<_>>(), ["serialized_metadata"]);
    }
    // the record at open: no topics, the file with no messages yet
    let initial = BagMetadata {
        relative_file_paths: vec!["fixture_bag_0.mcap".into()],
        files: vec![FileInfo {
            path: "fixture_bag_0.mcap".into(),
            starting_time_ns: NO_START,
            duration_ns: 0,
            message_count: 0,
        }],
        ..BagMetadata::default()
    };
    assert_eq!(
        rosbag2_metadata_record(&initial).metadata["serialized_metadata"],
        records[0].metadata["serialized_metadata"]
    );
    // the record at close: everything
    assert_eq!(
        rosbag2_metadata_record(&our_metadata_for_fixture()).metadata["serialized_metadata"],
        records[1].metadata["serialized_metadata"]
    );
}

#[test]
fn header_profile_and_layout_are_rosbag2s() {
    let s = summary();
    let stats = s.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, 603);
    assert_eq!(stats.metadata_count, 2);
    assert_eq!(s.chunk_indexes.iter().filter(|c| !c.compression.is_empty()).count(), 0);
    let bytes = fixture_mcap();
    let header = mcap::read::LinearReader::new(&bytes).unwrap().next().unwrap().unwrap();
    match header {
        mcap::records::Record::Header(h) => assert_eq!(h.profile, "ros2"),
        other => panic!("first record is {other:?}"),
    }
}

#[test]
fn yaml_emitter_rules() {
    let y = Yaml::map([
        ("a", Yaml::Seq(vec![])),
        ("b", Yaml::str("")),
        ("c", Yaml::null()),
        (
            "d",
            Yaml::Seq(vec![Yaml::map([("x", Yaml::int(1)), ("w", Yaml::str("two words"))])]),
        ),
        ("e", Yaml::str("true")),
    ]);
    assert_eq!(
        y.emit(),
        "a:\n  []\nb: \"\"\nc: ~\nd:\n  - x: 1\n    w: \"two words\"\ne: \"true\""
    );
    // what the emitter writes reads back as the same values
    let v: Value = serde_yaml::from_str(&y.emit()).unwrap();
    assert_eq!(v["b"], Value::String(String::new()));
    assert_eq!(v["e"], Value::String("true".into()));
    assert_eq!(Yaml::from_value(&v).emit(), y.emit());
}
