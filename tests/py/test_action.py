"""The FollowJointTrajectory action from the ROS-free Cyclone DDS peer
(``launch_scripts/rpp_bus/action.py``, what the user scripts fall back to without rclpy):
its requests carry the Cyclone request header, as rmw_cyclonedds_cpp's do, and rpp_controller
answers them in that mapping. (The rclpy side: tests/ros2/test_action.py.)"""
from __future__ import annotations

import pytest

pytest.importorskip("cyclonedds")

from node_util import Peer, assert_alive, ros_cmd  # noqa: E402

ACTION = "/rpp_controller/follow_joint_trajectory"


def _goal(d2: float, tol: float = 0.01):
    return {"trajectory": {"joint_names": ["d2"],
                           "points": [{"positions": [d2], "time_from_start": {"sec": 0, "nanosec": 600_000_000}}]},
            "goal_tolerance": [{"name": "d2", "position": tol}],
            "goal_time_tolerance": {"sec": 2, "nanosec": 0}}


def test_cyclone_peer_drives_the_action(spawn, rust_bin, local_bus):
    from rpp_bus.action import FollowJointTrajectoryClient
    ctrl = spawn(ros_cmd(rust_bin("rpp_controller")), name="rpp_controller")
    sim = spawn(ros_cmd(rust_bin("rpp_sim")), name="rpp_sim")
    bus = local_bus("action_peer")
    c = FollowJointTrajectoryClient(bus, ACTION)
    assert c.wait_for_server(15.0), "the action server's endpoints did not match"
    feedback = []
    h = c.send_goal(_goal(0.6), feedback=feedback.append)
    assert h is not None and h.accepted, h
    assert c.get_result(h, 20.0) == (4, 0, "Goal successfully reached!")
    assert len(feedback) >= 10, len(feedback)          # 20 Hz over the move and its settling
    f = feedback[len(feedback) // 2]
    assert list(f.joint_names) == ["theta1", "d2", "d3"]
    assert all(abs(e - (d - a)) < 1e-12 for e, d, a in zip(f.error.positions, f.desired.positions, f.actual.positions))
    # a late get_result for the ended goal is answered again
    assert c.get_result(h, 5.0) == (4, 0, "Goal successfully reached!")
    # rejected: outside the joint limits (the arm does not move)
    bad = c.send_goal(_goal(9.0))
    assert bad is not None and not bad.accepted
    # cancel: CANCELED with an empty result, then the goal is terminated
    h = c.send_goal({**_goal(0.1), "trajectory": {"joint_names": ["d2"], "points": [
        {"positions": [0.1], "time_from_start": {"sec": 3, "nanosec": 0}}]}})
    assert h.accepted
    bus.spin_for(0.5)
    assert c.cancel(h) == 0
    assert c.get_result(h, 5.0) == (5, 0, "")
    assert c.cancel(h) == 3                               # ERROR_GOAL_TERMINATED
    # /diagnostics counts them: 2 accepted, 1 rejected, 1 succeeded, 1 canceled
    peer = Peer(local_bus("diag_peer"))
    peer.listen_diagnostics()
    want = {"action_goals_accepted": "2", "action_goals_rejected": "1", "action_goals_succeeded": "1",
            "action_goals_aborted": "0", "action_goals_canceled": "1"}
    d = peer.wait_diag("/rpp_controller: control loop", lambda d: all(d.values.get(k) == v for k, v in want.items()), 5.0,
                       f"/diagnostics with {want}")
    assert "goal rejected" in d.values.get("last_rejection", ""), d.values
    assert_alive(ctrl, sim)


def test_send_setpoint_sends_a_goal_by_default(spawn, rust_bin, ros_env):
    """send_setpoint.py without --topic: a goal from the Cyclone peer; exit 0 only on
    SUCCEEDED (and settled), the result in its JSON, the feedback on stderr; a rejected goal
    exits 1 with the reason's pointer."""
    import json
    import subprocess
    import sys
    from rpp_testutil import LAUNCH_SCRIPTS
    ctrl = spawn(ros_cmd(rust_bin("rpp_controller")), name="rpp_controller")
    sim = spawn(ros_cmd(rust_bin("rpp_sim")), name="rpp_sim")
    send = [sys.executable, str(LAUNCH_SCRIPTS / "send_setpoint.py"), "--backend", "cyclonedds", "--timeout", "20"]
    r = subprocess.run(send + ["--joints", "theta1=0.6,d2=0.4,d3=0.8", "--duration", "1"], env=ros_env,
                       capture_output=True, text=True, timeout=60)
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert r.returncode == 0, (r.stdout, r.stderr)
    assert out["result"] == {"status": "SUCCEEDED", "error_code": 0, "error_string": "Goal successfully reached!"}, out
    assert out["settled"] and out["accepted"] and out["action"] == "/rpp_controller/follow_joint_trajectory", out
    assert "send_setpoint: feedback t=" in r.stderr and "send_setpoint: goal SUCCEEDED" in r.stderr, r.stderr
    r = subprocess.run(send + ["--joints", "d2=7.0"], env=ros_env, capture_output=True, text=True, timeout=60)
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert r.returncode == 1 and out["accepted"] is False and "rejected" in out["error"], (r.stdout, r.stderr)
    assert_alive(ctrl, sim)
