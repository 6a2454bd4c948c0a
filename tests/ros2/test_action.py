"""9. ``~/follow_joint_trajectory``: rpp_controller's ``control_msgs/action/FollowJointTrajectory``
server with joint_trajectory_controller's semantics, under rmw_fastrtps_cpp and
rmw_cyclonedds_cpp, with LOCALHOST discovery on the host and default discovery in a
network namespace.

* ``test_action_rclpy`` — ``action_probe.py`` (a real rclpy ``ActionClient``): a goal with
  feedback (≥ 10 messages, JTC's layout) that SUCCEEDS within its goal tolerance, a late and a
  repeated ``get_result``, a late subscriber of the transient-local status; every rejection
  rule; a path tolerance abort and a goal-time abort with JTC's codes and strings; preemption
  (the first goal's result at once); cancel (CANCELED, empty result, the arm holding) with
  the cancel service's codes; a topic trajectory during a goal (judged against it);
  deactivation during a goal (ABORTED with JTC's text; goals rejected while inactive).
* ``test_goals_back_to_back_while_recording`` (LOCALHOST configurations) — ten goals while
  rpp_record records: all SUCCEED, no joint state lost (simulated time: stamps 1 ms apart).
* ``test_action_cli`` (LOCALHOST configurations) — ``ros2 action list -t`` / ``info`` show the
  server with its type, ``ros2 topic info -v`` the feedback and status topics' type hashes; 20 fresh ``ros2 action send_goal`` processes
  each end SUCCEEDED, none hangs; ``launch_scripts/config/moveit_controllers.yaml`` names
  this action and these joints; the README's rclpy example reaches its goal;
  ``send_setpoint.py`` sends a goal by default (rclpy) and exits 0 on SUCCEEDED.
"""
from __future__ import annotations

import json
import signal
import time

import pytest

import ros_util as ru

PROBE = ru.REPO_ROOT / "tests" / "ros2" / "action_probe.py"
ACTION = "/rpp_controller/follow_joint_trajectory"
CASES = ["success", "rejections", "path", "goal_time", "preempt", "cancel", "topic_during_goal", "deactivate"]


def _cases(r) -> dict:
    out = {}
    for ln in r.stdout.splitlines():
        if ln.startswith("{"):
            d = json.loads(ln)
            out[d.get("case", "?")] = d
    return out


@pytest.mark.parametrize("cfg", ru.ALL_CONFIGS, ids=lambda c: c.id)
def test_action_rclpy(cfg, open_config, bins, tmp_path):
    with open_config(cfg, tmp_path) as ros:
        sim, ctl = ru.start_nodes(ros, bins)
        r = ros.run(["python3", PROBE, *CASES, "--timeout", "20"], timeout=240)
        got = _cases(r)
        ctx = f"[{ros.describe()}]\n{r.describe()}\n{ctl.log()}"
        assert set(got) == set(CASES) and all(c["ready"] for c in got.values()), ctx
        ru.EXTRA_REPORT.append(f"{cfg.id}: action: " + json.dumps(
            {k: {x: y for x, y in v.items() if x in ("result", "feedback_count", "hold_drift", "first_result_after_s", "accepted_after_s", "cancel_answered_after_s")}
             for k, v in got.items()}))

        s = got["success"]
        assert s["accepted"] and s["result"] == {"status": 4, "error_code": 0,
                                                 "error_string": "Goal successfully reached!"}, ctx
        assert all(abs(a - b) <= 0.02 for a, b in zip(s["final"], s["target"])), (s["final"], s["target"], s)
        assert s["feedback_count"] >= 10, s          # 20 Hz over a 2 s move and its settling
        f = s["feedback_sample"]
        assert f["joint_names"] == ["theta1", "d2", "d3"] and 0 < f["t_desired"] < 2.0, f
        assert all(abs(e - (d - a)) < 1e-12 for e, d, a in zip(f["error"], f["desired"], f["actual"])), f
        assert s["late_result"] == s["result"] and s["repeated_result"] == s["result"], s
        assert [s["goal_id"], 4] in s["late_status"], s

        rej = got["rejections"]
        for rule in ("empty joint_names", "unknown joint", "repeated joint", "no points", "size mismatch",
                     "not finite", "outside limits", "times not increasing", "moving at the end", "already ended"):
            assert rej[rule] is False, f"{rule}: {rej}"
        assert rej["partial accepted"] is True, rej

        assert got["path"]["result"] == {"status": 6, "error_code": -4,
                                         "error_string": "Aborted due to path tolerance violation"}, got["path"]
        assert got["path"]["hold_drift"] < 2e-3, got["path"]
        g = got["goal_time"]["result"]
        assert (g["status"], g["error_code"]) == (6, -5), g
        assert g["error_string"].startswith("Aborted due to goal_time_tolerance exceeding by "), g

        pre = got["preempt"]
        assert pre["accepted"] == [True, True], pre
        assert pre["first"] == {"status": 6, "error_code": -1,
                                "error_string": "Current goal preempted by new incoming action."}, pre
            # the first goal would end 2.5 s after the second was sent: its preempted result must
        # come well before that (the time includes the second's acceptance round trip and
        # rclpy's get_result on a loaded host, seen at 1.16 s in CI)
        assert pre["first_result_after_s"] < 2.0 and pre["second"]["status"] == 4, pre

        c = got["cancel"]
        assert (c["cancel_code"], c["canceling"]) == (0, 1), c
        assert c["result"] == {"status": 5, "error_code": 0, "error_string": ""}, c
        assert c["hold_drift"] < 2e-3, c
        assert (c["unknown_code"], c["terminated_code"]) == (2, 3), c
        # the goal's and the cancel's round trips: ~10 ms (two service ticks of 5 ms); 1.5 s
        # when the probe's executor starved (rclpy#1223), and the goal ended before its cancel
        assert c["accepted_after_s"] < 0.5 and c["cancel_answered_after_s"] < 0.5, c

        t = got["topic_during_goal"]
        assert t["accepted"] and t["result"]["status"] == 4, t
        assert abs(t["final"][1] - 0.3) < 0.02, t          # the topic's target, not the goal's 0.8

        d = got["deactivate"]
        assert d["accepted"] and d["deactivated"] and d["reactivated"], d
        assert d["result"] == {"status": 6, "error_code": -1,
                               "error_string": "Current goal cancelled during deactivate transition."}, d
        assert d["accepted_while_inactive"] is False, d
        assert ctl.poll() is None and sim.poll() is None, ctl.log()


def test_moveit_controllers_file_names_the_served_action():
    import yaml
    cfg = yaml.safe_load((ru.REPO_ROOT / "launch_scripts" / "config" / "moveit_controllers.yaml").read_text())
    m = cfg["moveit_simple_controller_manager"]
    (name,) = m["controller_names"]
    c = m[name]
    assert cfg["moveit_controller_manager"] == "moveit_simple_controller_manager/MoveItSimpleControllerManager"
    assert (c["type"], f"/{name}/{c['action_ns']}") == ("FollowJointTrajectory", ACTION)
    assert c["joints"] == ["theta1", "d2", "d3"]   # the feedback's joint_names (test_action_rclpy)


def _stamps(bag, topic: str):
    """Header stamps (ns) of `topic` in the bag's MCAP files, in file order."""
    import yaml
    from mcap.reader import make_reader
    md = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    out = []
    for f in md["relative_file_paths"]:
        with open(bag / f, "rb") as fh:
            for _s, ch, m in make_reader(fh).iter_messages():
                if ch.topic == topic:
                    d = bytes(m.data)
                    order = "little" if d[1] == 1 else "big"
                    out.append(int.from_bytes(d[4:8], order, signed=True) * 1_000_000_000
                               + int.from_bytes(d[8:12], order))
    return out


@pytest.mark.parametrize("cfg", ru.LOCALHOST_CONFIGS, ids=lambda c: c.id)
def test_goals_back_to_back_while_recording(cfg, open_config, bins, tmp_path):
    """Ten goals back to back while rpp_record records: every one SUCCEEDS and no joint state
    is lost. The sim runs free in simulated time (stamps = plant time, exactly 1 ms apart), so
    a lost sample is a gap in the recorded stamps."""
    sim_time = ("-p", "use_sim_time:=true")
    with open_config(cfg, tmp_path) as ros:
        bag = tmp_path / "bag"
        rec = ros.spawn([bins["rpp_record"], "-o", bag, "joint_states", "joint_commands"], name="rpp_record",
                        env={"RUST_LOG": "info"})
        sim, ctl = ru.start_nodes(ros, bins, sim_args=(*sim_time, "-p", "lockstep:=false"), ctl_args=sim_time)
        rec.wait_output("recording /joint_states", 30)
        r = ros.run(["python3", PROBE, "burst", "--timeout", "20"], timeout=120)
        got = _cases(r).get("burst")
        time.sleep(0.3)
        rec.signal_group(signal.SIGINT)
        rec.popen.wait(timeout=20)
        ctx = f"[{ros.describe()}]\n{r.describe()}\n{ctl.log()}"
        assert got and [x and x["status"] for x in got["results"]] == [4] * 10, ctx
        stamps = _stamps(bag, "/joint_states")
        gaps = [(a, b) for a, b in zip(stamps, stamps[1:]) if b - a != 1_000_000]
        ru.EXTRA_REPORT.append(f"{cfg.id}: 10 goals in {got['seconds']:.2f} s, {len(stamps)} joint states "
                               f"recorded, {len(gaps)} gaps")
        assert len(stamps) > 1000 * got["seconds"] * 0.9, (len(stamps), got)
        assert not gaps, f"{len(gaps)} gaps in the recorded joint_states, first {gaps[:3]}"


def test_readme_example_reaches_its_goal(open_config, bins, tmp_path):
    """The README's ten-line rclpy example, as it is written there, against the nodes."""
    text = (ru.REPO_ROOT / "README.md").read_text()
    start = text.index("```python\nimport rclpy\nfrom rclpy.action")
    code = text[start + len("```python\n"):text.index("```", start + 10)]
    assert len(code.strip().splitlines()) <= 12, code
    script = tmp_path / "example.py"
    script.write_text(code)
    with open_config(ru.LOCALHOST_CONFIGS[0], tmp_path) as ros:
        ru.start_nodes(ros, bins)
        r = ros.run(["python3", script], timeout=60)
        assert r.stdout.strip().endswith("Goal successfully reached!"), f"{r.describe()} [{ros.describe()}]"


@pytest.mark.parametrize("cfg", ru.LOCALHOST_CONFIGS, ids=lambda c: c.id)
def test_send_setpoint_goal_with_rclpy(cfg, open_config, bins, tmp_path):
    """send_setpoint.py's default: a goal through rclpy's ActionClient; exit 0 on SUCCEEDED."""
    with open_config(cfg, tmp_path) as ros:
        ru.start_nodes(ros, bins)
        r = ros.run(["python3", ru.LAUNCH_SCRIPTS / "send_setpoint.py", "--joints", "theta1=0.7,d2=0.3,d3=0.6",
                     "--duration", "1", "--timeout", "20"], timeout=60)
        out = json.loads(r.stdout.strip().splitlines()[-1]) if r.stdout.strip() else {}
        assert r.rc == 0 and out.get("backend") == "rclpy", f"{r.describe()} [{ros.describe()}]"
        assert out["result"]["status"] == "SUCCEEDED" and out["settled"], out
        assert "send_setpoint: feedback t=" in r.stderr, r.stderr


def test_action_cli(open_config, bins, tmp_path):
    runs = 20
    for cfg in [c for c in ru.ALL_CONFIGS if c.discovery != "netns"]:
        with open_config(cfg, tmp_path / cfg.id) as ros:
            sim, ctl = ru.start_nodes(ros, bins)
            r = ros.ros2("action", "list", "-t", timeout=30)
            assert f"{ACTION} [control_msgs/action/FollowJointTrajectory]" in r.stdout, r.describe()
            r = ros.ros2("action", "info", ACTION, timeout=30)
            assert "Action servers: 1" in r.stdout and "/rpp_controller" in r.stdout, r.describe()
            # the action's topics carry rosidl's type hashes (Jazzy's FollowJointTrajectory.json,
            # GoalStatusArray.json); the status is transient local
            for part, h in (("feedback", "RIHS01_80398fcb9674a79081a9906e2ccf0c804dd7cb15e22e362e606ee87186beab71"),
                            ("status", "RIHS01_6c1684b00f177d37438febe6e709fc4e2b0d4248dca4854946f9ed8b30cda83e")):
                r = ros.ros2("topic", "info", "-v", f"{ACTION}/_action/{part}", "--no-daemon", timeout=30)
                assert f"Topic type hash: {h}" in r.stdout and "Node name: rpp_controller" in r.stdout, r.describe()
                if part == "status":
                    assert "Durability: TRANSIENT_LOCAL" in r.stdout, r.describe()
            for i in range(runs):
                d2 = 0.3 if i % 2 else 0.7
                goal = ("{trajectory: {joint_names: [d2], points: [{positions: [%s], "
                        "time_from_start: {sec: 0, nanosec: 500000000}}]}, "
                        "goal_tolerance: [{name: d2, position: 0.02}], "
                        "goal_time_tolerance: {sec: 2, nanosec: 0}}" % d2)
                r = ros.ros2("action", "send_goal", ACTION, "control_msgs/action/FollowJointTrajectory", goal,
                             timeout=40)
                assert not r.timed_out and "Goal finished with status: SUCCEEDED" in r.stdout, \
                    f"run {i}: {r.describe()} [{ros.describe()}]"
            assert ctl.poll() is None, ctl.log()
