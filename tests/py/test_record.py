"""rpp_record against live cyclonedds publishers (launch_scripts/rpp_bus), on loopback.

Each test has its own DDS domain (70-79). The bags are read with ``rosbags``
(rosbag2.Reader + Stores.ROS2_JAZZY deserialize_cdr) and with the ``mcap`` package, and
every message is compared with what the publisher sent (tests/py/record_util.py builds
the k-th message of each topic). Also: SIGINT stops cleanly with ``dropped: 0``; a
SIGKILLed recorder leaves a bag that ``rpp_record --reindex`` repairs; namespace, ``-a``,
``--duration`` and ``-b`` (split) on a live bus.
"""
from __future__ import annotations

import re
import signal
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import record_util as ru  # noqa: E402

pytest.importorskip("rosbags")
pytest.importorskip("mcap")

FIXTURE = HERE.parents[1] / "tests" / "fixtures" / "rosbag2-jazzy-mcap"

DOMAINS = {
    "test_live_run_is_read_by_rosbags_and_mcap": 70,
    "test_sigint_while_publishing_stops_cleanly": 71,
    "test_sigkill_leaves_a_bag_that_reindex_repairs": 72,
    "test_namespace_and_all": 73,
    "test_duration_and_split_by_size": 74,
}


@pytest.fixture
def domain_id(request):
    """This module's tests use domains 70-79 (overrides conftest's 100-199)."""
    return DOMAINS[request.node.originalname]


def wait_for(pred, timeout: float, what: str, procs=()):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return
        for p in procs:
            if p.returncode is not None:
                raise AssertionError(f"{p.name} exited ({p.returncode}) while waiting for {what}\n{p.log()}")
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}\n" + "\n".join(p.log() for p in procs))


def summary_line(proc) -> str:
    lines = [l for l in proc.stdout().splitlines() if l.startswith("rpp_record:")]
    assert lines, proc.log()
    return lines[-1]


def line_counts(line: str):
    per = dict((t, int(n)) for t, n in re.findall(r"(/[\w/]+) (\d+)", line.split(";")[0]))
    tail = dict((k, int(v)) for k, v in re.findall(r"(received|written|dropped): (\d+)", line))
    return per, tail


def published_counts(proc):
    lines = [l for l in proc.stdout().splitlines() if l.startswith("published")]
    assert lines, proc.log()
    return {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", lines[-1])}


def fixture_schemas_and_hashes():
    from mcap.reader import make_reader
    with open(FIXTURE / "fixture_bag_0.mcap", "rb") as f:
        s = make_reader(f).get_summary()
    schemas = {sc.name: bytes(sc.data) for sc in s.schemas.values()}
    hashes = {s.schemas[ch.schema_id].name: ch.metadata["topic_type_hash"] for ch in s.channels.values()}
    return schemas, hashes


def check_all_messages(msgs, expected_counts):
    """Decoded messages (rosbags) equal the published ones, in order, per topic."""
    seen = {}
    for topic, _ty, _t, m, _raw in msgs:
        s = ru.short_of(topic)
        k = seen.get(s, 0)
        ru.check_message(s, k, m)
        seen[s] = k + 1
    assert seen == expected_counts


def test_live_run_is_read_by_rosbags_and_mcap(spawn, rust_bin, tmp_path):
    bag = tmp_path / "live_bag"
    rec = spawn([rust_bin("rpp_record"), "-o", bag], name="rpp_record")
    pub = spawn([sys.executable, HERE / "record_util.py", "publish", "--count", "1000", "--rate", "1000"],
                name="publisher")
    assert pub.wait(60) == 0, pub.log()
    sent = published_counts(pub)
    assert sent == {"js": 1000, "jc": 1000, "traj": 10, "diag": 20}
    rec.popen.send_signal(signal.SIGINT)
    assert rec.wait(20) == 0, rec.log()

    # summary line
    line = summary_line(rec)
    per, tail = line_counts(line)
    assert tail == {"received": 2030, "written": 2030, "dropped": 0}, line
    assert per == {"/joint_states": 1000, "/joint_commands": 1000, "/rpp_controller/joint_trajectory": 10,
                   "/diagnostics": 20}, line

    # rosbags: every message decodes to the values published
    facts, msgs = ru.read_rosbags(bag)
    assert facts["message_count"] == 2030
    assert facts["connections"] == {
        "/joint_states": ("sensor_msgs/msg/JointState", 1000),
        "/joint_commands": ("sensor_msgs/msg/JointState", 1000),
        "/rpp_controller/joint_trajectory": ("trajectory_msgs/msg/JointTrajectory", 10),
        "/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", 20),
    }
    check_all_messages(msgs, sent)

    # mcap package: the file, its summary, schemas, channels, and raw payloads
    from mcap.reader import make_reader
    from rpp_bus import make
    files = sorted(bag.glob("*.mcap"))
    assert [f.name for f in files] == ["live_bag_0.mcap"]
    with open(files[0], "rb") as f:
        r = make_reader(f)
        assert r.get_header().profile == "ros2"
        s = r.get_summary()
        mrecs = list(r.iter_metadata())
    assert s.statistics.message_count == 2030
    assert s.statistics.chunk_count == len(s.chunk_indexes) >= 1
    assert all(ci.compression == "" for ci in s.chunk_indexes)
    assert [m.name for m in mrecs] == ["rosbag2", "rosbag2"]
    final = ru.load_yaml(mrecs[-1].metadata["serialized_metadata"])
    assert final["message_count"] == 2030
    fx_schemas, fx_hashes = fixture_schemas_and_hashes()
    assert {sc.name for sc in s.schemas.values()} == {
        "sensor_msgs/msg/JointState", "trajectory_msgs/msg/JointTrajectory", "diagnostic_msgs/msg/DiagnosticArray"}
    for sc in s.schemas.values():
        assert sc.encoding == "ros2msg"
        assert bytes(sc.data) == fx_schemas[sc.name], f"{sc.name}: schema differs from rosbag2's"
    for ch in s.channels.values():
        assert ch.message_encoding == "cdr"
        assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert ch.metadata["topic_type_hash"] == fx_hashes[s.schemas[ch.schema_id].name]
        qos = ru.load_yaml(ch.metadata["offered_qos_profiles"])
        assert qos and qos[0]["reliability"] == "reliable" and qos[0]["history"] == "unknown"
    _summary, mmsgs = ru.read_mcap(files[0])
    assert len(mmsgs) == 2030
    ts = ru.typestore()
    per_topic = {}
    for ch, sc, m in mmsgs:
        short = ru.short_of(ch.topic)
        k = per_topic.get(short, 0)
        per_topic[short] = k + 1
        # the CDR payload exactly as the publisher serialized it (+ the wire's 4-byte padding)
        ser = make(sc.name, **ru.expected_message(short, k)).serialize()
        assert m.data[:4] == b"\x00\x01\x00\x00"
        assert m.data[:len(ser)] == ser and set(m.data[len(ser):]) <= {0} and len(m.data) - len(ser) < 4, ch.topic
        ru.check_message(short, k, ts.deserialize_cdr(m.data, sc.name))
        # RTPS sequence numbers, receive and source times
        assert m.sequence == k + 1, (ch.topic, k, m.sequence)
        assert m.publish_time > 0 and m.log_time >= m.publish_time - 1_000_000
        assert m.log_time - m.publish_time < 5_000_000_000
    assert per_topic == sent

    # metadata.yaml as rosbag2 writes it
    meta = ru.load_yaml((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap" and meta["ros_distro"] == "jazzy"
    assert meta["message_count"] == 2030
    assert meta["relative_file_paths"] == ["live_bag_0.mcap"]
    assert meta["files"][0]["path"] == "live_bag_0.mcap" and meta["files"][0]["message_count"] == 2030
    assert meta["compression_format"] == "" and meta["custom_data"] is None
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert {n: t["message_count"] for n, t in topics.items()} == per
    for n, t in topics.items():
        tm = t["topic_metadata"]
        assert list(tm) == ["name", "type", "serialization_format", "offered_qos_profiles", "type_description_hash"]
        assert tm["serialization_format"] == "cdr"
        assert tm["type_description_hash"] == fx_hashes[tm["type"]]
        q = tm["offered_qos_profiles"][0]
        assert list(q) == ["history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
                           "liveliness_lease_duration", "avoid_ros_namespace_conventions"]
        assert (q["reliability"], q["durability"], q["liveliness"]) == ("reliable", "volatile", "automatic")
    assert facts["start_time"] == meta["starting_time"]["nanoseconds_since_epoch"]


def test_sigint_while_publishing_stops_cleanly(spawn, rust_bin, tmp_path):
    bag = tmp_path / "sigint_bag"
    rec = spawn([rust_bin("rpp_record"), "-o", bag], name="rpp_record")
    pub = spawn([sys.executable, HERE / "record_util.py", "publish", "--count", "0", "--topics", "js,jc,diag"],
                name="publisher")
    wait_for(lambda: "matched" in pub.stdout(), 30, "the publisher to match the recorder", [rec, pub])
    time.sleep(2.0)
    t0 = time.monotonic()
    rec.popen.send_signal(signal.SIGINT)
    assert rec.wait(15) == 0, rec.log()
    assert time.monotonic() - t0 < 10
    pub.stop()
    line = summary_line(rec)
    per, tail = line_counts(line)
    assert tail["dropped"] == 0 and tail["received"] == tail["written"] > 1000, line
    facts, msgs = ru.read_rosbags(bag)
    assert facts["message_count"] == tail["written"]
    assert {t: c for t, (_, c) in facts["connections"].items()} == per
    # messages from the first one on, none missing, all as sent
    check_all_messages(msgs, {ru.short_of(t): n for t, n in per.items()})


def test_sigkill_leaves_a_bag_that_reindex_repairs(spawn, rust_bin, tmp_path):
    bag = tmp_path / "killed_bag"
    rec = spawn([rust_bin("rpp_record"), "-o", bag], name="rpp_record")
    pub = spawn([sys.executable, HERE / "record_util.py", "publish", "--count", "0", "--topics", "js,jc,diag"],
                name="publisher")
    wait_for(lambda: "matched" in pub.stdout(), 30, "the publisher to match the recorder", [rec, pub])
    time.sleep(3.5)
    rec.popen.send_signal(signal.SIGKILL)
    rec.popen.wait(10)
    pub.stop()
    mcap_file = bag / "killed_bag_0.mcap"
    assert mcap_file.is_file()

    # before: no summary, so rosbags refuses it; the streaming mcap reader reads the
    # complete chunks and then hits the cut-off end
    from rosbags.rosbag2 import Reader
    with pytest.raises(Exception):
        with Reader(bag) as r:
            list(r.messages())
    n_stream, why = ru.stream_count(mcap_file)
    assert n_stream >= 2000, (n_stream, why)   # >= 1 s of 2 kHz flushed before the kill

    rx = spawn([rust_bin("rpp_record"), "--reindex", bag], name="reindex")
    assert rx.wait(60) == 0, rx.log()
    assert "repaired" in rx.stdout(), rx.log()

    # after: rosbags and the mcap seeking reader read every message of the complete chunks
    facts, msgs = ru.read_rosbags(bag)
    assert facts["message_count"] == n_stream
    counts = {}
    for topic, _ty, _t, m, _raw in msgs:
        s = ru.short_of(topic)
        counts[s] = counts.get(s, 0) + 1
    check_all_messages(msgs, counts)
    s, mmsgs = ru.read_mcap(mcap_file)
    assert len(mmsgs) == n_stream == s.statistics.message_count
    meta = ru.load_yaml((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == n_stream
    assert {t["topic_metadata"]["name"] for t in meta["topics_with_message_count"]} == {
        "/joint_states", "/joint_commands", "/diagnostics"}
    print(f"killed recorder: {n_stream} messages recovered by --reindex")


def test_namespace_and_all(spawn, rust_bin, tmp_path):
    ns_bag, all_bag = tmp_path / "ns_bag", tmp_path / "all_bag"
    rec_ns = spawn([rust_bin("rpp_record"), "-o", ns_bag, "--ros-args", "-r", "__ns:=/arm"], name="rec_ns")
    rec_all = spawn([rust_bin("rpp_record"), "-a", "-o", all_bag], name="rec_all")
    p_arm = spawn([sys.executable, HERE / "record_util.py", "publish", "--count", "300", "--topics", "js,diag",
                   "--namespace", "/arm", "--min-matched", "2", "--wait-matched", "20"], name="pub_arm")
    p_root = spawn([sys.executable, HERE / "record_util.py", "publish", "--count", "200", "--topics", "jc",
                    "--wait-matched", "20", "--best-effort", "--rate", "500"], name="pub_root")
    assert p_arm.wait(60) == 0, p_arm.log()
    assert p_root.wait(60) == 0, p_root.log()
    for r in (rec_ns, rec_all):
        r.popen.send_signal(signal.SIGINT)
        assert r.wait(20) == 0, r.log()
    facts, msgs = ru.read_rosbags(ns_bag)
    assert {t: c for t, (_, c) in facts["connections"].items()} == {"/arm/joint_states": 300, "/diagnostics": 6}
    check_all_messages(msgs, {"js": 300, "diag": 6})
    facts, msgs = ru.read_rosbags(all_bag)
    seen = {}
    for topic, _ty, _t, m, _raw in msgs:
        if topic != "/joint_commands":      # best effort: checked by value below, not by index
            s = ru.short_of(topic)
            ru.check_message(s, seen.get((topic, s), 0), m)
            seen[(topic, s)] = seen.get((topic, s), 0) + 1
        else:
            assert m.effort[1] == 49.05 and m.effort[0] == -m.effort[2]
    conns = {t: c for t, (_, c) in facts["connections"].items()}
    # /joint_commands has a best-effort publisher: recorded with a best-effort reader
    assert conns["/arm/joint_states"] == 300 and conns["/diagnostics"] == 6, conns
    assert 190 <= conns["/joint_commands"] <= 200, conns
    assert "dropped: 0" in summary_line(rec_all)
    meta = ru.load_yaml((all_bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
           for t in meta["topics_with_message_count"]}
    assert [q["reliability"] for q in qos["/joint_commands"]] == ["best_effort"]
    assert [q["reliability"] for q in qos["/arm/joint_states"]] == ["reliable"]


def test_duration_and_split_by_size(spawn, rust_bin, tmp_path):
    bag = tmp_path / "split_bag"
    pub = spawn([sys.executable, HERE / "record_util.py", "publish", "--count", "0", "--topics", "js,jc"],
                name="publisher")
    rec = spawn([rust_bin("rpp_record"), "joint_states", "/joint_commands", "-o", bag, "--duration", "4",
                 "-b", "100000"], name="rpp_record")
    assert rec.wait(30) == 0, rec.log()   # stops by itself
    pub.stop()
    per, tail = line_counts(summary_line(rec))
    assert tail["dropped"] == 0 and tail["written"] > 2000
    meta = ru.load_yaml((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    names = [f["path"] for f in meta["files"]]
    assert len(names) >= 3 and names == [f"split_bag_{i}.mcap" for i in range(len(names))]
    assert meta["relative_file_paths"] == names
    assert sum(f["message_count"] for f in meta["files"]) == meta["message_count"] == tail["written"]
    facts, msgs = ru.read_rosbags(bag)
    assert facts["message_count"] == tail["written"]
    counts = {}
    for topic, *_ in msgs:
        counts[ru.short_of(topic)] = counts.get(ru.short_of(topic), 0) + 1
    check_all_messages(msgs, counts)
    for n in names:
        s, mm = ru.read_mcap(bag / n)
        assert len(mm) == s.statistics.message_count > 0
