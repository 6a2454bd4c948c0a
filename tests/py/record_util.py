"""Helpers for the rpp_record tests (tests/py/test_record.py) and its bench.

As a module: ``expected_message(topic, k)`` builds the k-th message a known publisher
sends on each test topic (as a plain dict of values), ``check_message(topic, k, msg)``
compares a decoded message (rosbags) with it, ``read_rosbags(dir)`` / ``read_mcap(path)``
read a bag with the ``rosbags`` / ``mcap`` PyPI packages.

As a script (run through the ``spawn`` fixture, so it is cleaned up)::

    python3 record_util.py publish --count 500 --rate 1000 [--topics js,jc,traj,diag]
                                   [--namespace /] [--wait-matched 15] [--min-matched 1] [--best-effort]

publishes with cyclonedds (``launch_scripts/rpp_bus``), after waiting until every
publisher has a matched reader, and prints ``matched`` then ``published N`` (per topic).
``--count 0`` publishes until killed.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Tuple

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
if str(REPO / "launch_scripts") not in sys.path:
    sys.path.insert(0, str(REPO / "launch_scripts"))

# short name -> (topic relative to the namespace, ROS type, every k-th step)
TOPICS = {
    "js": ("joint_states", "sensor_msgs/msg/JointState", 1),
    "jc": ("joint_commands", "sensor_msgs/msg/JointState", 1),
    "traj": ("rpp_controller/joint_trajectory", "trajectory_msgs/msg/JointTrajectory", 100),
    "diag": ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", 50),
    # for the bench's third 1 kHz topic
    "cs": ("rpp_controller/controller_state", "control_msgs/msg/JointTrajectoryControllerState", 1),
}
NAMES = ["theta1", "d2", "d3"]
STAMP_SEC = 1_000


def expected_message(short: str, k: int) -> Dict[str, Any]:
    """The k-th message of topic ``short`` (k counts that topic's own messages, from 0)."""
    stamp = {"sec": STAMP_SEC + k // 1000, "nanosec": (k % 1000) * 1_000_000 + 7}
    if short == "js":
        return {"header": {"stamp": stamp, "frame_id": "base"}, "name": NAMES,
                "position": [math.radians(30) - k * 1e-3, 0.1 + k * 1e-3, 0.5 + 2 * k * 1e-3],
                "velocity": [0.1, 0.2, 0.3], "effort": [1.5, 49.05, 0.25]}
    if short == "jc":
        return {"header": {"stamp": stamp, "frame_id": ""}, "name": NAMES, "position": [], "velocity": [],
                "effort": [float(k), 49.05, -float(k)]}
    if short == "traj":
        return {"header": {"stamp": stamp, "frame_id": ""}, "joint_names": NAMES,
                "points": [{"positions": [math.radians(10), 0.5 + k * 0.01, 1.0], "velocities": [],
                            "accelerations": [], "effort": [], "time_from_start": {"sec": 0, "nanosec": 0}}]}
    if short == "diag":
        return {"header": {"stamp": stamp, "frame_id": ""},
                "status": [{"level": 0, "name": "rpp_controller: loop", "message": "ok", "hardware_id": "rpp",
                            "values": [{"key": "rate_hz", "value": "1000.0"},
                                       {"key": "missed_cycles", "value": str(k)}]}]}
    if short == "cs":
        def point(a):
            return {"positions": [a, a + 0.1, a + 0.2], "velocities": [0.0, 0.1, 0.2], "accelerations": [],
                    "effort": [], "time_from_start": {"sec": 0, "nanosec": 0}}
        return {"header": {"stamp": stamp, "frame_id": ""}, "joint_names": NAMES,
                "reference": point(0.5), "feedback": point(0.5 - k * 1e-6), "error": point(k * 1e-6),
                "output": {"positions": [], "velocities": [], "accelerations": [],
                           "effort": [1.5, 49.05, float(k)], "time_from_start": {"sec": 0, "nanosec": 0}},
                "multi_dof_joint_names": [], "speed_scaling_factor": 1.0}
    raise KeyError(short)


def _close(a: Any, b: Any, path: str) -> None:
    if isinstance(b, dict):
        for key, v in b.items():
            _close(getattr(a, key), v, f"{path}.{key}")
    elif isinstance(b, list):
        seq = list(a)
        assert len(seq) == len(b), f"{path}: {len(seq)} items, expected {len(b)}"
        for i, (x, y) in enumerate(zip(seq, b)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(b, float):
        assert float(a) == b, f"{path}: {a!r} != {b!r}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def check_message(short: str, k: int, msg: Any) -> None:
    """Assert that a rosbags-decoded message equals the k-th published one (exactly)."""
    _close(msg, expected_message(short, k), f"{short}[{k}]")


def short_of(topic: str) -> str:
    base = topic.rstrip("/")
    for short, (name, _, _) in TOPICS.items():
        if base == name or base.endswith("/" + name.lstrip("/")):
            return short
    raise KeyError(topic)


def load_yaml(text: str) -> Any:
    """Parse YAML with ruamel.yaml (a dependency of rosbags); maps keep their order."""
    from ruamel.yaml import YAML
    return YAML(typ="safe", pure=True).load(text)


def typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def read_rosbags(bag: Path) -> Tuple[Any, List[Tuple[str, str, int, Any, bytes]]]:
    """(reader facts, [(topic, type, log time, decoded message, raw)]) with rosbags."""
    from rosbags.rosbag2 import Reader
    ts = typestore()
    out = []
    with Reader(bag) as r:
        facts = {"message_count": r.message_count,
                 "connections": {c.topic: (c.msgtype, c.msgcount) for c in r.connections},
                 "duration": r.duration, "start_time": r.start_time}
        for conn, t, raw in r.messages():
            out.append((conn.topic, conn.msgtype, t, ts.deserialize_cdr(raw, conn.msgtype), bytes(raw)))
    return facts, out


def read_mcap(path: Path):
    """(summary, [(channel, schema, message)]) with the mcap package (seeking reader)."""
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        msgs = [(ch, sc, m) for sc, ch, m in r.iter_messages(log_time_order=False)]
    return summary, msgs


def stream_count(path: Path) -> Tuple[int, str]:
    """Messages the mcap package's streaming reader yields before the file ends or breaks."""
    from mcap.stream_reader import StreamReader
    from mcap.records import Message
    n, why = 0, "end of file"
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False).records:
                if isinstance(rec, Message):
                    n += 1
        except Exception as e:   # noqa: BLE001  (a cut-off file ends in an error)
            why = f"{type(e).__name__}: {e}"
    return n, why


# ----------------------------------------------------------------------------------------
# publisher

def publish(args) -> int:
    from rpp_bus import Bus
    shorts = [s for s in args.topics.split(",") if s]
    with Bus("record_test_pub", namespace=args.namespace, backend="cyclonedds") as bus:
        pubs = {s: bus.publisher(TOPICS[s][0], TOPICS[s][1], reliable=not args.best_effort, depth=args.depth)
                for s in shorts}
        deadline = time.monotonic() + args.wait_matched
        for s, p in pubs.items():
            if not bus.wait_for_matched(p, max(0.0, deadline - time.monotonic()), count=args.min_matched):
                print(f"not matched: {s}", flush=True)
                return 3
        time.sleep(args.settle)
        print("matched", flush=True)
        counts = {s: 0 for s in shorts}
        period = 1.0 / args.rate
        t_next = time.monotonic()
        step = 0
        while args.count == 0 or step < args.count:
            for s in shorts:
                if step % TOPICS[s][2] == 0:
                    pubs[s].publish(expected_message(s, counts[s]))
                    counts[s] += 1
            step += 1
            t_next += period
            delay = t_next - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -0.5:
                t_next = time.monotonic()   # fell far behind: do not burst
            if args.count == 0 and step % 1000 == 0:
                print("published " + " ".join(f"{s}={n}" for s, n in counts.items()), flush=True)
        time.sleep(args.linger)
        print("published " + " ".join(f"{s}={n}" for s, n in counts.items()), flush=True)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("publish")
    p.add_argument("--count", type=int, default=500, help="steps (0: until killed)")
    p.add_argument("--rate", type=float, default=1000.0, help="steps per second")
    p.add_argument("--topics", default="js,jc,traj,diag")
    p.add_argument("--namespace", default="/")
    p.add_argument("--depth", type=int, default=1000)
    p.add_argument("--best-effort", action="store_true", help="best-effort publishers (default reliable)")
    p.add_argument("--wait-matched", type=float, default=15.0)
    p.add_argument("--min-matched", type=int, default=1, help="readers each publisher waits for")
    p.add_argument("--settle", type=float, default=0.3)
    p.add_argument("--linger", type=float, default=1.0)
    args = ap.parse_args(argv)
    if args.cmd == "publish":
        return publish(args)
    return 2


if __name__ == "__main__":
    sys.exit(main())
