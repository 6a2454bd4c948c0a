"""A demo-like run with the real ROS 2 tools, once per configuration (module-scoped
``demo``: rmw_fastrtps_cpp and rmw_cyclonedds_cpp with LOCALHOST; with RPP_ROS2_FULL=1
also Fast DDS with default discovery in a network namespace):

rpp_sim + rpp_controller; ``ros2 bag record -s mcap`` and ``rpp_record`` side by side on
the same topics; ``launch_scripts/send_setpoint.py`` (real rclpy) sends the paper's
Table 4 step and waits until the arm settles; ``ros2 topic echo --once`` of the
controller state and ``launch_scripts/monitor.py --once`` look at the settled arm; then
both recorders get SIGINT (their own process groups).

3. ``test_bags_complete`` / ``test_bags_equal`` — both bags are complete rosbag2
   directories, and hold the same messages: for each header stamp recorded by both,
   identical CDR bytes, the common stamps being ≥ 95 % of the shorter recording.
4. ``test_send_setpoint_rclpy`` / ``test_monitor_once`` — the project's scripts ran on
   rclpy (not the Cyclone DDS fallback), the controller accepted the setpoint and the arm
   settled at the target, the monitor printed the settled joints.
6. ``test_bag_play_rpp_record`` — ``ros2 bag play`` of the rpp_record bag, in a domain of
   its own with no nodes, is seen by ``ros2 topic echo --once``;
   ``test_plot_run_reads_ros2_bag`` — analysis/plot_run.py reads the ``ros2 bag record``
   bag and writes its PNGs and metrics.
"""
from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import pytest
import yaml

import ros_util as ru

TOPICS = ["/joint_states", "/joint_commands", "/rpp_controller/controller_state"]
# recorded as well, so the analysis finds the setpoint; compared by count only
EXTRA = ["/rpp_controller/joint_trajectory"]
TARGET = {"theta1": math.radians(10.0), "d2": 0.5, "d3": 1.0}
# the bags record the setpoint on the topic: --topic (the action is test_action.py's)
SETPOINT_ARGS = ["--topic", "--joints", "theta1=10deg,d2=0.5,d3=1.0"]
TOL = 2e-3
# Fast DDS in a network namespace too with RPP_ROS2_FULL=1 (+45 s)
DEMO_CONFIGS = ru.LOCALHOST_CONFIGS + ([ru.Config(ru.FASTRTPS, "netns")] if ru.FULL else [])
PNG_SIG = b"\x89PNG\r\n\x1a\n"


@dataclass
class Demo:
    cfg: ru.Config
    ros: ru.RosEnv
    ros2_bag: Path
    rpp_bag: Path
    bag_proc: ru.Proc
    rec_proc: ru.Proc
    ctl: ru.Proc
    setpoint: ru.CliResult
    monitor: ru.CliResult
    echo: ru.CliResult


def _stop_recorder(p: ru.Proc, timeout: float = 20.0) -> Optional[int]:
    """SIGINT to the recorder's process group; wait (bounded) for a clean exit."""
    if p.poll() is None:
        p.signal_group(signal.SIGINT)
    try:
        p.popen.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.stop(signal.SIGTERM)
    return p.poll()


@pytest.fixture(scope="module", params=DEMO_CONFIGS, ids=lambda c: c.id)
def demo(request, open_config, bins, tmp_path_factory):
    cfg: ru.Config = request.param
    tmp = tmp_path_factory.mktemp(f"demo_{cfg.id}")
    with open_config(cfg, tmp / "run") as ros:
        sim, ctl = ru.start_nodes(ros, bins)
        ros2_bag, rpp_bag = tmp / "ros2_bag", tmp / "rpp_bag"
        # --include-unpublished-topics: subscribe to joint_trajectory before send_setpoint's
        # publisher appears (it publishes once, volatile, right after matching)
        bag = ros.spawn(["ros2", "bag", "record", "-s", "mcap", "--include-unpublished-topics", "-o", ros2_bag,
                         *TOPICS, *EXTRA], name="ros2_bag_record")
        rec = ros.spawn([bins["rpp_record"], "-o", rpp_bag, *[t.lstrip("/") for t in TOPICS + EXTRA]],
                        name="rpp_record", env={"RUST_LOG": "info"})
        for t in TOPICS + EXTRA:
            bag.wait_output(f"Subscribed to topic '{t}'", 30)
        for t in TOPICS:             # rpp_record subscribes when a writer appears
            rec.wait_output(f"recording {t}", 30)
        time.sleep(0.5)
        sp = ros.run(["python3", ru.LAUNCH_SCRIPTS / "send_setpoint.py", *SETPOINT_ARGS, "--timeout", "20"],
                     timeout=60)
        echo = ros.run(["ros2", "topic", "echo", "--once", "--no-daemon", "--spin-time", "3",
                        "/rpp_controller/controller_state"], timeout=30)
        mon = ros.run(["python3", ru.LAUNCH_SCRIPTS / "monitor.py", "--once", "--timeout", "10", "--gather", "2"],
                      timeout=40)
        time.sleep(0.5)
        _stop_recorder(bag)
        _stop_recorder(rec)
        yield Demo(cfg, ros, ros2_bag, rpp_bag, bag, rec, ctl, sp, mon, echo)


# ----------------------------------------------------------------------------------------
# 3. the two bags


def _metadata(bag: Path) -> dict:
    p = bag / "metadata.yaml"
    assert p.is_file(), f"{bag}: no metadata.yaml (files: {sorted(x.name for x in bag.iterdir()) if bag.is_dir() else '-'})"
    return yaml.safe_load(p.read_text())["rosbag2_bagfile_information"]


def read_raw(bag: Path) -> Dict[str, List[Tuple[int, bytes]]]:
    """topic -> [(header stamp ns, CDR bytes)] of every message in the bag's MCAP files."""
    from mcap.reader import make_reader
    out: Dict[str, List[Tuple[int, bytes]]] = {}
    files = [bag / f for f in _metadata(bag)["relative_file_paths"]]
    for f in files:
        with open(f, "rb") as fh:
            for _schema, channel, message in make_reader(fh).iter_messages():
                d = bytes(message.data)
                # CDR: 4-byte encapsulation, then header.stamp (int32 sec, uint32 nanosec)
                sec = int.from_bytes(d[4:8], "little" if d[1] == 1 else "big", signed=True)
                nsec = int.from_bytes(d[8:12], "little" if d[1] == 1 else "big")
                out.setdefault(channel.topic, []).append((sec * 1_000_000_000 + nsec, d))
    return out


def test_bags_complete(demo):
    """Both recorders stop on SIGINT with status 0 and leave complete bags: metadata.yaml
    (mcap storage, the recorded topics with types, counts equal to the MCAP content)."""
    problems = []
    for name, p in (("ros2 bag record", demo.bag_proc), ("rpp_record", demo.rec_proc)):
        if p.poll() != 0:
            problems.append(f"{name}: {ru.rc_text(p.poll())}\n{p.log()}")
    assert not problems, "\n".join(problems)
    for bag in (demo.ros2_bag, demo.rpp_bag):
        md = _metadata(bag)
        assert md["storage_identifier"] == "mcap", md
        topics = {t["topic_metadata"]["name"]: t for t in md["topics_with_message_count"]}
        raw = read_raw(bag)
        for t in TOPICS:
            assert t in topics and topics[t]["message_count"] > 0, f"{bag}: {t} missing/empty in metadata"
            assert topics[t]["message_count"] == len(raw.get(t, [])), f"{bag}: {t} metadata count != MCAP messages"
        assert topics["/joint_states"]["topic_metadata"]["type"] == "sensor_msgs/msg/JointState"


def test_bags_equal(demo):
    """Same messages in both bags over their common window, compared by header stamp:

    * the stamps recorded by both are ≥ 95 % of the shorter recording's, per topic;
    * /joint_states (one message per stamp): identical CDR bytes for every common stamp;
    * /joint_commands, controller_state: a stamp can carry several messages (the
      controller answers a late state again each cycle); per common stamp one bag's
      messages must be a subset of the other's — never different bytes. A recorder that
      missed some of them (ros2 bag's KeepLast reader under load) is reported, not failed.
    """
    a, b = read_raw(demo.ros2_bag), read_raw(demo.rpp_bag)
    report = {}
    problems = []
    for t in TOPICS:
        ma: Dict[int, List[bytes]] = {}
        mb: Dict[int, List[bytes]] = {}
        for s, d in a.get(t, []):
            ma.setdefault(s, []).append(d)
        for s, d in b.get(t, []):
            mb.setdefault(s, []).append(d)
        common = set(ma) & set(mb)
        shorter = min(len(ma), len(mb))
        conflict, partial, missing = [], 0, {"ros2_bag": 0, "rpp_record": 0}
        for s in common:
            x, y = sorted(ma[s]), sorted(mb[s])
            if x == y:
                continue
            sx, sy = set(x), set(y)
            if t == "/joint_states" or not (sx <= sy or sy <= sx):
                conflict.append(s)
            else:
                partial += 1
                missing["ros2_bag" if len(x) < len(y) else "rpp_record"] += abs(len(x) - len(y))
        report[t] = {"ros2_bag": len(a.get(t, [])), "rpp_record": len(b.get(t, [])), "common_stamps": len(common),
                     "different_bytes": len(conflict), "stamps_partly_missed": partial, "messages_missed": missing}
        if shorter == 0 or len(common) < 0.95 * shorter:
            problems.append(f"{t}: only {len(common)} common stamps of {shorter}")
        if conflict:
            s = sorted(conflict)[0]
            x, y = sorted(ma[s]), sorted(mb[s])
            i = next((k for k in range(min(len(x[0]), len(y[0]))) if x[0][k] != y[0][k]), None)
            problems.append(f"{t}: {len(conflict)} stamps with different bytes, e.g. stamp {s}: {len(x)} vs {len(y)} "
                            f"messages, sizes {[len(m) for m in x]} / {[len(m) for m in y]}, first differing byte {i}")
    for t in EXTRA:
        report[t] = {"ros2_bag": len(a.get(t, [])), "rpp_record": len(b.get(t, []))}
    ru.EXTRA_REPORT.append(f"{demo.cfg.id}: bags {json.dumps(report)}")
    assert not problems, f"{problems}\n{report}"


# ----------------------------------------------------------------------------------------
# 4. the project's scripts on rclpy


def _json_line(text: str) -> dict:
    lines = [ln for ln in text.splitlines() if ln.startswith("{")]
    assert lines, f"no JSON line in {text!r}"
    return json.loads(lines[-1])


def test_send_setpoint_rclpy(demo):
    """send_setpoint.py used rclpy (its 'backend rclpy' line and JSON), the controller
    accepted the step (its log, and controller_state's reference = the target) and the
    arm settled within 2 mm/mrad of the Table 4 target."""
    r = demo.setpoint
    assert r.rc == 0 and not r.timed_out, r.describe()
    res = _json_line(r.stdout)
    assert res.get("backend") == "rclpy", res
    assert re.search(r"send_setpoint: backend rclpy \(domain \d+, RMW " + demo.cfg.rmw, r.stderr), r.stderr
    assert res["settled"], res
    for j, e in res["final_error"].items():
        assert abs(e) <= TOL, (j, res)
    assert "setpoint accepted: 1 point(s)" in demo.ctl.stderr() + demo.ctl.stdout(), demo.ctl.log()
    # the settled controller state, as the real CLI decodes it
    e = demo.echo
    assert e.rc == 0 and not e.timed_out, e.describe()
    msg = yaml.safe_load(e.stdout.split("---")[0])
    ref = dict(zip(msg["joint_names"], msg["reference"]["positions"]))
    fb = dict(zip(msg["joint_names"], msg["feedback"]["positions"]))
    for j, v in TARGET.items():
        assert abs(ref[j] - v) < 1e-9, (j, ref)
        assert abs(fb[j] - v) <= TOL, (j, fb)


def test_monitor_once(demo):
    """monitor.py --once (rclpy backend) prints a table with the three joints at the
    target and joint_states arriving at about 1 kHz."""
    r = demo.monitor
    assert r.rc == 0 and not r.timed_out, r.describe()
    assert "monitor: backend rclpy" in r.stderr, r.stderr
    assert "backend=rclpy" in r.stdout, r.stdout
    for j, v in TARGET.items():
        m = re.search(rf"^{j}\s+(\S+)", r.stdout, re.M)
        assert m, f"no row for {j}:\n{r.stdout}"
        assert abs(float(m.group(1)) - v) <= 5e-3, (j, m.group(0))
    m = re.search(r"joint_states (\S+) Hz \((\d+)\)", r.stdout)
    assert m and int(m.group(2)) > 0, r.stdout


# ----------------------------------------------------------------------------------------
# 6. playback and analysis


def test_bag_play_rpp_record(demo, open_config, tmp_path):
    """``ros2 bag play --loop`` of the rpp_record bag (own domain, no nodes) is decoded by
    ``ros2 topic echo --once /joint_states`` (the recorded joints and the message type)."""
    md = _metadata(demo.rpp_bag)
    assert md["message_count"] > 0
    with open_config(demo.cfg, tmp_path / "play") as ros:
        play = ros.spawn(["ros2", "bag", "play", "--loop", demo.rpp_bag], name="ros2_bag_play")
        r = ros.run(["ros2", "topic", "echo", "--once", "--no-daemon", "--spin-time", "3", "/joint_states",
                     "sensor_msgs/msg/JointState"], timeout=40)
        alive = play.poll() is None
        play.stop(signal.SIGINT, grace=8)
    assert alive, play.log()
    assert r.rc == 0 and not r.timed_out, r.describe() + "\n" + play.log()
    msg = yaml.safe_load(r.stdout.split("---")[0])
    assert msg["name"] == ["theta1", "d2", "d3"], msg
    assert len(msg["position"]) == 3 and msg["header"]["stamp"]["sec"] > 0, msg


def test_plot_run_reads_ros2_bag(demo, tmp_path):
    """analysis/plot_run.py on the ``ros2 bag record`` bag: exit 0, position/velocity/effort
    PNGs, metrics.json; when the bag caught the setpoint message (see below), the Table 4
    target and final errors within tolerance."""
    out = tmp_path / "plots"
    r = subprocess.run([sys.executable, str(ru.REPO_ROOT / "analysis" / "plot_run.py"), str(demo.ros2_bag),
                        "--out", str(out)], capture_output=True, text=True, timeout=300, cwd=str(ru.REPO_ROOT))
    assert r.returncode == 0, r.stdout + r.stderr
    for name in ("position.png", "velocity.png", "effort.png"):
        p = out / name
        assert p.is_file() and p.read_bytes()[:8] == PNG_SIG and p.stat().st_size > 5000, name
    m = json.loads((out / "metrics.json").read_text())
    assert m["joints"] or m.get("error") == "no setpoint", m
    if not read_raw(demo.ros2_bag).get("/rpp_controller/joint_trajectory"):
        # send_setpoint.py publishes once (volatile) 0.25 s after its first subscriber
        # matched: ros2 bag's reader may match the new writer later and miss it
        ru.EXTRA_REPORT.append(f"{demo.cfg.id}: ros2 bag missed the setpoint message (plot_run ran without it)")
        return
    sp = m.get("setpoint") or {}
    assert sp.get("target"), f"no setpoint found in the bag: {m.get('error')} {sorted(m)}"
    for j, v in TARGET.items():
        assert abs(sp["target"][j] - v) < 1e-9, sp
        assert abs(m["joints"][j]["final_error"]) <= TOL, m["joints"][j]
