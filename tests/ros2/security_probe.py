#!/usr/bin/env python3
"""An rclpy participant for tests/ros2/test_security.py: run with the Jazzy environment and,
for a secured run, ``ROS_SECURITY_*`` and ``ROS_SECURITY_ENCLAVE_OVERRIDE`` (never imported
by pytest itself). Prints one JSON object, exit 0 when it ran (the test judges it).

    security_probe.py observe  [--seconds 3]
        wait (--timeout) until /joint_states and /rpp_controller/controller_state both arrive,
        count them for --seconds more, report the last position
    security_probe.py operate  --target THETA1 D2 D3 [--goal THETA1 D2 D3] [--timeout 30]
        publish the target on /rpp_controller/joint_trajectory (after the subscription has
        matched) and wait until /joint_states is there; then, with --goal, send it as a
        FollowJointTrajectory goal and wait for the result
    security_probe.py attack   --target THETA1 D2 D3 [--seconds 3]
        what someone not allowed would try: publish the target on the trajectory topic, send
        it as a goal, set the controller's ``mode`` to ``pd``; reports what each attempt got
        (an exception when creating the endpoint, matched peers, accepted, a response)

``--repeat N``: the same N times, each time with a fresh participant in a fresh process (this
script again, ``--one``: a new GUID, new handshakes with every node); prints
``{"mode": …, "runs": [one object per time]}``. ``--attempts K`` (observe, operate): a time
that did not succeed (``succeeded``) is tried again with another fresh participant, up to K
participants; its object is the last one's, with ``"tries"`` and the failed ones' objects in
``"failed"``. A participant whose process ended without a result (a crash) gives
``{"node": "crashed: <how it ended>", "stderr": <its tail>}`` (with Python's faulthandler on).

Why a process each: Cyclone DDS with DDS Security in one process that initialises and shuts
down rclpy again and again grew to 10 GB over a few times, and crashed (SIGSEGV inside
``libddsc``, 2 of ~400 participants, 2026-12-24) — a fault of that pattern, not of the peers.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import rclpy
from builtin_interfaces.msg import Duration
from control_msgs.action import FollowJointTrajectory
from control_msgs.msg import JointTrajectoryControllerState
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

JOINTS = ["theta1", "d2", "d3"]
TOPIC = "/rpp_controller/joint_trajectory"
ACTION = "/rpp_controller/follow_joint_trajectory"


def trajectory(q, t: float = 1.0) -> JointTrajectory:
    m = JointTrajectory(joint_names=JOINTS)
    m.points = [JointTrajectoryPoint(positions=[float(x) for x in q],
                                     time_from_start=Duration(sec=int(t), nanosec=int((t % 1) * 1e9)))]
    return m


class Probe:
    def __init__(self):
        rclpy.init()
        # no parameter services of its own: /observer may not answer them (as ros2cli's nodes)
        self.node = rclpy.create_node("rpp_security_probe", start_parameter_services=False)
        self.js, self.n_js, self.n_cs = None, 0, 0
        self.node.create_subscription(JointState, "/joint_states", self._js, 10)
        self.node.create_subscription(JointTrajectoryControllerState, "/rpp_controller/controller_state",
                                      self._cs, 10)
        # single-threaded: Jazzy's MultiThreadedExecutor under rmw_fastrtps_cpp busy-waits while a
        # worker holds a 1 kHz subscription's callback (ros2/rclpy#1223, fixed by rclpy#1547
        # after Jazzy's release): it took 21-28 of 1000 joint states/s and delayed service
        # responses by up to 1.7 s (the goal's own end overtook a cancel in CI)
        self.exec = SingleThreadedExecutor()
        self.exec.add_node(self.node)
        threading.Thread(target=self.exec.spin, daemon=True).start()

    def _js(self, m):
        self.js, self.n_js = list(m.position), self.n_js + 1

    def _cs(self, _m):
        self.n_cs += 1

    @staticmethod
    def until(pred, timeout: float, poll: float = 0.02) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if pred():
                return True
            time.sleep(poll)
        return bool(pred())

    def wait(self, fut, timeout: float):
        self.until(fut.done, timeout)
        return fut.result() if fut.done() else None


def observe(p: Probe, a) -> dict:
    t0 = time.monotonic()
    first = p.until(lambda: p.n_js > 0 and p.n_cs > 0, a.timeout)   # both nodes authenticated
    t_first = time.monotonic() - t0
    time.sleep(a.seconds)
    return {"joint_states": p.n_js, "controller_state": p.n_cs, "position": p.js,
            "first_state_after_s": round(t_first, 3) if first else None}


def operate(p: Probe, a) -> dict:
    out = {"first_state": p.until(lambda: p.js is not None, a.timeout)}
    pub = p.node.create_publisher(JointTrajectory, TOPIC, 10)
    out["topic_matched"] = p.until(lambda: pub.get_subscription_count() > 0, a.timeout)
    # matched is not yet delivered under DDS Security: the writer may still wait for the
    # reader's keys (Fast DDS drops a volatile sample sent before them), so the target is
    # sent again each second until the arm has started towards it (the same trajectory
    # again only restarts the move from where the arm is)
    q0 = list(p.js or [])
    near = lambda q: p.js is not None and all(abs(x - y) < q for x, y in zip(p.js, q_target))  # noqa: E731
    moved = lambda: p.js is not None and q0 and max(abs(x - y) for x, y in zip(p.js, q0)) > 1e-3  # noqa: E731
    q_target = a.target
    t0, sends = time.monotonic(), 0
    while time.monotonic() - t0 < a.timeout and not moved():
        pub.publish(trajectory(a.target))
        sends += 1
        p.until(moved, 1.0)
    out["topic_sends"], out["moving_after_s"] = sends, round(time.monotonic() - t0, 3)
    out["topic_reached"] = p.until(lambda: near(0.01), a.timeout)
    out["after_topic"] = p.js
    if a.goal:
        out["goal"] = a.goal
        client = ActionClient(p.node, FollowJointTrajectory, ACTION)
        out["server"] = client.wait_for_server(timeout_sec=a.timeout)
        g = FollowJointTrajectory.Goal(trajectory=trajectory(a.goal))
        h = p.wait(client.send_goal_async(g), a.timeout) if out["server"] else None
        out["goal_accepted"] = bool(h and h.accepted)
        t_goal = time.monotonic()
        r = p.wait(h.get_result_async(), a.timeout) if h and h.accepted else None
        out["goal_status"] = r.status if r else None
        out["result_after_s"] = round(time.monotonic() - t_goal, 3)
        q_target = a.goal
        out["goal_reached"] = p.until(lambda: near(0.02), 5.0)
        out["after_goal"] = p.js
    return out


def attack(p: Probe, a) -> dict:
    out = {}
    try:
        pub = p.node.create_publisher(JointTrajectory, TOPIC, 10)
        out["topic_matched"] = p.until(lambda: pub.get_subscription_count() > 0, a.seconds)
        end = time.monotonic() + a.seconds
        while time.monotonic() < end:
            pub.publish(trajectory(a.target, 0.2))
            time.sleep(0.1)
        out["topic"] = "published"
    except Exception as e:  # noqa: BLE001 (the refusal is the finding)
        out["topic"] = f"refused: {type(e).__name__}: {e}"
    try:
        client = ActionClient(p.node, FollowJointTrajectory, ACTION)
        out["server"] = client.wait_for_server(timeout_sec=a.seconds)
        if out["server"]:
            h = p.wait(client.send_goal_async(FollowJointTrajectory.Goal(trajectory=trajectory(a.target))), a.seconds)
            out["goal_accepted"] = bool(h and h.accepted)
        out["goal"] = "tried"
    except Exception as e:  # noqa: BLE001
        out["goal"] = f"refused: {type(e).__name__}: {e}"
    try:
        cli = p.node.create_client(SetParameters, "/rpp_controller/set_parameters")
        out["param_service"] = cli.wait_for_service(timeout_sec=a.seconds)
        if out["param_service"]:
            req = SetParameters.Request(parameters=[Parameter(name="mode", value=ParameterValue(
                type=ParameterType.PARAMETER_STRING, string_value="pd"))])
            out["param_response"] = p.wait(cli.call_async(req), a.seconds) is not None
        out["param"] = "tried"
    except Exception as e:  # noqa: BLE001
        out["param"] = f"refused: {type(e).__name__}: {e}"
    time.sleep(0.5)
    out["position"] = p.js
    return out


def run_once(a) -> dict:
    """One participant: created (tried three times), the mode run, torn down."""
    # a secured Cyclone participant now and then fails to be created ("error creating node:
    # error not set", seen in one CI run for two tests in a row): tried three times; a refusal
    # by the permissions is the same every time and is reported after the last
    for attempt in range(3):
        try:
            p = Probe()
            break
        except Exception as e:  # noqa: BLE001 (a node the permissions do not allow)
            err = f"refused: {type(e).__name__}: {e}"
            try:
                rclpy.shutdown()
            except Exception:  # noqa: BLE001
                pass
            time.sleep(1.0)
    else:
        return {"mode": a.mode, "node": err, "attempts": 3}
    try:
        out = {"observe": observe, "operate": operate, "attack": attack}[a.mode](p, a)
        return {"mode": a.mode, "node": "created", "attempts": attempt + 1, **out}
    finally:
        p.exec.shutdown(timeout_sec=1)
        try:
            p.node.destroy_node()
            rclpy.shutdown()
        except Exception:  # noqa: BLE001 - the next repetition starts anyway
            pass


def succeeded(mode: str, out: dict) -> bool:
    """What a must-work time has to show (attack: nothing to retry)."""
    if mode == "observe":
        return out.get("joint_states", 0) > 0 and out.get("controller_state", 0) > 0
    if mode == "operate":
        return bool(out.get("topic_matched") and out.get("topic_reached")
                    and (out.get("goal") is None or (out.get("goal_accepted") and out.get("goal_status") == 4
                                                      and out.get("goal_reached"))))
    return True


def run_child(a) -> dict:
    """One participant in a fresh process (``--one``), its result; its log passed through to
    stderr. Bounded: it is killed after what its mode can wait, plus a minute."""
    with tempfile.TemporaryDirectory(prefix="rpp_probe_") as d:
        res = Path(d) / "one.json"
        cmd = [sys.executable, "-X", "faulthandler", str(Path(__file__).resolve()), *sys.argv[1:],
               "--one", "--result", str(res)]
        limit = 8 * a.timeout + 8 * a.seconds + 60
        try:
            p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, timeout=limit)
            ended, err = (f"exit {p.returncode}" if p.returncode >= 0 else f"signal {-p.returncode}"), p.stderr
        except subprocess.TimeoutExpired as e:
            ended = f"timed out after {limit:.0f} s"
            err = e.stderr.decode(errors="replace") if isinstance(e.stderr, bytes) else (e.stderr or "")
        sys.stderr.write(err)
        if res.exists():
            return json.loads(res.read_text())
        return {"mode": a.mode, "node": f"crashed: {ended}", "stderr": err[-3000:]}


def run_tries(a) -> dict:
    """One time: up to --attempts fresh participants (a process each) until one succeeds."""
    failed = []
    t0 = time.monotonic()
    for k in range(max(1, a.attempts)):
        out = run_child(a)
        out["seconds"] = round(time.monotonic() - t0, 2)
        if succeeded(a.mode, out) or k + 1 == max(1, a.attempts):
            break
        failed.append(out)
    return {**out, "tries": k + 1, "failed": failed}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=["observe", "operate", "attack"])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--timeout", type=float, default=30.0)
    ap.add_argument("--target", type=float, nargs=3)
    ap.add_argument("--goal", type=float, nargs=3)
    ap.add_argument("--repeat", type=int, default=1, help="fresh participants, one after another")
    ap.add_argument("--attempts", type=int, default=1, help="participants per time until it succeeds")
    ap.add_argument("--result", type=Path, help="also write the result (JSON) here: the DDS libraries "
                    "log to the same stdout, and a line of theirs can share the result's line")
    ap.add_argument("--one", action="store_true", help="(internal) one participant, whatever --repeat says")
    a = ap.parse_args()
    if a.one or (a.repeat == 1 and a.attempts == 1):
        _emit(run_once(a), a.result)
        return 0
    runs = []
    for _ in range(a.repeat):
        runs.append(run_tries(a))
        # each run as it ends (stderr), so a test that times out still shows how far it got
        print(json.dumps(runs[-1]), file=sys.stderr, flush=True)
    _emit({"mode": a.mode, "runs": runs}, a.result)
    return 0


def _emit(result: dict, path: Path | None) -> None:
    """The result on stdout, and whole in ``path`` (written beside and renamed) when given."""
    text = json.dumps(result)
    print(text, flush=True)
    if path is not None:
        tmp = path.with_name(path.name + ".part")
        tmp.write_text(text)
        tmp.replace(path)


if __name__ == "__main__":
    raise SystemExit(main())
