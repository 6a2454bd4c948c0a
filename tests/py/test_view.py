"""rpp_view (Foxglove WebSocket server) against the live nodes, with a client written here
from the protocol's spec (``foxglove.websocket.v1``), not the SDK's.

The client (``FoxgloveClient``) speaks the spec's JSON text frames (serverInfo, advertise,
subscribe, unsubscribe, status) and binary frames (opcode 1 messageData: u32 subscription
id, u64 log time, payload), and decodes the CDR payloads with the advertised ``ros2msg``
schema (``SchemaDecoder``: the schema's sections parsed by ``rpp_bus.msgdefs``, then plain
XCDR1 little-endian reading) — so the test knows nothing of the message types beyond what
the server advertises.

Checked: every channel is ``cdr`` / ``ros2msg`` and its schema equals what ``rpp_record``
writes for the same topic in the same run (read back from its MCAP); joint_states values
equal, sample for sample (by header stamp), what the sim published as seen by a DDS peer;
``/tf`` is the model's FK of the same joint state to 1e-12, one transform per URDF link;
robot_description is ``rpp_model urdf``; a stalled client and one that vanishes
mid-stream do not slow another; 10 clients at once; malformed client messages get an error
status and the server goes on. Every wait is bounded.

Run: python3 -m pytest -q tests/py/test_view.py   (cargo build --workspace first)
"""
from __future__ import annotations

import json
import os
import math
import re
import signal
import socket
import struct
import subprocess
import threading
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import pytest

pytest.importorskip("cyclonedds")
websockets_sync = pytest.importorskip("websockets.sync.client")

from node_util import JS, Peer, ros_cmd, stamp_ns, with_env  # noqa: E402
from rpp_bus import msgdefs  # noqa: E402

# The protocol is foxglove.websocket.v1; the Foxglove SDK (and foxglove_bridge 3.x, built on
# it) names it "foxglove.sdk.v1" in the handshake; rpp_view accepts both names (vendored SDK,
# rpp_control patch 2). The Foxglove app offers both, so this client does too.
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
BASE_HEIGHT = 0.5  # launch_scripts/config/model_physical.yaml base_height_m

DOMAINS = {
    "test_advertise_values_tf_and_description": 80,
    "test_stalled_and_vanished_clients_do_not_slow_others": 81,
    "test_ten_clients": 82,
    "test_malformed_client_messages_get_a_status": 83,
    "test_bad_arguments_and_busy_port_exit_cleanly": 84,
    "test_sim_publishes_tf_and_a_latched_robot_description": 85,
    "test_controller_publish_tf_adds_the_setpoint_frame": 86,
    "test_max_rate_sends_the_newest_sample_at_most_that_often": 87,
    "test_both_subprotocols_are_accepted": 88,
    "test_npm_ws_protocol_client_subscribes_and_decodes": 89,
}


@pytest.fixture
def domain_id(request):
    """This module's tests use domains 80-89 (overrides conftest's 100-199)."""
    return DOMAINS[request.node.originalname]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ----------------------------------------------------------------------------------------
# CDR decoding from a ros2msg schema

PRIM = {
    "bool": ("?", 1), "byte": ("B", 1), "char": ("B", 1), "uint8": ("B", 1), "int8": ("b", 1),
    "int16": ("h", 2), "uint16": ("H", 2), "int32": ("i", 4), "uint32": ("I", 4),
    "int64": ("q", 8), "uint64": ("Q", 8), "float32": ("f", 4), "float64": ("d", 8),
}


class SchemaDecoder:
    """Decode XCDR1 (plain CDR) little-endian payloads of one ``ros2msg`` schema."""

    def __init__(self, schema_name: str, schema_text: str):
        m = re.match(r"^([^/]+)/(?:msg/)?([^/]+)$", schema_name)
        assert m, schema_name
        root = f"{m.group(1)}/{m.group(2)}"
        sep = "\n" + "=" * 80 + "\n"
        parts = schema_text.split(sep)
        self.specs: Dict[str, msgdefs.MsgSpec] = {}
        self.root = root
        texts = [(root, parts[0])]
        for p in parts[1:]:
            head, _, body = p.partition("\n")
            assert head.startswith("MSG: "), head
            texts.append((head[5:].strip(), body))
        for name, text in texts:
            pkg, nm = name.split("/")
            self.specs[name] = msgdefs.parse_msg(text, pkg, nm)

    def decode(self, payload: bytes) -> Dict[str, Any]:
        assert payload[0:2] == b"\x00\x01", f"not CDR_LE: {payload[:4].hex()}"
        self.buf, self.pos = payload[4:], 0
        return self._msg(self.root)

    def _align(self, n: int) -> None:
        self.pos += (-self.pos) % n

    def _prim(self, base: str):
        fmt, size = PRIM[base]
        self._align(size)
        (v,) = struct.unpack_from("<" + fmt, self.buf, self.pos)
        self.pos += size
        return v

    def _string(self) -> str:
        n = self._prim("uint32")
        s = self.buf[self.pos:self.pos + n - 1].decode()
        self.pos += n
        return s

    def _one(self, ft) -> Any:
        if ft.base == "string":
            return self._string()
        if ft.base in PRIM:
            return self._prim(ft.base)
        return self._msg(ft.base)

    def _msg(self, name: str) -> Dict[str, Any]:
        spec = self.specs[name]
        out = {}
        for f in spec.fields:
            t = f.type
            if t.is_array:
                n = t.array_size if t.array == "fixed" else self._prim("uint32")
                out[f.name] = [self._one(t.element()) for _ in range(n)]
            else:
                out[f.name] = self._one(t)
        return out


# ----------------------------------------------------------------------------------------
# the client

class FoxgloveClient:
    """A minimal client of the Foxglove WebSocket protocol (sync ``websockets``)."""

    def __init__(self, url: str, timeout: float = 10.0, max_queue: Optional[int] = 64,
                 rcvbuf: Optional[int] = None):
        sock = None
        if rcvbuf is not None:
            # a small receive buffer, so that a client that stops reading stalls the TCP stream soon
            host, port = url.split("//")[1].split(":")
            sock = socket.socket()
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
            sock.settimeout(timeout)
            sock.connect((host, int(port)))
        self.ws = websockets_sync.connect(url, subprotocols=SUBPROTOCOLS, open_timeout=timeout,
                                          max_size=None, max_queue=max_queue, sock=sock)
        assert self.ws.subprotocol in SUBPROTOCOLS
        self.server_info: Optional[dict] = None
        self.channels: Dict[int, dict] = {}
        self.by_topic: Dict[str, dict] = {}
        self.status: List[dict] = []
        self.subs: Dict[int, int] = {}  # subscription id -> channel id
        self.next_sub = 1
        self.decoders: Dict[int, SchemaDecoder] = {}

    def close(self) -> None:
        try:
            self.ws.close()
        except Exception:
            pass

    def recv(self, timeout: float):
        """One frame: ('json', dict) or ('data', sub_id, log_time, payload); None on timeout."""
        try:
            m = self.ws.recv(timeout=timeout)
        except TimeoutError:
            return None
        if isinstance(m, str):
            j = json.loads(m)
            op = j.get("op")
            if op == "serverInfo":
                self.server_info = j
            elif op == "advertise":
                for ch in j["channels"]:
                    self.channels[ch["id"]] = ch
                    self.by_topic[ch["topic"]] = ch
            elif op == "unadvertise":
                for cid in j["channelIds"]:
                    ch = self.channels.pop(cid, None)
                    if ch:
                        self.by_topic.pop(ch["topic"], None)
            elif op == "status":
                self.status.append(j)
            return ("json", j)
        assert m[0] == 1, f"unexpected binary opcode {m[0]}"
        sub_id, log_time = struct.unpack_from("<IQ", m, 1)
        return ("data", sub_id, log_time, bytes(m[13:]))

    def pump(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.recv(max(0.0, end - time.monotonic()))

    def wait_topics(self, topics, timeout: float) -> None:
        end = time.monotonic() + timeout
        while not all(t in self.by_topic for t in topics):
            left = end - time.monotonic()
            assert left > 0, f"timed out waiting for {topics}; advertised {sorted(self.by_topic)}"
            self.recv(min(left, 0.5))

    def subscribe(self, topic: str) -> int:
        ch = self.by_topic[topic]
        sid = self.next_sub
        self.next_sub += 1
        self.subs[sid] = ch["id"]
        self.decoders[sid] = SchemaDecoder(ch["schemaName"], ch["schema"])
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": sid, "channelId": ch["id"]}]}))
        return sid

    def unsubscribe(self, sid: int) -> None:
        self.ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": [sid]}))

    def collect(self, sid: int, n: int, timeout: float) -> List[Tuple[int, dict]]:
        """``n`` decoded messages of subscription ``sid`` as (log time, message)."""
        out = []
        end = time.monotonic() + timeout
        while len(out) < n:
            left = end - time.monotonic()
            assert left > 0, f"timed out: {len(out)} of {n} messages on subscription {sid}"
            f = self.recv(min(left, 0.5))
            if f and f[0] == "data" and f[1] == sid:
                out.append((f[2], self.decoders[sid].decode(f[3])))
        return out


def start_view(spawn, rust_bin, ros_env, port: int, *extra: str, relay_all: bool = True):
    """rpp_view on ``port``; with ``relay_all`` every message relayed (``--max-rate 0``)
    unless ``extra`` sets a ``--max-rate``: most tests compare the relayed stream sample for
    sample. ``relay_all=False``: rpp_view's defaults."""
    # INFO: client connects/disconnects and the SDK's "outbox full" are logged at info
    env = with_env(ros_env, RUST_LOG="info,rustdds=off,ros2_client=error")
    if relay_all and not any(a.startswith("--max-rate") for a in extra):
        extra = ("--max-rate", "0", *extra)
    view = spawn([str(rust_bin("rpp_view")), "--port", str(port), *extra], name="rpp_view", env=env)
    url = f"ws://127.0.0.1:{port}"
    end = time.monotonic() + 15
    while "rpp_view: serving" not in view.stdout():
        assert view.returncode is None, view.log()
        assert time.monotonic() < end, "rpp_view did not start\n" + view.log()
        time.sleep(0.05)
    return view, url


def start_nodes(spawn, rust_bin):
    ctrl = spawn(ros_cmd(rust_bin("rpp_controller"), params={"state_timeout": 0.5}), name="rpp_controller")
    sim = spawn(ros_cmd(rust_bin("rpp_sim")), name="rpp_sim")
    return ctrl, sim


def fk(q):
    t, d2, d3 = q
    return [-d3 * math.sin(t), d3 * math.cos(t), BASE_HEIGHT + d2]


def quat_to_mat(x, y, z, w):
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]


def compose_tf(transforms: List[dict], root: str, child: str):
    """(R, p) of ``child`` in ``root``."""
    by_child = {t["child_frame_id"]: t for t in transforms}
    R = [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]
    p = [0.0, 0.0, 0.0]
    frame = child
    while frame != root:
        t = by_child[frame]
        tr, rq = t["transform"]["translation"], t["transform"]["rotation"]
        Rt = quat_to_mat(rq["x"], rq["y"], rq["z"], rq["w"])
        p = [sum(Rt[i][k] * p[k] for k in range(3)) + [tr["x"], tr["y"], tr["z"]][i] for i in range(3)]
        R = [[sum(Rt[i][k] * R[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
        frame = t["header"]["frame_id"]
    return R, p


def mcap_schemas(bag: Path) -> Dict[str, Tuple[str, str, bytes]]:
    from mcap.reader import make_reader
    out = {}
    for f in sorted(bag.glob("*.mcap")):
        with open(f, "rb") as fh:
            s = make_reader(fh).get_summary()
        for ch in s.channels.values():
            sc = s.schemas[ch.schema_id]
            out[ch.topic] = (sc.name, sc.encoding, bytes(sc.data))
    return out


# ----------------------------------------------------------------------------------------

def test_advertise_values_tf_and_description(spawn, rust_bin, ros_env, local_bus, tmp_path, repo_root):
    pytest.importorskip("mcap")
    start_nodes(spawn, rust_bin)
    port = free_port()
    view, url = start_view(spawn, rust_bin, ros_env, port)
    bag = tmp_path / "bag"
    rec = spawn([str(rust_bin("rpp_record")), "-o", str(bag), "--duration", "4", "joint_states", "joint_commands",
                 "rpp_controller/controller_state", "rpp_controller/fuzzy_state", "/diagnostics"], name="rpp_record")
    peer = Peer(local_bus("view"))
    peer.listen("js", "joint_states", JS, depth=1000)
    c = FoxgloveClient(url)
    try:
        want = ["/joint_states", "/joint_commands", "/rpp_controller/controller_state",
                "/rpp_controller/fuzzy_state", "/diagnostics", "/robot_description", "/tf"]
        c.wait_topics(want, 15)
        assert c.server_info and c.server_info["name"] == "rpp_view"
        for t in want:
            ch = c.by_topic[t]
            assert ch["encoding"] == "cdr", ch
            assert ch["schemaEncoding"] == "ros2msg", ch
        assert c.by_topic["/joint_states"]["schemaName"] == "sensor_msgs/msg/JointState"
        assert c.by_topic["/tf"]["schemaName"] == "tf2_msgs/msg/TFMessage"
        assert c.by_topic["/robot_description"]["schemaName"] == "std_msgs/msg/String"

        # robot_description: the URDF of the model, sent on subscription
        sid_rd = c.subscribe("/robot_description")
        (_, rd), = c.collect(sid_rd, 1, 5)
        urdf = subprocess.run([str(rust_bin("rpp_model")), "urdf", "--params", "physical"], capture_output=True,
                              text=True, timeout=30, check=True).stdout
        assert rd["data"] == urdf

        # joint_states: the sim's values, sample for sample (matched by header stamp)
        sid_js = c.subscribe("/joint_states")
        got = c.collect(sid_js, 500, 10)
        peer.wait(lambda: peer.count("js") > 0 and stamp_ns(peer.last("js").header.stamp) >=
                  max(stamp_ns_d(m["header"]["stamp"]) for _, m in got), 5, "the DDS peer to catch up")
        dds = {stamp_ns(m.header.stamp): m for _, m in peer.rec["js"]}
        matched = 0
        for log_time, m in got:
            assert m["name"] == ["theta1", "d2", "d3"]
            assert log_time > 1.5e18  # a wall-clock receive time in ns
            d = dds.get(stamp_ns_d(m["header"]["stamp"]))
            if d is None:
                continue
            matched += 1
            assert m["position"] == list(d.position)
            assert m["velocity"] == list(d.velocity)
            assert m["effort"] == list(d.effort)
        # joint_states is best effort: the Python peer drops some under load (449 of 500 once,
        # while a build ran beside); the check is the values of the ones both saw
        assert matched >= 0.75 * len(got), f"only {matched} of {len(got)} samples seen by the DDS peer"
        stamps = [stamp_ns_d(m["header"]["stamp"]) for _, m in got]
        assert stamps == sorted(stamps)

        # /tf: FK of a joint state the sim published, to 1e-12, one transform per URDF link
        sid_tf = c.subscribe("/tf")
        tfs = c.collect(sid_tf, 20, 10)
        link_frames = {("base_link", "link1"), ("link1", "link2"), ("link2", "link3"), ("link3", "tool0")}
        js_by_stamp = {stamp_ns_d(m["header"]["stamp"]): m for _, m in got}
        checked = 0
        log_times = []
        for log_time, tf in tfs:
            log_times.append(log_time)
            pairs = {(t["header"]["frame_id"], t["child_frame_id"]) for t in tf["transforms"]}
            assert link_frames <= pairs, pairs
            stamp = stamp_ns_d(tf["transforms"][0]["header"]["stamp"])
            js = js_by_stamp.get(stamp) or (dds.get(stamp) and {"position": list(dds[stamp].position)})
            if js is None:
                peer.spin(0.1)
                dds = {stamp_ns(m.header.stamp): m for _, m in peer.rec["js"]}
                js = dds.get(stamp) and {"position": list(dds[stamp].position)}
            assert js is not None, f"/tf stamp {stamp} is not a published joint state"
            R, p = compose_tf(tf["transforms"], "base_link", "tool0")
            want_p = fk(js["position"])
            assert max(abs(a - b) for a, b in zip(p, want_p)) < 1e-12, (p, want_p)
            s1, c1 = math.sin(js["position"][0]), math.cos(js["position"][0])
            want_R = [[c1, 0, -s1], [s1, 0, c1], [0, -1, 0]]
            assert max(abs(R[i][j] - want_R[i][j]) for i in range(3) for j in range(3)) < 1e-12
            checked += 1
        assert checked == len(tfs)
        # at most every --tf-period (20 ms) on average (the first may be the one replayed
        # on subscription); single gaps follow the 20 ms take passes' jitter
        times = log_times[1:]
        mean_gap = (times[-1] - times[0]) / (len(times) - 1)
        assert mean_gap >= 19e6, [b - a for a, b in zip(times, times[1:])]
        assert mean_gap < 60e6, "/tf much slower than --tf-period"
    finally:
        c.close()

    # the schemas equal what rpp_record wrote for the same topics
    rec.wait(20)
    schemas = mcap_schemas(bag)
    assert "/joint_states" in schemas, rec.log()
    c2 = FoxgloveClient(url)
    try:
        c2.wait_topics(list(schemas), 10)
        for topic, (name, enc, data) in schemas.items():
            ch = c2.by_topic[topic]
            assert (ch["schemaName"], ch["schemaEncoding"]) == (name, enc), topic
            assert ch["schema"].encode() == data, topic
    finally:
        c2.close()
    assert view.returncode is None, view.log()


def stamp_ns_d(st: dict) -> int:
    return int(st["sec"]) * 1_000_000_000 + int(st["nanosec"])


def js_stamps(client: FoxgloveClient, sid: int, seconds: float) -> List[int]:
    """Header stamps (ns) of the JointState messages of subscription ``sid`` over ``seconds``."""
    out = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        f = client.recv(max(0.0, end - time.monotonic()))
        if f and f[0] == "data" and f[1] == sid:
            sec, nsec = struct.unpack_from("<iI", f[3], 4)
            out.append(sec * 1_000_000_000 + nsec)
    return out


def coverage(relayed: List[int], published: List[int]) -> Tuple[float, int]:
    """Share of the DDS-received stamps within the relayed stamps' span that were relayed."""
    lo, hi = min(relayed), max(relayed)
    ref = {s for s in published if lo <= s <= hi}
    return (len(ref & set(relayed)) / len(ref) if ref else 0.0), len(ref)


def test_stalled_and_vanished_clients_do_not_slow_others(spawn, rust_bin, ros_env, local_bus):
    start_nodes(spawn, rust_bin)
    view, url = start_view(spawn, rust_bin, ros_env, free_port(), "--client-queue", "256")
    # the reference: what the sim published, as a DDS reader beside the relay received it
    # (its history holds every sample of the test; read out after each window, so it
    # takes no CPU from the client while that is measured). What the relay passes to the
    # good client is judged against it, not against a wall-clock rate: on this 2-core VM
    # the sim itself publishes at 700/s in a bad phase, which says nothing about the relay.
    peer = Peer(local_bus("view_ref"))
    peer.listen("js", "joint_states", JS, depth=30000)
    good = FoxgloveClient(url)
    topics = ["/joint_states", "/joint_commands", "/rpp_controller/controller_state"]
    stalled = vanish = None

    def published(upto: int) -> List[int]:
        """The reference's stamps, read until it has one at or past ``upto`` (bounded)."""
        end = time.monotonic() + 10
        while time.monotonic() < end:
            peer.bus.spin_once(0.1)
            if peer.rec["js"] and stamp_ns(peer.rec["js"][-1][1].header.stamp) >= upto:
                break
        return [stamp_ns(m.header.stamp) for _, m in peer.rec["js"]]

    try:
        good.wait_topics(topics, 15)
        sid = good.subscribe("/joint_states")
        good.collect(sid, 50, 10)
        got = js_stamps(good, sid, 2.0)
        before = len(got) / 2.0
        assert before > 500, f"joint_states at {before}/s before any other client"
        cov_before, n_before = coverage(got, published(max(got)))

        # a client that subscribes to everything and then stops reading
        stalled = FoxgloveClient(url, max_queue=1, rcvbuf=4096)
        stalled.wait_topics(topics, 10)
        for t in topics:
            stalled.subscribe(t)
        # a client that subscribes and then vanishes without a close handshake
        vanish = FoxgloveClient(url)
        vanish.wait_topics(topics, 10)
        vsid = vanish.subscribe("/joint_states")
        vanish.collect(vsid, 100, 10)
        vanish.ws.socket.shutdown(socket.SHUT_RDWR)
        vanish.ws.socket.close()

        got = js_stamps(good, sid, 4.0)
        during = len(got) / 4.0
        cov, n_ref = coverage(got, published(max(got)))
        figures = (f"the good client got {cov:.1%} of the {n_ref} joint_states the reference reader got "
                   f"in its span with a stalled client ({during}/s), {cov_before:.1%} of {n_before} "
                   f"before ({before}/s)")
        assert cov > 0.8 and n_ref > 1000, figures
        print(figures)
        # the relay said it dropped for the stalled client
        end = time.monotonic() + 30
        while "full" not in view.stderr() and time.monotonic() < end:
            good.recv(0.2)
        assert "outbox for client" in view.stderr() and "full" in view.stderr(), view.log()
        assert "client disconnected" in view.stderr(), view.log()
        # ... and counted them: a WARN with the count (at most once a second)
        end = time.monotonic() + 10
        while "messages for slow clients" not in view.stderr() and time.monotonic() < end:
            good.recv(0.2)
        logged = [int(n) for n in re.findall(r"dropped (\d+) messages for slow clients", view.stderr())]
        assert logged and all(n > 0 for n in logged), view.log()
    finally:
        good.close()
        if stalled:
            stalled.ws.socket.close()
        if vanish:
            vanish.close()
    assert view.popen.poll() is None, view.log()
    # the exit summary carries the total, at least what was logged
    os.killpg(view.popen.pid, signal.SIGINT)
    view.popen.wait(15)
    m = re.search(r"dropped for slow clients: (\d+)", view.stdout())
    assert m and int(m.group(1)) >= sum(logged), view.log()


def test_ten_clients(spawn, rust_bin, ros_env):
    start_nodes(spawn, rust_bin)
    view, url = start_view(spawn, rust_bin, ros_env, free_port())
    clients = [FoxgloveClient(url) for _ in range(10)]
    results: Dict[int, Any] = {}
    n_js = 1000

    def run(i: int, c: FoxgloveClient) -> None:
        try:
            c.wait_topics(["/joint_states", "/tf"], 15)
            s = c.subscribe("/joint_states")
            t = c.subscribe("/tf")
            stamps, n_tf, first = [], 0, None
            end = time.monotonic() + 30
            while len(stamps) < n_js and time.monotonic() < end:
                f = c.recv(0.5)
                if not f or f[0] != "data":
                    continue
                if f[1] == s:
                    if first is None:  # decode one fully with the schema, the rest by offset
                        first = c.decoders[s].decode(f[3])
                    sec, nsec = struct.unpack_from("<iI", f[3], 4)
                    stamps.append(sec * 1_000_000_000 + nsec)
                elif f[1] == t:
                    n_tf += 1
            results[i] = (stamps, n_tf, first)
        except Exception as e:  # reported below
            results[i] = e

    threads = [threading.Thread(target=run, args=(i, c)) for i, c in enumerate(clients)]
    try:
        for th in threads:
            th.start()
        for th in threads:
            th.join(60)
        for i in range(10):
            r = results.get(i)
            assert not isinstance(r, Exception) and r is not None, f"client {i}: {r!r}\n{view.log()}"
            stamps, n_tf, first = r
            assert len(stamps) == n_js, f"client {i}: {len(stamps)} joint states"
            assert stamps == sorted(stamps), f"client {i}"
            assert stamps[0] == stamp_ns_d(first["header"]["stamp"])
            assert n_tf > 0, f"client {i}: no /tf"
        assert "(10 connected)" in view.stderr(), view.log()
    finally:
        for c in clients:
            c.close()
    assert view.returncode is None, view.log()


def test_malformed_client_messages_get_a_status(spawn, rust_bin, ros_env):
    view, url = start_view(spawn, rust_bin, ros_env, free_port())
    c = FoxgloveClient(url)
    try:
        c.wait_topics(["/robot_description", "/tf"], 10)
        bad = ["not json", "{}", json.dumps({"op": "subscribe"}), json.dumps({"op": "nonsense"}),
               json.dumps({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 999999}]}),
               json.dumps({"op": "unsubscribe", "subscriptionIds": "x"})]
        for i, m in enumerate(bad):
            n = len(c.status)
            c.ws.send(m)
            end = time.monotonic() + 5
            while len(c.status) == n and time.monotonic() < end:
                c.recv(0.2)
            assert len(c.status) > n, f"no status for {m!r}"
            assert c.status[-1]["level"] == 2, c.status[-1]
        c.ws.send(b"\x7f\x00garbage")
        c.pump(0.5)
        # still served, to this client and to a new one
        sid = c.subscribe("/robot_description")
        (_, rd), = c.collect(sid, 1, 5)
        assert rd["data"].startswith("<?xml")
        c2 = FoxgloveClient(url)
        c2.wait_topics(["/robot_description"], 5)
        c2.close()
        # a client offering no subprotocol we speak is refused in the handshake, and the
        # server goes on (test_both_subprotocols_are_accepted: the two we speak)
        from websockets.exceptions import InvalidStatus
        with pytest.raises(InvalidStatus):
            websockets_sync.connect(url, subprotocols=["foxglove.websocket.v2"], open_timeout=5)
    finally:
        c.close()
    assert view.returncode is None, view.log()


TOPIC_TYPES = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/joint_commands": "sensor_msgs/msg/JointState",
    "/rpp_controller/controller_state": "control_msgs/msg/JointTrajectoryControllerState",
    "/rpp_controller/fuzzy_state": "rpp_msgs/msg/FuzzyPdState",
    "/rpp_controller/adaptive_state": "rpp_msgs/msg/AdaptiveState",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/robot_description": "std_msgs/msg/String",
    "/tf": "tf2_msgs/msg/TFMessage",
}


def test_shipped_layout_names_served_topics_and_real_fields(repo_root):
    """launch_scripts/foxglove_layout.json: every message path is a topic rpp_view serves
    and a field chain that exists in its type (so no panel stays empty by a typo)."""
    layout = json.loads((repo_root / "launch_scripts" / "foxglove_layout.json").read_text())
    lib = msgdefs.default_library()
    paths = []
    for pid, cfg in layout["configById"].items():
        for p in cfg.get("paths", []):
            paths.append(p["value"])
        if "topicPath" in cfg:
            paths.append(cfg["topicPath"])
        for t in cfg.get("topics", {}):
            paths.append(t)
    assert len(paths) > 20
    for path in paths:
        topic, _, fields = path.partition(".")
        assert topic in TOPIC_TYPES, path
        if topic in ("/robot_description", "/tf"):
            continue
        spec = lib.spec(TOPIC_TYPES[topic])
        for part in filter(None, fields.split(".")):
            name = re.sub(r"\[\d+\]$", "", part)
            f = spec.field(name)
            if not f.type.is_builtin:
                spec = lib.spec(f.type.base)
    ids = set(layout["configById"])

    def leaves(node):
        if isinstance(node, str):
            return [node]
        return leaves(node["first"]) + leaves(node["second"])
    assert sorted(leaves(layout["layout"])) == sorted(ids)


def test_bad_arguments_and_busy_port_exit_cleanly(rust_bin, ros_env):
    exe = str(rust_bin("rpp_view"))
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        cases = [(["--port", str(port)], "Address already in use"),
                 (["--tf-period", "nan"], "--tf-period"),
                 (["--max-rate=-1"], "--max-rate"),
                 (["--max-rate", "inf"], "--max-rate"),
                 (["--model", "/nonexistent.yaml"], "--model"),
                 (["--ns", "bad ns!"], "--ns")]
        for args, text in cases:
            r = subprocess.run([exe, *args], capture_output=True, text=True, timeout=30, env=ros_env)
            assert r.returncode == 1, (args, r.returncode, r.stderr)
            assert text in r.stderr and "panic" not in r.stderr, (args, r.stderr)
    r = subprocess.run([exe, "--port", "0", "--duration", "0.5"], capture_output=True, text=True, timeout=30,
                       env=ros_env)
    assert r.returncode == 0, r.stderr
    assert re.search(r"rpp_view: serving ws://127\.0\.0\.1:\d+", r.stdout), r.stdout
    assert "rpp_view: received:" in r.stdout


def test_sim_publishes_tf_and_a_latched_robot_description(spawn, rust_bin, local_bus):
    """rpp_sim's publish_tf (default true): /tf over DDS equals the FK of the joint state with
    the same stamp, at most every 20 ms; robot_description reaches a subscriber that joins
    late (transient local); publish_tf:=false publishes neither."""
    sim = spawn(ros_cmd(rust_bin("rpp_sim")), name="rpp_sim")
    peer = Peer(local_bus("tf"))
    peer.listen("js", "joint_states", JS, depth=1000)
    peer.listen("tf", "/tf", "tf2_msgs/msg/TFMessage", reliable=True, depth=100)
    peer.wait(lambda: peer.count("tf") >= 20, 15, "20 /tf messages from rpp_sim")
    time.sleep(0.5)  # the late joiner
    desc = []
    peer.bus.subscription("robot_description", "std_msgs/msg/String", lambda m: desc.append(m), reliable=True,
                          depth=1, transient_local=True)
    peer.wait(lambda: desc, 10, "robot_description (transient local)")
    urdf = subprocess.run([str(rust_bin("rpp_model")), "urdf", "--params", "physical"], capture_output=True,
                          text=True, timeout=30, check=True).stdout
    assert str(desc[0].data) == urdf
    js = {stamp_ns(m.header.stamp): list(m.position) for _, m in peer.rec["js"]}
    checked = 0
    arrivals = [t for t, _ in peer.rec["tf"]]
    for _, m in peer.rec["tf"]:
        tfs = [{"header": {"frame_id": str(t.header.frame_id)}, "child_frame_id": str(t.child_frame_id),
                "transform": {"translation": {k: getattr(t.transform.translation, k) for k in "xyz"},
                              "rotation": {k: getattr(t.transform.rotation, k) for k in "xyzw"}}}
               for t in m.transforms]
        assert len(tfs) == 4
        q = js.get(stamp_ns(m.transforms[0].header.stamp))
        if q is None:
            continue
        _, p = compose_tf(tfs, "base_link", "tool0")
        assert max(abs(a - b) for a, b in zip(p, fk(q))) < 1e-12
        checked += 1
    assert checked >= 10, f"only {checked} /tf stamps matched a joint state"
    assert (arrivals[-1] - arrivals[0]) / (len(arrivals) - 1) >= 0.015
    sim.stop()

    sim2 = spawn(ros_cmd(rust_bin("rpp_sim"), params={"publish_tf": False}), name="rpp_sim_no_tf")
    peer.clear()
    peer.wait(lambda: peer.count("js") >= 50, 15, "joint states of the second sim")
    peer.clear("tf")  # what the first sim sent may still arrive until here
    peer.wait(lambda: peer.count("js") >= 300, 15, "joint states without /tf")
    assert peer.count("tf") == 0
    sim2.stop()


def test_controller_publish_tf_adds_the_setpoint_frame(spawn, rust_bin, local_bus):
    """rpp_controller publish_tf:=true (default false): /tf of the states it answers plus its
    reference as tool0_setpoint (the FK of the held position here), robot_description latched."""
    spawn(ros_cmd(rust_bin("rpp_sim"), params={"publish_tf": False}), name="rpp_sim")
    peer = Peer(local_bus("ctf"))
    peer.listen("tf", "/tf", "tf2_msgs/msg/TFMessage", reliable=True, depth=100)
    peer.listen("js", "joint_states", JS, depth=1000)
    peer.wait(lambda: peer.count("js") >= 100, 15, "joint states")
    time.sleep(0.5)
    assert peer.count("tf") == 0, "neither node publishes /tf (sim publish_tf:=false, controller default)"
    ctrl = spawn(ros_cmd(rust_bin("rpp_controller"), params={"publish_tf": True, "state_timeout": 0.5}),
                 name="rpp_controller")
    peer.wait(lambda: peer.count("tf") >= 10, 15, "/tf from the controller")
    m = peer.last("tf")
    frames = {(str(t.header.frame_id), str(t.child_frame_id)) for t in m.transforms}
    assert frames == {("base_link", "link1"), ("link1", "link2"), ("link2", "link3"), ("link3", "tool0"),
                      ("base_link", "tool0_setpoint")}, frames
    sp = next(t for t in m.transforms if str(t.child_frame_id) == "tool0_setpoint")
    # holding the first state it saw: the setpoint frame sits at the FK of the initial position
    want = fk([math.radians(30.0), 0.1, 0.5])
    got = [sp.transform.translation.x, sp.transform.translation.y, sp.transform.translation.z]
    assert max(abs(a - b) for a, b in zip(got, want)) < 1e-9, (got, want)
    desc = []
    peer.bus.subscription("robot_description", "std_msgs/msg/String", lambda d: desc.append(d), reliable=True,
                          depth=1, transient_local=True)
    peer.wait(lambda: desc, 10, "robot_description from the controller")
    assert str(desc[0].data).startswith("<?xml")
    assert ctrl.returncode is None, ctrl.log()


def test_shipped_rviz_config_matches_the_urdf_and_topics(repo_root):
    """launch_scripts/config/rpp.rviz: its fixed frame is the URDF's root link, the robot
    model comes from the transient-local robot_description topic the nodes publish, the TF
    display enables frames that exist (URDF links or tool0_setpoint), and the launch file
    starts rviz2 with this file."""
    import xml.etree.ElementTree as ET
    import yaml
    cfg = yaml.safe_load((repo_root / "launch_scripts" / "config" / "rpp.rviz").read_text())
    urdf = ET.parse(repo_root / "launch_scripts" / "config" / "rpp_arm.urdf").getroot()
    links = {e.get("name") for e in urdf.findall("link")}
    children = {j.find("child").get("link") for j in urdf.findall("joint")}
    roots = links - children
    vm = cfg["Visualization Manager"]
    assert [vm["Global Options"]["Fixed Frame"]] == sorted(roots), (vm["Global Options"], roots)
    displays = {d["Class"]: d for d in vm["Displays"]}
    rm = displays["rviz_default_plugins/RobotModel"]
    assert rm["Description Source"] == "Topic"
    assert rm["Description Topic"]["Value"] == "/robot_description"
    assert rm["Description Topic"]["Durability Policy"] == "Transient Local"
    frames = {k for k in displays["rviz_default_plugins/TF"]["Frames"] if k != "All Enabled"}
    assert frames and frames <= links | {"tool0_setpoint"}, frames - links
    launch = (repo_root / "launch_scripts" / "rpp.launch.py").read_text()
    assert '"rpp.rviz"' in launch and '"-d"' in launch


def test_max_rate_sends_the_newest_sample_at_most_that_often(spawn, rust_bin, ros_env):
    """``--max-rate`` (default 60 Hz): each relayed topic reaches a client at most that often
    and always as its newest sample — a 1 kHz joint_states decimated by keeping the newest
    shows stamp steps of about one send interval and a lag (arrival − stamp) that does not
    grow; queueing the oldest would show 1 ms steps and a growing lag. /tf keeps its own
    bound; the exit line counts received and relayed per topic, and what it received shows the
    sim's writer filtering for it (TIME_BASED_FILTER, RustDDS patch 22)."""
    start_nodes(spawn, rust_bin)
    for rate in (60.0, 25.0):
        args = () if rate == 60.0 else ("--max-rate", str(rate))   # 60: the default
        view, url = start_view(spawn, rust_bin, ros_env, free_port(), *args, "--duration", "9", relay_all=False)
        c = FoxgloveClient(url, max_queue=None)
        try:
            c.wait_topics(["/joint_states", "/rpp_controller/controller_state", "/tf"], 15)
            sid = c.subscribe("/joint_states")
            sid_cs = c.subscribe("/rpp_controller/controller_state")
            c.collect(sid, 5, 10)                     # streaming
            got: List[Tuple[float, int]] = []         # (arrival wall ns, stamp ns)
            n_cs = 0
            t0 = time.monotonic()
            while time.monotonic() - t0 < 3.0:
                f = c.recv(0.2)
                if f and f[0] == "data" and f[1] == sid:
                    got.append((time.time_ns(), stamp_ns_d(c.decoders[sid].decode(f[3])["header"]["stamp"])))
                elif f and f[0] == "data" and f[1] == sid_cs:
                    n_cs += 1
            span = time.monotonic() - t0
        finally:
            c.close()
        n = len(got)
        assert n <= rate * span + 2, (rate, n, span)
        assert n >= 0.6 * rate * span, (rate, n, span)            # about the bound, not far below
        assert n_cs <= rate * span + 2 and n_cs >= 0.6 * rate * span, (rate, n_cs)
        steps = [b[1] - a[1] for a, b in zip(got, got[1:])]
        assert min(steps) > 0, "stamps not increasing"
        assert sorted(steps)[len(steps) // 2] >= 0.7e9 / rate, ("median stamp step", sorted(steps)[len(steps) // 2])
        lags = [a - st for a, st in got]
        assert max(lags) < 100e6, ("a relayed sample was old", max(lags) / 1e6, "ms")
        assert abs(sum(lags[-10:]) / 10 - sum(lags[:10]) / 10) < 30e6, "the lag grew"
        view.wait(timeout=20)
        line = [ln for ln in view.stdout().splitlines() if ln.startswith("rpp_view: received:")][-1]
        m = re.search(r"/joint_states (\d+) \(relayed (\d+)\)", line)
        assert m, line
        received, relayed = int(m.group(1)), int(m.group(2))
        # the view reads the rate-bound topics best-effort with TIME_BASED_FILTER = its pass
        # period (min(20 ms, 0.5 / rate): 8.3 ms at 60 Hz, 20 ms at 25 Hz), which the sim's
        # RustDDS writer applies (patch 22): at most one sample per pass reaches it over the
        # 9 s, not the 9 000 the sim wrote; the view's gate then halves that again
        per_pass = min(0.020, 0.5 / rate)
        assert received <= 9.0 / per_pass * 1.1 + 5, (line, "the writer did not filter")
        assert received >= 1.5 * relayed, line


def test_both_subprotocols_are_accepted(spawn, rust_bin, ros_env):
    """The handshake (third_party/README.md, foxglove patch 2): ``foxglove.sdk.v1`` (the SDK's
    name) and ``foxglove.websocket.v1`` (npm @foxglove/ws-protocol, Foxglove Studio 1.x,
    foxglove_bridge's clients) are each accepted and echoed, the SDK's name preferred when
    both are offered; anything else is refused with HTTP 400 and the server goes on."""
    view, url = start_view(spawn, rust_bin, ros_env, free_port())
    for offer, chosen in ([["foxglove.websocket.v1"], "foxglove.websocket.v1"],
                          [["foxglove.sdk.v1"], "foxglove.sdk.v1"],
                          [["foxglove.websocket.v1", "foxglove.sdk.v1"], "foxglove.sdk.v1"],
                          [["x.y", "foxglove.websocket.v1"], "foxglove.websocket.v1"]):
        with websockets_sync.connect(url, subprotocols=offer, open_timeout=10) as ws:
            assert ws.subprotocol == chosen, (offer, ws.subprotocol)
            info = json.loads(ws.recv(timeout=10))
            assert info["op"] == "serverInfo" and info["name"] == "rpp_view", info
    for offer in (["foxglove.websocket.v2"], ["foxglove.sdk.v2", "x"]):
        with pytest.raises(Exception) as e:
            websockets_sync.connect(url, subprotocols=offer, open_timeout=10)
        assert "400" in str(e.value), (offer, e.value)
    with websockets_sync.connect(url, subprotocols=["foxglove.websocket.v1"], open_timeout=10) as ws:
        assert json.loads(ws.recv(timeout=10))["op"] == "serverInfo"
    assert view.returncode is None, view.log()


NPM_CLIENT = r"""
// A client built on npm @foxglove/ws-protocol (FoxgloveClient offers only
// foxglove.websocket.v1) and @foxglove/rosmsg2-serialization: subscribe to /joint_states,
// decode N messages with the advertised ros2msg schema, print them as JSON lines.
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");
const WebSocket = require("ws");
const [url, want] = [process.argv[2], Number(process.argv[3])];
const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const readers = new Map();
let n = 0;
const timer = setTimeout(() => { console.error("timeout"); process.exit(3); }, 20000);
client.on("serverInfo", (info) => console.log(JSON.stringify({ serverInfo: info.name, protocol: ws.protocol })));
client.on("advertise", (channels) => {
  for (const ch of channels) {
    if (ch.topic !== "/joint_states") continue;
    const defs = parse(ch.schema, { ros2: true });
    const sid = client.subscribe(ch.id);
    readers.set(sid, new MessageReader(defs));
    console.log(JSON.stringify({ channel: ch.topic, encoding: ch.encoding, schemaName: ch.schemaName }));
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const r = readers.get(subscriptionId);
  if (!r) return;
  const m = r.readMessage(new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
  console.log(JSON.stringify({ stamp: m.header.stamp, name: m.name, position: Array.from(m.position),
                               logTime: timestamp.toString() }));
  if (++n >= want) { clearTimeout(timer); client.close(); process.exit(0); }
});
client.on("error", (e) => { console.error("error", e?.message ?? e); });
"""


def test_npm_ws_protocol_client_subscribes_and_decodes(spawn, rust_bin, ros_env, local_bus, tmp_path):
    """A client from npm (@foxglove/ws-protocol, the library of Foxglove Studio 1.x and of
    foxglove_bridge's clients; installed into the test's temporary directory) connects with
    ``foxglove.websocket.v1``, subscribes to /joint_states and decodes the CDR with
    @foxglove/rosmsg2-serialization from the advertised schema: every decoded message equals
    the one a DDS peer received with the same header stamp."""
    import shutil
    npm = shutil.which("npm")
    node = shutil.which("node")
    if not npm or not node:
        pytest.skip("node/npm not installed")
    r = subprocess.run([npm, "install", "--no-audit", "--no-fund", "--silent", "--prefix", str(tmp_path),
                        "@foxglove/ws-protocol@0.8", "@foxglove/rosmsg@5", "@foxglove/rosmsg2-serialization@2",
                        "ws@8"], capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr[-2000:]
    (tmp_path / "client.js").write_text(NPM_CLIENT)
    start_nodes(spawn, rust_bin)
    view, url = start_view(spawn, rust_bin, ros_env, free_port(), "--max-rate", "50")
    peer = Peer(local_bus("npm"))
    peer.listen("js", "joint_states", JS, depth=5000)
    r = subprocess.run([node, str(tmp_path / "client.js"), url, "30"], capture_output=True, text=True, timeout=60,
                       cwd=str(tmp_path))
    assert r.returncode == 0, (r.returncode, r.stdout[-2000:], r.stderr[-2000:], view.log())
    lines = [json.loads(ln) for ln in r.stdout.splitlines() if ln.startswith("{")]
    assert lines[0] == {"serverInfo": "rpp_view", "protocol": "foxglove.websocket.v1"}, lines[0]
    assert {"channel": "/joint_states", "encoding": "cdr", "schemaName": "sensor_msgs/msg/JointState"} in lines
    msgs = [m for m in lines if "stamp" in m]
    assert len(msgs) == 30
    peer.spin(0.5)
    dds = {stamp_ns(s.header.stamp): s for _, s in peer.rec["js"]}
    matched = 0
    for m in msgs:
        assert m["name"] == ["theta1", "d2", "d3"], m
        st = m["stamp"]                     # @foxglove/rosmsg2-serialization names it nsec
        key = st["sec"] * 1_000_000_000 + st.get("nanosec", st.get("nsec"))
        if key in dds:
            assert m["position"] == list(dds[key].position), (m, dds[key])
            matched += 1
    assert matched >= 25, (matched, len(dds))

