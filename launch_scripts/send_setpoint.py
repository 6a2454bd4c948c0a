#!/usr/bin/env python3
"""Send a setpoint to the rpp_controller and watch it settle.

By default the setpoint is a goal of the controller's ``rpp_controller/follow_joint_trajectory``
action (``control_msgs/action/FollowJointTrajectory``, goal tolerance = ``--tolerance``): the
feedback is printed compactly to stderr, the result is in the JSON (``"result"``) and the
exit status is 0 only when the goal SUCCEEDED. With ``--topic`` it is published as a
``trajectory_msgs/JointTrajectory`` on ``rpp_controller/joint_trajectory`` instead, once the
controller's own subscription has matched (the one in the participant that publishes
``rpp_controller/controller_state``; any subscriber after ``--match-timeout``). Either way
it watches ``joint_states`` (and ``rpp_controller/controller_state`` when published) until
every named joint has stayed within tolerance for ``--settle-time``, or ``--timeout``.
Prints one JSON line:

  {"settled": true, "final_error": {"theta1": 1e-5, ...}, "settling_time_s": 1.23,
   "iae": {"theta1": 0.04, ...}, "samples": 812, ...}

final_error is target - position of the last joint state seen (rad or m); iae is
integral |target - position| dt over the joint states received since the send, with
dt from header.stamp (plant time) when the states carry stamps, else from the arrival
times ("time_base" says which); settling_time_s is the time after the send at which the
error entered the tolerance band for the last time.

Exit status: 0 settled (a goal: SUCCEEDED and settled), 1 not (or no controller/joint
states, or the goal was rejected or aborted), 2 bad arguments.

Examples:
  send_setpoint.py --joints theta1=10deg,d2=0.5,d3=1.0                 # a step (the paper's case)
  send_setpoint.py --ns /arm --joints theta1=0.3,d2=0.4,d3=0.9 --duration 2
  send_setpoint.py --joints theta1=30deg,d2=0.5,d3=1.0 --duration 3 \\
      --via "theta1=0,d2=0.3,d3=0.8@1.0" --via "theta1=15deg,d2=0.4,d3=0.9@2.0"
  send_setpoint.py --file excitation.yaml       # a JointTrajectory file (rpp_tune excite writes one)

The rclpy backend is used when rclpy is importable (a sourced ROS 2), else cyclonedds
(pip install -r requirements.txt); ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE are
honoured.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

TRAJ_TOPIC = "rpp_controller/joint_trajectory"
STATE_TOPIC = "joint_states"
CSTATE_TOPIC = "rpp_controller/controller_state"
DEFAULT_TOL = 0.002
POST_MATCH_DELAY_S = 0.25
# --no-watch: how long to wait for the subscribers' acknowledgment at most (s)
ACK_TIMEOUT_S = 10.0

_NUM_RE = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(deg|rad|mm|m)?\s*$")
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class ArgError(ValueError):
    pass


def parse_value(text: str, what: str) -> float:
    m = _NUM_RE.match(text)
    if not m:
        raise ArgError(f"{what}: {text!r} is not a number (optionally with a deg, rad, m or mm suffix)")
    v = float(m.group(1))
    unit = m.group(2)
    if unit == "deg":
        v = math.radians(v)
    elif unit == "mm":
        v = v / 1000.0
    if not math.isfinite(v):
        raise ArgError(f"{what}: {text!r} is not finite")
    return v


def parse_joint_list(text: str, what: str) -> dict:
    """'theta1=10deg,d2=0.5' -> {'theta1': 0.1745, 'd2': 0.5} (order kept)."""
    out: dict = {}
    items = [s for s in text.split(",")]
    if not text.strip() or any(not s.strip() for s in items):
        raise ArgError(f"{what}: expected NAME=VALUE[,NAME=VALUE...], got {text!r}")
    for item in items:
        if "=" not in item:
            raise ArgError(f"{what}: {item.strip()!r} is not NAME=VALUE")
        name, val = (s.strip() for s in item.split("=", 1))
        if not _NAME_RE.match(name):
            raise ArgError(f"{what}: invalid joint name {name!r}")
        if name in out:
            raise ArgError(f"{what}: joint {name!r} given twice")
        out[name] = parse_value(val, f"{what} {name}")
    return out


def parse_via(text: str, joints: dict) -> tuple:
    if "@" not in text:
        raise ArgError(f"argument --via: {text!r} needs '@TIME' (e.g. 'theta1=0,d2=0.3,d3=0.8@1.0')")
    body, t = text.rsplit("@", 1)
    try:
        tt = float(t.strip().rstrip("s"))
    except ValueError:
        raise ArgError(f"argument --via: time {t.strip()!r} is not a number") from None
    if not math.isfinite(tt) or tt <= 0:
        raise ArgError(f"argument --via: time {t.strip()!r} must be > 0 s")
    pos = parse_joint_list(body, "argument --via")
    if set(pos) != set(joints):
        raise ArgError(f"argument --via: {text!r} must name exactly the joints of --joints "
                       f"({', '.join(joints)})")
    return tt, pos


def parse_tolerance(text: str, joints: dict) -> dict:
    default = DEFAULT_TOL
    per: dict = {}
    if text is not None:
        for item in text.split(","):
            item = item.strip()
            if not item:
                raise ArgError(f"argument --tolerance: empty item in {text!r}")
            if "=" in item:
                name, val = (s.strip() for s in item.split("=", 1))
                if name not in joints:
                    raise ArgError(f"argument --tolerance: joint {name!r} is not in --joints")
                per[name] = parse_value(val, f"argument --tolerance {name}")
                if per[name] <= 0:
                    raise ArgError(f"argument --tolerance: {item!r} must be > 0")
            else:
                default = parse_value(item, "argument --tolerance")
                if default <= 0:
                    raise ArgError(f"argument --tolerance: {item!r} must be > 0")
    return {j: per.get(j, default) for j in joints}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="send_setpoint.py", description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--file", default=None, metavar="FILE",
                   help="send this trajectory_msgs/JointTrajectory (YAML, as `ros2 topic echo` prints it or "
                        "`rpp_tune excite` writes it: joint_names, points with positions and optional "
                        "velocities/accelerations, time_from_start); the target is its last point. "
                        "--timeout defaults to its duration + 15 s")
    p.add_argument("--joints", default=None, metavar="NAME=VALUE,...",
                   help="final setpoint by joint name, e.g. theta1=10deg,d2=0.5,d3=1.0 "
                        "(rad or m; suffix deg/mm converts). Unknown names are sent as given: "
                        "the controller validates")
    p.add_argument("--duration", type=float, default=0.0, metavar="S",
                   help="time_from_start of the final point: 0 = a step (default), > 0 = a smooth move")
    p.add_argument("--via", action="append", default=[], metavar="NAME=VALUE,...@T",
                   help="an intermediate point reached T s after the start (repeatable, increasing T, "
                        "all < --duration)")
    p.add_argument("--ns", default="/", help="namespace of the nodes (default /)")
    p.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="give up after this many seconds (default 15, with --file its duration + 15)")
    p.add_argument("--tolerance", default=None, metavar="TOL[,NAME=TOL...]",
                   help=f"settle band |target - position|, one value for all joints and/or per joint "
                        f"(default {DEFAULT_TOL} rad / {DEFAULT_TOL} m each)")
    p.add_argument("--settle-time", type=float, default=0.3, metavar="S",
                   help="the error must stay within tolerance this long (default 0.3)")
    p.add_argument("--match-timeout", type=float, default=None, metavar="S",
                   help="how long to wait for the controller's subscription (default min(5, timeout))")
    p.add_argument("--topic", action="store_true",
                   help="publish on rpp_controller/joint_trajectory instead of sending an action goal")
    p.add_argument("--no-watch", action="store_true",
                   help="publish, wait until the controller's subscription acknowledged the setpoint "
                        "(at most min(timeout, 10) s; exit 1 if it did not), and exit without watching "
                        "joint_states")
    p.add_argument("--backend", choices=("auto", "rclpy", "cyclonedds"), default=None,
                   help="bus backend (default auto: rclpy if importable, else cyclonedds; or $RPP_BUS_BACKEND)")
    p.add_argument("--domain-id", type=int, default=None, help="DDS domain (default $ROS_DOMAIN_ID or 0)")
    return p


def parse_args(argv=None):
    parser = build_parser()
    a = parser.parse_args(argv)
    try:
        a.file_fields = None
        if (a.file is None) == (a.joints is None):
            raise ArgError("give exactly one of --joints and --file")
        if a.file is not None:
            if a.via or a.duration:
                raise ArgError("argument --file: --via and --duration come from the file")
            a.file_fields, a.target, a.duration = read_trajectory_file(a.file)
        else:
            a.target = parse_joint_list(a.joints, "argument --joints")
        if a.timeout is None:
            a.timeout = 15.0 + (a.duration if a.file is not None else 0.0)
        if not math.isfinite(a.duration) or a.duration < 0:
            raise ArgError(f"argument --duration: must be >= 0 s, got {a.duration}")
        vias = [parse_via(v, a.target) for v in a.via]
        times = [t for t, _ in vias]
        if any(t2 <= t1 for t1, t2 in zip(times, times[1:])):
            raise ArgError("argument --via: times must be strictly increasing")
        if vias and a.duration <= times[-1]:
            raise ArgError(f"argument --duration: must be greater than the last --via time ({times[-1]} s)")
        a.vias = vias
        a.tol = parse_tolerance(a.tolerance, a.target)
        if not math.isfinite(a.timeout) or a.timeout <= 0:
            raise ArgError(f"argument --timeout: must be > 0 s, got {a.timeout}")
        if not math.isfinite(a.settle_time) or a.settle_time < 0:
            raise ArgError(f"argument --settle-time: must be >= 0 s, got {a.settle_time}")
        if a.match_timeout is None:
            a.match_timeout = min(5.0, a.timeout)
        if not math.isfinite(a.match_timeout) or a.match_timeout <= 0:
            raise ArgError(f"argument --match-timeout: must be > 0 s, got {a.match_timeout}")
        if a.no_watch and not a.topic:
            raise ArgError("argument --no-watch: only with --topic (a goal is followed to its result)")
        if a.domain_id is not None and not 0 <= a.domain_id <= 232:
            raise ArgError(f"argument --domain-id: must be 0..232, got {a.domain_id}")
        from rpp_bus import normalize_namespace, BusError
        try:
            a.ns = normalize_namespace(a.ns)
        except BusError as e:
            raise ArgError(f"argument --ns: {e}") from None
    except ArgError as e:
        parser.error(str(e))      # exit status 2, message names the argument
    return a


def read_trajectory_file(path: str):
    """(fields, target, duration) of a JointTrajectory YAML file; ArgError naming what is wrong."""
    import yaml
    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as e:
        raise ArgError(f"argument --file: cannot read {path}: {e}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("joint_names"), list) or not isinstance(doc.get("points"), list):
        raise ArgError(f"argument --file: {path} is not a JointTrajectory (needs joint_names and points)")
    names = [str(n) for n in doc["joint_names"]]
    if not names or not doc["points"]:
        raise ArgError(f"argument --file: {path} has no joint_names or no points")
    points = []
    for k, p in enumerate(doc["points"]):
        try:
            pt = {"positions": [float(v) for v in p["positions"]]}
            for key in ("velocities", "accelerations"):
                if p.get(key):
                    pt[key] = [float(v) for v in p[key]]
            tfs = p.get("time_from_start", {})
            pt["time_from_start"] = {"sec": int(tfs.get("sec", 0)), "nanosec": int(tfs.get("nanosec", 0))}
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise ArgError(f"argument --file: {path} point {k}: {e!r}") from None
        if len(pt["positions"]) != len(names):
            raise ArgError(f"argument --file: {path} point {k} has {len(pt['positions'])} positions "
                           f"for {len(names)} joint_names")
        points.append(pt)
    last = points[-1]
    duration = last["time_from_start"]["sec"] + last["time_from_start"]["nanosec"] * 1e-9
    fields = {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}, "joint_names": names, "points": points}
    return fields, dict(zip(names, last["positions"])), duration


def trajectory_fields(a) -> dict:
    if a.file_fields is not None:
        return a.file_fields
    from rpp_bus import float_to_time
    names = list(a.target)
    points = [{"positions": [pos[j] for j in names], "time_from_start": float_to_time(t)}
              for t, pos in a.vias]
    points.append({"positions": [a.target[j] for j in names], "time_from_start": float_to_time(a.duration)})
    return {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
            "joint_names": names, "points": points}


class Watch:
    """Error bookkeeping over joint_states samples received after the send."""

    def __init__(self, target: dict, tol: dict, settle_time: float, final_time: float):
        self.target, self.tol, self.settle_time, self.final_time = target, tol, settle_time, final_time
        self.t0_stamp = None          # plant time at the send (stamp mode)
        self.mode = None              # "stamp" | "wall"
        self.samples = 0
        self.prev_t = None
        self.prev_abs: dict = {}
        self.iae = {j: 0.0 for j in target}
        self.final_error: dict = {j: None for j in target}
        self.in_band_since = None
        self.settled_at = None
        self.last_t = None
        self.seen_joints: set = set()

    def pre_send(self, stamp: float):
        self.t0_stamp = stamp if stamp > 0 else None

    def add(self, stamp: float, wall_rel: float, names, positions) -> None:
        idx = {n: i for i, n in enumerate(names)}
        err = {}
        for j in self.target:
            i = idx.get(j)
            if i is not None and i < len(positions):
                err[j] = self.target[j] - float(positions[i])
        if not err:
            return
        self.seen_joints.update(err)
        if self.mode is None:
            if stamp > 0:
                self.mode = "stamp"
                if self.t0_stamp is None or self.t0_stamp > stamp:
                    self.t0_stamp = stamp - wall_rel
            else:
                self.mode = "wall"
        t = (stamp - self.t0_stamp) if self.mode == "stamp" else wall_rel
        t = max(t, self.prev_t if self.prev_t is not None else 0.0, 0.0)
        dt = t - (self.prev_t if self.prev_t is not None else 0.0)
        for j, e in err.items():
            a = abs(e)
            prev = self.prev_abs.get(j)
            self.iae[j] += (0.5 * (prev + a) if prev is not None else a) * dt
            self.prev_abs[j] = a
            self.final_error[j] = e
        self.samples += 1
        self.prev_t = self.last_t = t
        all_in = (len(err) == len(self.target) and
                  all(abs(self.final_error[j]) <= self.tol[j] for j in self.target))
        if all_in:
            if self.in_band_since is None:
                self.in_band_since = t
            if (self.settled_at is None and t - self.in_band_since >= self.settle_time
                    and t >= self.final_time):
                self.settled_at = t
        else:
            self.in_band_since = None

    @property
    def settled(self) -> bool:
        return self.settled_at is not None


ACTION = "rpp_controller/follow_joint_trajectory"
STATUS_TEXT = {0: "UNKNOWN", 1: "ACCEPTED", 2: "EXECUTING", 3: "CANCELING", 4: "SUCCEEDED", 5: "CANCELED",
               6: "ABORTED"}


def send_goal(a, bus, state_q, watch, result):
    """Send the setpoint as a FollowJointTrajectory goal (goal tolerance = the settle band,
    no goal time limit: --timeout bounds the wait) once the action server is ready; print the
    feedback compactly (at most twice a second). Returns (client, handle or None, send time)."""
    from rpp_bus import time_to_float
    from rpp_bus.action import FollowJointTrajectoryClient
    client = FollowJointTrajectoryClient(bus, ACTION)
    result.update(action=bus.resolve(ACTION), backend=bus.backend, target=a.target, tolerance=a.tol)
    if not client.wait_for_server(a.match_timeout):
        result["error"] = (f"the action server {bus.resolve(ACTION)} did not answer within {a.match_timeout} s "
                           f"(is rpp_controller running and active, same ROS_DOMAIN_ID/namespace?)")
        return client, None, None
    bus.spin_for(0.1)
    if state_q:
        watch.pre_send(time_to_float(state_q[-1].header.stamp))
    state_q.clear()
    last = [0.0]

    def on_feedback(f):
        now = time.monotonic()
        if now - last[0] >= 0.5:
            last[0] = now
            err = ", ".join(f"{n}={e:+.4f}" for n, e in zip(f.joint_names, f.error.positions))
            t = f.desired.time_from_start.sec + f.desired.time_from_start.nanosec * 1e-9
            print(f"send_setpoint: feedback t={t:.2f} s error {err}", file=sys.stderr, flush=True)

    fields = {"trajectory": trajectory_fields(a),
              "goal_tolerance": [{"name": j, "position": float(a.tol[j])} for j in a.target]}
    t_send = time.monotonic()
    handle = client.send_goal(fields, feedback=on_feedback, timeout=min(10.0, a.timeout))
    result["sent"] = handle is not None
    if handle is None:
        result["error"] = "no answer to the goal request"
        return client, None, t_send
    result["accepted"] = handle.accepted
    if not handle.accepted:
        result["error"] = "the goal was rejected (the controller's log and /diagnostics last_rejection say why)"
        return client, None, t_send
    client.request_result(handle)
    return client, handle, t_send


def main(argv=None) -> int:
    a = parse_args(argv)
    from rpp_bus import Bus, time_to_float

    result = {"settled": False, "final_error": {j: None for j in a.target}, "settling_time_s": None,
              "iae": {j: 0.0 for j in a.target}, "samples": 0}
    try:
        bus = Bus(f"send_setpoint_{os.getpid()}", namespace=a.ns, domain_id=a.domain_id, backend=a.backend)
    except Exception as e:       # BusError, or a DDS error creating the participant
        result["error"] = str(e)
        print(json.dumps(result), flush=True)
        return 1
    note = f" ({bus.fallback_reason})" if bus.fallback_reason else ""
    print(f"send_setpoint: backend {bus.describe()}{note}", file=sys.stderr, flush=True)
    final_time = a.duration
    watch = Watch(a.target, a.tol, a.settle_time, final_time)
    state_q: list = []
    cstate: dict = {"n": 0, "error": None}
    t_send = None

    def on_cstate(m):
        cstate["n"] += 1
        names = list(m.joint_names)
        errs = list(m.error.positions)
        cstate["error"] = {n: float(errs[i]) for i, n in enumerate(names) if i < len(errs) and n in a.target}

    try:
        states = bus.subscription(STATE_TOPIC, "sensor_msgs/msg/JointState", state_q, reliable=False, depth=100)
        cstates = bus.subscription(CSTATE_TOPIC, "control_msgs/msg/JointTrajectoryControllerState",
                                   on_cstate, reliable=False, depth=10)
        if a.topic:
            pub = bus.publisher(TRAJ_TOPIC, "trajectory_msgs/msg/JointTrajectory", reliable=True, depth=10)
            msg = bus.make("trajectory_msgs/msg/JointTrajectory", **trajectory_fields(a))
            result.update(topic=pub.topic, backend=bus.backend, target=a.target, tolerance=a.tol)

            t_start = time.monotonic()
            if not bus.wait_for_matched(pub, a.match_timeout):
                result["error"] = f"no subscriber matched {pub.topic} within {a.match_timeout} s (is rpp_controller running, same ROS_DOMAIN_ID/namespace?)"
                print(json.dumps(result), flush=True)
                return 1
            # the first reader matched may be another's (a recorder's): a volatile sample sent
            # before the controller's own reader matched never reaches it. The controller is the
            # participant that publishes controller_state; wait for its reader. (Without one, e.g.
            # another node on the topic, send to what matched once --match-timeout is over.)
            left = max(0.0, a.match_timeout - (time.monotonic() - t_start))
            result["controller_matched"] = bus.wait_for_same_participant(pub, cstates, left)
            if not result["controller_matched"]:
                print(f"send_setpoint: warning: no subscriber of {pub.topic} belongs to the node publishing "
                      f"{cstates.topic} within {a.match_timeout} s; sending to the "
                      f"{pub.matched_count()} subscriber(s) matched", file=sys.stderr, flush=True)
            if not a.no_watch:
                bus.wait_for_matched(states, max(0.0, a.match_timeout - (time.monotonic() - t_start)))
            # our side sees the match first; give the controller's reader a moment to match our
            # writer too, so a volatile sample cannot fall between the two discoveries
            bus.spin_for(POST_MATCH_DELAY_S)
            if state_q:
                watch.pre_send(time_to_float(state_q[-1].header.stamp))
            state_q.clear()

            t_send = time.monotonic()
            pub.publish(msg)
            result["sent"] = True
            if a.no_watch:
                # the writer must live until the controller has the sample: one lost on the wire
                # (a lossy link) is repaired only while it exists
                ack_s = min(a.timeout, ACK_TIMEOUT_S)
                result["acknowledged"] = pub.wait_for_acked(ack_s)
                if not result["acknowledged"]:
                    result["error"] = f"the setpoint was not acknowledged by {pub.topic}'s subscriber within {ack_s} s"
                print(json.dumps(result), flush=True)
                return 0 if result["acknowledged"] else 1
        else:
            client, handle, t_send = send_goal(a, bus, state_q, watch, result)
            if handle is None:
                print(json.dumps(result), flush=True)
                return 1
        deadline = t_send + a.timeout
        goal_done = False
        while time.monotonic() < deadline and not (watch.settled and (a.topic or goal_done)):
            bus.spin_once(min(0.02, max(0.0, deadline - time.monotonic())))
            now_rel = time.monotonic() - t_send
            for m in state_q:
                watch.add(time_to_float(m.header.stamp), now_rel, list(m.name), list(m.position))
            state_q.clear()
            if not a.topic and not goal_done:
                r = client.poll_result(handle)
                if r is not None:
                    goal_done = True
                    result["result"] = {"status": STATUS_TEXT.get(r[0], str(r[0])), "error_code": r[1],
                                        "error_string": r[2]}
                    print(f"send_setpoint: goal {STATUS_TEXT.get(r[0], r[0])}: {r[2] or '(no text)'}",
                          file=sys.stderr, flush=True)
                    if r[0] != 4:
                        break

    finally:
        bus.close()

    result["settled"] = watch.settled
    result["final_error"] = watch.final_error
    result["settling_time_s"] = watch.in_band_since if watch.settled else None
    result["iae"] = watch.iae
    result["samples"] = watch.samples
    result["time_base"] = watch.mode or "none"
    result["elapsed_wall_s"] = round(time.monotonic() - t_send, 3) if t_send else None
    if cstate["n"]:
        result["controller_error"] = cstate["error"]
        result["controller_state_samples"] = cstate["n"]
    missing = [j for j in a.target if j not in watch.seen_joints]
    if missing:
        result["missing_joints"] = missing
        if watch.samples == 0:
            result["error"] = (f"no joint_states with joints {', '.join(missing)} on "
                               f"{bus.resolve(STATE_TOPIC)} within {a.timeout} s")
    print(json.dumps(result), flush=True)
    if not a.topic:
        return 0 if watch.settled and result.get("result", {}).get("status") == "SUCCEEDED" else 1
    return 0 if watch.settled else 1


if __name__ == "__main__":
    sys.exit(main())
