#!/usr/bin/env python3
"""A real rclpy ``ActionClient`` of ``control_msgs/action/FollowJointTrajectory`` against
``rpp_controller``'s ``~/follow_joint_trajectory`` (run with the Jazzy environment by
tests/ros2/test_action.py, never imported by pytest itself).

    action_probe.py CASE [CASE ...] [--action /rpp_controller/follow_joint_trajectory] [--timeout 30]

runs the scenarios in order and prints one JSON object each (the goal responses, feedback counts,
statuses, result codes and strings, the joint states around the events), exit 0 when it
ran (the test judges the numbers). Cases:

* ``success``: a 1 s move, goal tolerance 0.02 → SUCCEEDED, feedback messages, the final
  error, then a late and a repeated ``get_result`` and a late status subscriber;
* ``rejections``: every rejection rule (accepted false);
* ``path``: an impossible path tolerance → ABORTED / PATH_TOLERANCE_VIOLATED;
* ``goal_time``: an unreachable goal tolerance with goal_time_tolerance 0.2 s →
  ABORTED / GOAL_TOLERANCE_VIOLATED;
* ``preempt``: a second goal during the first → the first ABORTED / INVALID_GOAL at once;
* ``cancel``: cancel during the move → CANCELED, the arm holding; cancel codes;
* ``burst``: ten goals back to back, each awaited;
* ``deactivate``: deactivate during a goal → ABORTED / INVALID_GOAL with JTC's text, goals
  rejected while inactive, activate again;
* ``topic_during_goal``: a trajectory on the topic during a goal → the goal judged against it.
"""
from __future__ import annotations

import argparse
import json
import sys
import threading
import time

import rclpy
from action_msgs.msg import GoalStatus, GoalStatusArray
from action_msgs.srv import CancelGoal
from builtin_interfaces.msg import Duration
from control_msgs.action import FollowJointTrajectory
from control_msgs.msg import JointTolerance
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

JOINTS = ["theta1", "d2", "d3"]


def dur(s: float) -> Duration:
    return Duration(sec=int(s), nanosec=int(round((s - int(s)) * 1e9)))


def goal(points, path=None, goal_tol=None, goal_time=0.0, names=None):
    g = FollowJointTrajectory.Goal()
    g.trajectory.joint_names = list(JOINTS if names is None else names)
    for t, q, *v in points:
        p = JointTrajectoryPoint(positions=list(q), time_from_start=dur(t))
        if v:
            p.velocities = list(v[0])
        g.trajectory.points.append(p)
    g.path_tolerance = [JointTolerance(name=n, position=x) for n, x in (path or {}).items()]
    g.goal_tolerance = [JointTolerance(name=n, position=x) for n, x in (goal_tol or {}).items()]
    g.goal_time_tolerance = dur(goal_time)
    return g


class Probe:
    def __init__(self, action: str, timeout: float):
        rclpy.init()
        self.node = rclpy.create_node("rpp_action_probe")
        self.client = ActionClient(self.node, FollowJointTrajectory, action)
        self.cancel_client = self.node.create_client(CancelGoal, f"{action}/_action/cancel_goal")
        self.timeout = timeout
        self.action = action
        self.js = None
        self.node.create_subscription(JointState, "/joint_states", self._js, 10)
        # single-threaded: Jazzy's MultiThreadedExecutor under rmw_fastrtps_cpp busy-waits while a
        # worker holds a 1 kHz subscription's callback (ros2/rclpy#1223, fixed by rclpy#1547
        # after Jazzy's release): it took 21-28 of 1000 joint states/s and delayed service
        # responses by up to 1.7 s (the goal's own end overtook a cancel in CI)
        self.exec = SingleThreadedExecutor()
        self.exec.add_node(self.node)
        self.thread = threading.Thread(target=self.exec.spin, daemon=True)
        self.thread.start()

    def _js(self, m):
        self.js = list(m.position)

    def wait(self, fut, timeout=None):
        end = time.monotonic() + (timeout or self.timeout)
        while not fut.done() and time.monotonic() < end:
            time.sleep(0.01)
        return fut.result() if fut.done() else None

    def ready(self) -> bool:
        return self.client.wait_for_server(timeout_sec=self.timeout) and self.cancel_client.wait_for_service(self.timeout)

    def position(self):
        end = time.monotonic() + 5
        while self.js is None and time.monotonic() < end:
            time.sleep(0.01)
        return self.js

    def send(self, g, feedback=None):
        h = self.wait(self.client.send_goal_async(g, feedback_callback=feedback))
        return h

    def result(self, h, timeout=None):
        r = self.wait(h.get_result_async(), timeout)
        return None if r is None else {"status": r.status, "error_code": r.result.error_code,
                                       "error_string": r.result.error_string}

    def close(self):
        self.exec.shutdown()
        self.node.destroy_node()
        rclpy.shutdown()


def case_success(p: Probe) -> dict:
    q0 = p.position()
    target = [q0[0] + 0.2, 0.5, 0.9]
    fb = []
    # a 2 s move: ≥ 10 feedbacks at 20 Hz even when the feedback reader matches a second late
    # (the suite's first test, Fast DDS discovery under load: CI once saw 9 in a 1 s move)
    h = p.send(goal([(2.0, target)], goal_tol={j: 0.02 for j in JOINTS}, goal_time=2.0),
               feedback=lambda m: fb.append(m.feedback))
    out = {"accepted": bool(h and h.accepted), "q0": q0, "target": target}
    if not out["accepted"]:
        return out
    res = p.result(h)
    out["result"] = res
    # the arm holds the goal's last point after SUCCEEDED: read it once fresh states are in
    # (rclpy's executor may still be handing over samples from before the result)
    time.sleep(0.3)
    out["final"] = p.position()
    out["feedback_count"] = len(fb)
    if fb:
        f = fb[len(fb) // 2]
        out["feedback_sample"] = {"joint_names": list(f.joint_names), "desired": list(f.desired.positions),
                                  "actual": list(f.actual.positions), "error": list(f.error.positions),
                                  "t_desired": f.desired.time_from_start.sec + f.desired.time_from_start.nanosec * 1e-9,
                                  "stamp": f.header.stamp.sec + f.header.stamp.nanosec * 1e-9}
    # a late and a repeated get_result for the finished goal
    time.sleep(1.0)
    out["late_result"] = p.result(h, 5)
    out["repeated_result"] = p.result(h, 5)
    # a late subscriber of the status topic sees the last statuses (transient local)
    seen = []
    qos = QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                     durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
    p.node.create_subscription(GoalStatusArray, f"{p.action}/_action/status", lambda m: seen.append(m), qos)
    end = time.monotonic() + 5
    while not seen and time.monotonic() < end:
        time.sleep(0.02)
    time.sleep(0.5)         # a writer may hand a late joiner more than its last sample: the newest counts
    out["late_status_samples"] = len(seen)
    out["late_status"] = [[bytes(s.goal_info.goal_id.uuid).hex(), s.status] for s in (seen[-1].status_list if seen else [])]
    out["goal_id"] = bytes(h.goal_id.uuid).hex()
    return out


def case_rejections(p: Probe) -> dict:
    q0 = p.position()
    ok = [q0[0], 0.5, 0.9]
    old = goal([(0.5, ok)])
    old.trajectory.header.stamp.sec = 1  # 1970: the trajectory ended long ago
    cases = {
        "empty joint_names": goal([(1.0, ok)], names=[]),
        "unknown joint": goal([(1.0, [0.0])], names=["elbow"]),
        "repeated joint": goal([(1.0, [0.1, 0.2])], names=["d2", "d2"]),
        "no points": goal([]),
        "size mismatch": goal([(1.0, [0.1, 0.2])]),
        "not finite": goal([(1.0, [float("nan"), 0.5, 0.9])]),
        "outside limits": goal([(1.0, [0.0, 5.0, 0.9])]),
        "times not increasing": goal([(1.0, ok), (1.0, ok)]),
        "moving at the end": goal([(1.0, ok, [0.0, 0.1, 0.0])]),
        "already ended": old,
    }
    out = {}
    for name, g in cases.items():
        h = p.send(g)
        out[name] = None if h is None else bool(h.accepted)
    out["partial accepted"] = bool(p.send(goal([(0.3, [0.5])], names=["d2"])).accepted)
    out["final"] = p.position()
    return out


def case_path(p: Probe) -> dict:
    q0 = p.position()
    h = p.send(goal([(1.0, [q0[0], 0.2 if q0[1] > 0.5 else 0.9, q0[2]])], path={"d2": 1e-5}))
    res = p.result(h) if h and h.accepted else None
    time.sleep(0.5)
    a = p.position()
    time.sleep(0.5)
    b = p.position()
    return {"accepted": bool(h and h.accepted), "result": res, "hold_drift": max(abs(x - y) for x, y in zip(a, b))}


def case_goal_time(p: Probe) -> dict:
    # 0.6 m in 50 ms: the actuators' limits cannot follow, so 0.1 s after the last point the
    # arm is still outside the goal tolerance
    q0 = p.position()
    far = 0.2 if q0[1] > 0.5 else 0.8
    h = p.send(goal([(0.05, [q0[0], far, q0[2]])], goal_tol={"d2": 0.001}, goal_time=0.1))
    return {"accepted": bool(h and h.accepted), "result": p.result(h) if h and h.accepted else None}


def case_preempt(p: Probe) -> dict:
    q0 = p.position()
    h1 = p.send(goal([(3.0, [q0[0], 0.8, 0.8])]))
    time.sleep(0.5)
    t = time.monotonic()
    h2 = p.send(goal([(1.0, [q0[0], 0.4, 0.6])], goal_tol={j: 0.02 for j in JOINTS}, goal_time=2.0))
    r1 = p.result(h1, 5)
    dt = time.monotonic() - t
    r2 = p.result(h2)
    return {"accepted": [bool(h1 and h1.accepted), bool(h2 and h2.accepted)], "first": r1,
            "first_result_after_s": dt, "second": r2}


def case_cancel(p: Probe) -> dict:
    q0 = p.position()
    t0 = time.monotonic()
    h = p.send(goal([(2.0, [q0[0], 0.9 if q0[1] < 0.5 else 0.1, q0[2]])]))
    t_accepted = time.monotonic() - t0
    time.sleep(0.6)
    t1 = time.monotonic()
    c = p.wait(h.cancel_goal_async())
    t_cancel = time.monotonic() - t1
    res = p.result(h, 5)
    # hold where the cancel found it: braking from ~0.6 m/s and settling back takes the PD
    # loop a few tenths of a second (longer on a loaded CI host), so the drift is measured
    # once settled, over the next half second
    time.sleep(1.0)
    a = p.position()
    time.sleep(0.5)
    b = p.position()
    unknown = p.wait(p.cancel_client.call_async(CancelGoal.Request(goal_info=_info(b"\x07" * 16))))
    again = p.wait(p.cancel_client.call_async(CancelGoal.Request(goal_info=_info(bytes(h.goal_id.uuid)))))
    return {"cancel_code": c.return_code if c else None, "canceling": len(c.goals_canceling) if c else None,
            "result": res, "hold_drift": max(abs(x - y) for x, y in zip(a, b)),
            "unknown_code": unknown.return_code if unknown else None,
            "terminated_code": again.return_code if again else None,
            "accepted_after_s": round(t_accepted, 3), "cancel_answered_after_s": round(t_cancel, 3)}


def case_deactivate(p: Probe) -> dict:
    """Deactivate during a goal: ABORTED with JTC's text, goals rejected while inactive, then
    activate again."""
    from lifecycle_msgs.srv import ChangeState
    cs = p.node.create_client(ChangeState, "/rpp_controller/change_state")
    if not cs.wait_for_service(timeout_sec=10):
        return {"error": "no change_state"}

    def transition(tid: int):
        req = ChangeState.Request()
        req.transition.id = tid
        r = p.wait(cs.call_async(req))
        return bool(r and r.success)

    q0 = p.position()
    h = p.send(goal([(3.0, [q0[0], 0.8 if q0[1] < 0.5 else 0.2, q0[2]])]))
    time.sleep(0.5)
    out = {"accepted": bool(h and h.accepted), "deactivated": transition(4)}
    out["result"] = p.result(h, 5) if h and h.accepted else None
    g = p.send(goal([(0.5, [q0[0], 0.5, q0[2]])]))
    out["accepted_while_inactive"] = bool(g and g.accepted)
    out["reactivated"] = transition(3)
    time.sleep(0.3)
    return out


def case_topic_during_goal(p: Probe) -> dict:
    """A trajectory on the topic during a goal: the goal is judged against it."""
    from trajectory_msgs.msg import JointTrajectory
    pub = p.node.create_publisher(JointTrajectory, "/rpp_controller/joint_trajectory", 10)
    end = time.monotonic() + 10
    while pub.get_subscription_count() == 0 and time.monotonic() < end:
        time.sleep(0.05)
    time.sleep(0.3)
    q0 = p.position()
    h = p.send(goal([(2.0, [q0[0], 0.8, q0[2]])], goal_tol={j: 0.02 for j in JOINTS}, goal_time=3.0))
    time.sleep(0.3)
    pub.publish(JointTrajectory(joint_names=JOINTS, points=[
        JointTrajectoryPoint(positions=[q0[0], 0.3, q0[2]], time_from_start=dur(0.5))]))
    res = p.result(h) if h and h.accepted else None
    return {"accepted": bool(h and h.accepted), "result": res, "final": p.position()}


def case_burst(p: Probe) -> dict:
    """Ten goals back to back, each awaited."""
    q0 = p.position()
    results = []
    t0 = time.monotonic()
    for i in range(10):
        d2 = 0.3 if i % 2 else 0.7
        h = p.send(goal([(0.3, [q0[0], d2, q0[2]])], goal_tol={j: 0.02 for j in JOINTS}, goal_time=2.0))
        results.append(p.result(h) if h and h.accepted else None)
    return {"results": results, "seconds": time.monotonic() - t0}


def _info(uuid: bytes):
    from action_msgs.msg import GoalInfo
    i = GoalInfo()
    i.goal_id.uuid = list(uuid)
    return i


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("case", nargs="+", choices=["success", "rejections", "path", "goal_time", "preempt", "cancel", "burst",
                                             "deactivate", "topic_during_goal"])
    ap.add_argument("--action", default="/rpp_controller/follow_joint_trajectory")
    ap.add_argument("--timeout", type=float, default=30.0)
    a = ap.parse_args()
    p = Probe(a.action, a.timeout)
    try:
        if not p.ready():
            print(json.dumps({"ready": False}))
            return 0
        for case in a.case:
            out = globals()[f"case_{case}"](p)
            out["ready"] = True
            out["case"] = case
            print(json.dumps(out), flush=True)
        return 0
    finally:
        p.close()


if __name__ == "__main__":
    sys.exit(main())
