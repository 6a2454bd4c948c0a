//! RustDDS patch 5 (`third_party/README.md`): the USER_DATA registered for a type goes
//! out in the SEDP announcement of every reader and writer of that type, as the CDR
//! `sequence<octet>` ROS 2 puts there (`typehash=RIHS01_…;`), and types without an
//! entry announce none. Two participants on loopback; the second one's discovery sees
//! the first one's endpoints (`DomainParticipantStatusEvent::{Reader,Writer}Detected`).

use std::net::Ipv4Addr;
use std::time::{Duration, Instant};

use crate::common::dds_shared;
use ros2_client::dds::rustdds::{
    self, no_key, CDRDeserializerAdapter, CDRSerializerAdapter, DomainParticipantBuilder, DomainParticipantStatusEvent,
    QosPolicyBuilder, StatusEvented, TopicKind,
};
use rpp_control::ros::type_hashes::{dds_type_hashes, user_data_for};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Num {
    i: u32,
}

/// CDR `sequence<octet>` in little endian: u32 length, the bytes, zero padding to 4.
fn cdr_octets(bytes: &[u8]) -> Vec<u8> {
    let mut v = (bytes.len() as u32).to_le_bytes().to_vec();
    v.extend_from_slice(bytes);
    while v.len() % 4 != 0 {
        v.push(0);
    }
    v
}

#[test]
fn registered_user_data_is_announced_per_type() {
    let _dds = dds_shared();
    let hash = dds_type_hashes()
        .unwrap()
        .into_iter()
        .find(|(dds, _)| dds == "sensor_msgs::msg::dds_::JointState_")
        .map(|(_, h)| h)
        .unwrap();
    let ud = user_data_for(&hash);
    // the type name is this test's own, so no other test's registration interferes
    rustdds::set_type_user_data("rpp_test::msg::dds_::Tagged_", ud.clone());

    let domain = 230 + (std::process::id() % 3) as u16;
    let participant = || {
        DomainParticipantBuilder::new(domain)
            .with_only_networks([Ipv4Addr::LOCALHOST])
            .build()
            .expect("participant")
    };
    let (a, b) = (participant(), participant());
    let listener = b.status_listener();
    let qos = QosPolicyBuilder::new().build();
    let tagged = a
        .create_topic(
            "rpp_ud_tagged".into(),
            "rpp_test::msg::dds_::Tagged_".into(),
            &qos,
            TopicKind::NoKey,
        )
        .unwrap();
    let plain = a
        .create_topic(
            "rpp_ud_plain".into(),
            "rpp_test::msg::dds_::Plain_".into(),
            &qos,
            TopicKind::NoKey,
        )
        .unwrap();
    let publisher = a.create_publisher(&qos).unwrap();
    let subscriber = a.create_subscriber(&qos).unwrap();
    let _w: no_key::DataWriter<Num, CDRSerializerAdapter<Num>> =
        publisher.create_datawriter_no_key(&tagged, None).unwrap();
    let _r: no_key::DataReader<Num, CDRDeserializerAdapter<Num>> =
        subscriber.create_datareader_no_key(&tagged, None).unwrap();
    let _p: no_key::DataWriter<Num, CDRSerializerAdapter<Num>> =
        publisher.create_datawriter_no_key(&plain, None).unwrap();

    let (mut reader_ud, mut writer_ud, mut plain_ud) = (None, None, None);
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline && (reader_ud.is_none() || writer_ud.is_none() || plain_ud.is_none()) {
        match listener.try_recv_status() {
            Some(DomainParticipantStatusEvent::ReaderDetected { reader }) if reader.topic_name == "rpp_ud_tagged" => {
                reader_ud = Some(reader.user_data)
            }
            Some(DomainParticipantStatusEvent::WriterDetected { writer }) if writer.topic_name == "rpp_ud_tagged" => {
                writer_ud = Some(writer.user_data)
            }
            Some(DomainParticipantStatusEvent::WriterDetected { writer }) if writer.topic_name == "rpp_ud_plain" => {
                plain_ud = Some(writer.user_data)
            }
            Some(_) => {}
            None => std::thread::sleep(Duration::from_millis(20)),
        }
    }
    let want = cdr_octets(&ud);
    assert_eq!(reader_ud.as_deref(), Some(want.as_slice()), "reader USER_DATA");
    assert_eq!(writer_ud.as_deref(), Some(want.as_slice()), "writer USER_DATA");
    assert_eq!(
        plain_ud.as_deref(),
        Some(&[][..]),
        "a type without an entry announces no USER_DATA"
    );
    assert!(String::from_utf8_lossy(&want).contains(&format!("typehash={hash};")));
}
