//! The two RustDDS patches that change behaviour on the wire's receive side
//! (`third_party/README.md`), tested through RustDDS's public API over real UDP on
//! loopback, one writer and one reader in this process.
//!
//! * One notification byte per drain (`mio_source.rs`): a reader registered with a mio
//!   poll must still get a readiness event for samples written after each drain. A patch
//!   that forgot to clear its `pending` flag on drain would leave round 2 without an event.
//! * Receive coalescing (`set_receive_coalescing`): with it set, samples written a few ms
//!   apart are taken by the event loop in one pass (their receive times coincide), none
//!   is lost, and the writer still gets every sample acknowledged (the positive ACKNACKs
//!   are rate-limited then, not dropped).

use std::net::Ipv4Addr;
use std::time::{Duration, Instant};

use crate::common::dds_exclusive;
use ros2_client::dds::rustdds::{
    self, mio1, no_key, policy, CDRDeserializerAdapter, CDRSerializerAdapter, DomainParticipant,
    DomainParticipantBuilder, QosPolicies, QosPolicyBuilder, TopicKind,
};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Num {
    i: u32,
}

const PROBE: u32 = u32::MAX;

type Writer = no_key::DataWriter<Num, CDRSerializerAdapter<Num>>;
type Reader = no_key::SimpleDataReader<Num, CDRDeserializerAdapter<Num>>;

fn qos() -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(policy::Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_millis(100),
        })
        .durability(policy::Durability::Volatile)
        .history(policy::History::KeepAll)
        .build()
}

/// Two participants (loopback only, RustDDS does not match endpoints within one), a
/// writer in one and a reader in the other on `topic`, matched.
fn pair(domain: u16, topic: &str) -> (Vec<DomainParticipant>, Writer, Reader) {
    let participant = || {
        DomainParticipantBuilder::new(domain)
            .with_only_networks([Ipv4Addr::LOCALHOST])
            .build()
            .expect("participant")
    };
    let (dw, dr) = (participant(), participant());
    let topic_in = |dp: &DomainParticipant| {
        dp.create_topic(topic.into(), "test::Num_".into(), &qos(), TopicKind::NoKey)
            .expect("topic")
    };
    let w: Writer = dw
        .create_publisher(&qos())
        .unwrap()
        .create_datawriter_no_key(&topic_in(&dw), None)
        .unwrap();
    let r: Reader = dr
        .create_subscriber(&qos())
        .unwrap()
        .create_simple_datareader_no_key(&topic_in(&dr), None)
        .unwrap();
    // matched when a probe gets through (samples written before matching are not kept)
    let t0 = Instant::now();
    loop {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "writer and reader did not match"
        );
        w.write(Num { i: PROBE }, None).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        if let Ok(Some(_)) = r.try_take_one() {
            break;
        }
    }
    // probes still in flight arrive now
    std::thread::sleep(Duration::from_millis(300));
    r.drain_read_notifications();
    while let Ok(Some(_)) = r.try_take_one() {}
    (vec![dw, dr], w, r)
}

/// Take until `want` samples came (or the deadline passed); returns them with receive times.
fn take_n(r: &Reader, want: usize, within: Duration) -> Vec<(u32, rustdds::Timestamp)> {
    let t0 = Instant::now();
    let mut got = Vec::new();
    while got.len() < want && t0.elapsed() < within {
        r.drain_read_notifications();
        while let Ok(Some(s)) = r.try_take_one() {
            got.push((s.sample.i, s.receive_instant));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    got
}

#[test]
fn a_reader_on_a_mio_poll_is_woken_after_every_drain() {
    // the bus to itself: neither the coalescing below nor other tests' traffic
    let _dds = dds_exclusive();
    let (_dp, w, mut r) = pair(201, "notify_each_drain");
    let mut poll = mio1::Poll::new().unwrap();
    poll.registry()
        .register(&mut r, mio1::Token(7), mio1::Interest::READABLE)
        .unwrap();
    let mut events = mio1::Events::with_capacity(8);
    // Bursts, then a stream written while the reader drains (sends racing the drain):
    // a notification lost on the way leaves samples in the reader with no event.
    const BURSTS: u32 = 4;
    const PER_BURST: u32 = 25;
    const STREAM: u32 = 2000;
    let total = BURSTS * PER_BURST + STREAM;
    let writer = std::thread::spawn(move || {
        for i in 0..total {
            w.write(Num { i }, None).unwrap();
            if i >= BURSTS * PER_BURST {
                std::thread::sleep(Duration::from_micros(200));
            } else if (i + 1) % PER_BURST == 0 {
                std::thread::sleep(Duration::from_millis(50));
            }
        }
        w
    });
    let mut got = Vec::new();
    let t0 = Instant::now();
    while got.len() < total as usize {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "{} of {total} samples",
            got.len()
        );
        poll.poll(&mut events, Some(Duration::from_millis(500))).unwrap();
        if events.iter().any(|e| e.token() == mio1::Token(7)) {
            // drain first, then take: what arrives after the drain wakes the poll again
            r.drain_read_notifications();
            while let Ok(Some(s)) = r.try_take_one() {
                got.push(s.sample.i);
            }
        } else {
            // 500 ms without an event: nothing may be waiting in the reader
            let mut n = 0;
            while let Ok(Some(s)) = r.try_take_one() {
                got.push(s.sample.i);
                n += 1;
            }
            assert_eq!(n, 0, "{n} samples waited in the reader without a readiness event");
        }
    }
    let _w = writer.join().unwrap();
    assert_eq!(got, (0..total).collect::<Vec<_>>());
}

/// `rustdds::set_receive_coalescing(interval)` until dropped (then off, as by default).
struct Coalescing;

impl Coalescing {
    fn on(interval: Duration) -> Coalescing {
        rustdds::set_receive_coalescing(interval);
        Coalescing
    }
}

impl Drop for Coalescing {
    fn drop(&mut self) {
        rustdds::set_receive_coalescing(Duration::ZERO);
    }
}

/// Writes samples 1..=11, 6 ms apart, and returns how many of the 10 gaps between the
/// receive times of samples 1..11 exceed 2 ms (= how many more receive passes there were).
fn receive_passes(w: &Writer, r: &Reader) -> usize {
    for i in 1..12 {
        w.write(Num { i }, None).unwrap();
        std::thread::sleep(Duration::from_millis(6));
    }
    let got = take_n(r, 11, Duration::from_secs(5));
    let ids: Vec<u32> = got.iter().map(|(i, _)| *i).collect();
    assert_eq!(ids, (1..12).collect::<Vec<_>>(), "every sample, in order");
    let rx_ns: Vec<i128> = got
        .iter()
        .map(|(_, t)| t.to_ticks() as i128 * 1_000_000_000 / (1i128 << 32))
        .collect();
    rx_ns.windows(2).filter(|w| w[1] - w[0] > 2_000_000).count()
}

#[test]
fn receive_coalescing_takes_datagrams_in_batches_and_loses_none() {
    // coalescing is process-wide: no other test may have participants meanwhile
    let _dds = dds_exclusive();
    let (_dp, w, r) = pair(202, "coalesced");
    // control: off (the default), every sample is taken on its own pass
    let apart = receive_passes(&w, &r);
    assert!(
        apart >= 6,
        "without coalescing only {apart} of 10 gaps > 2 ms: the test cannot tell"
    );
    // Process-wide (hence dds_exclusive), and off again when this test ends, failed or
    // not. Writer and reader loops both pause 100 ms, so ~60 ms of writes arrive in at
    // most 2-3 passes.
    let _coalescing = Coalescing::on(Duration::from_millis(100));
    std::thread::sleep(Duration::from_millis(250));
    let batched = receive_passes(&w, &r);
    // positive ACKNACKs are rate-limited while coalescing, never withheld for good: the
    // writer learns that everything arrived (from a later HEARTBEAT's answer)
    for i in 12..40 {
        w.write(Num { i }, None).unwrap();
    }
    let got = take_n(&r, 28, Duration::from_secs(5));
    assert_eq!(got.len(), 28);
    let acked = w.wait_for_acknowledgments(Duration::from_secs(5)).unwrap();
    assert!(acked, "with coalescing, the writer never saw its samples acknowledged");
    assert!(
        batched <= 3,
        "with coalescing {batched} of 10 gaps > 2 ms (off: {apart}): not batched"
    );
}
