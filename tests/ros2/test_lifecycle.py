"""8. Managed nodes: the ROS 2 lifecycle of rpp_controller and rpp_sim, under
rmw_fastrtps_cpp and rmw_cyclonedds_cpp, with LOCALHOST discovery on the host and default
discovery in a network namespace. Both nodes start with ``-p lifecycle.autostart:=false``.

* ``test_lifecycle_rclpy`` — ``lifecycle_probe.py`` (a real rclpy client, with rclpy's own
  ``rclpy.lifecycle.Node`` as the reference for the transition graph, the available states
  and the available transitions): nothing on the bus while unconfigured, invalid transitions
  refused, inactive = no command and setpoints dropped (counted in ``/diagnostics``),
  activate = commands at the loop rate with the arm within 2 mm / 2 mrad of where it was,
  deactivate = no command after one period, a broken gain file makes configure fail (the
  reason in the log), two ``transition_event`` samples per transition; shutdown: both
  processes exit 0 with their figures printed.
* ``test_lifecycle_cli`` (LOCALHOST configurations: each CLI call is a DDS participant of
  its own, ~3 s) — the real ``ros2 lifecycle nodes/get/list/set`` walk every transition of
  both nodes; an unavailable transition is refused and changes nothing.
"""
from __future__ import annotations

import json
import re
import shutil
import time

import pytest

import ros_util as ru

PROBE = ru.REPO_ROOT / "tests" / "ros2" / "lifecycle_probe.py"
GAINS = ru.REPO_ROOT / "launch_scripts" / "config" / "tuned_fuzzy_pd.yaml"
NO_AUTOSTART = ("-p", "lifecycle.autostart:=false")


def _wait_exit(procs, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and any(p.poll() is None for p in procs):
        time.sleep(0.05)


@pytest.mark.parametrize("cfg", ru.ALL_CONFIGS, ids=lambda c: c.id)
def test_lifecycle_rclpy(cfg, open_config, bins, tmp_path):
    gains = tmp_path / "gains.yaml"
    shutil.copy(GAINS, gains)
    with open_config(cfg, tmp_path) as ros:
        sim, ctl = ru.start_nodes(ros, bins, sim_args=NO_AUTOSTART,
                                  ctl_args=(*NO_AUTOSTART, "-p", f"gains_file:={gains}"))
        r = ros.run(["python3", PROBE, "--gains", gains], timeout=120)
        lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
        assert lines, f"no result from the probe [{ros.describe()}]\n{r.describe()}\n{ctl.log()}\n{sim.log()}"
        out = json.loads(lines[-1])
        ru.EXTRA_REPORT.append(f"{cfg.id}: lifecycle walk: {json.dumps({k: v for k, v in out.items() if k != 'events'})}")
        assert out["ok"], f"{out.get('error')} [{ros.describe()}]\n{out}\n{ctl.log()}\n{sim.log()}"
        # the probe ended with shutdown: both leave, exit 0, their figures printed
        _wait_exit((sim, ctl))
        assert (ctl.poll(), sim.poll()) == (0, 0), f"exit codes {ctl.poll()}, {sim.poll()}\n{ctl.log()}\n{sim.log()}"
        assert re.search(r"loop summary: \d+ cycles", ctl.stdout()), ctl.log()
        assert re.search(r"stopped after \d+ steps", sim.stdout()), sim.log()
        # the failed configure said why
        assert re.search(r"Configure failed: .*gains", ctl.output()), ctl.log()


def _lc(ros, *args, timeout=25.0):
    return ros.ros2("lifecycle", *args, "--no-daemon", timeout=timeout)


def _expect_state(ros, node, text):
    r = _lc(ros, "get", node)
    assert r.rc == 0 and r.stdout.strip() == text, f"ros2 lifecycle get {node}: {r.describe()} [{ros.describe()}]"


def _set(ros, node, transition, ok=True):
    r = _lc(ros, "set", node, transition)
    if ok:
        assert r.rc == 0 and "Transitioning successful" in r.stdout, \
            f"ros2 lifecycle set {node} {transition}: {r.describe()} [{ros.describe()}]"
    else:
        assert "Transitioning successful" not in r.stdout and r.rc != 0, \
            f"ros2 lifecycle set {node} {transition} was not refused: {r.describe()} [{ros.describe()}]"
    return r


@pytest.mark.parametrize("cfg", ru.LOCALHOST_CONFIGS, ids=lambda c: c.id)
def test_lifecycle_cli(cfg, open_config, bins, tmp_path):
    with open_config(cfg, tmp_path) as ros:
        sim, ctl = ru.start_nodes(ros, bins, sim_args=NO_AUTOSTART, ctl_args=NO_AUTOSTART)
        deadline = time.monotonic() + 30
        while True:
            r = _lc(ros, "nodes")
            if {"/rpp_controller", "/rpp_sim"} <= set(r.stdout.split()) or time.monotonic() > deadline:
                break
        assert {"/rpp_controller", "/rpp_sim"} <= set(r.stdout.split()), r.describe()
        for n in ("/rpp_controller", "/rpp_sim"):
            _expect_state(ros, n, "unconfigured [1]")
        r = _lc(ros, "list", "/rpp_controller")
        assert "- configure [1]" in r.stdout and "- shutdown [5]" in r.stdout, r.describe()
        refused = _set(ros, "/rpp_controller", "activate", ok=False)
        assert "Unknown transition requested" in refused.stdout + refused.stderr, refused.describe()
        _expect_state(ros, "/rpp_controller", "unconfigured [1]")
        for n in ("/rpp_sim", "/rpp_controller"):
            _set(ros, n, "configure")
            _set(ros, n, "activate")
        _expect_state(ros, "/rpp_controller", "active [3]")
        r = ros.ros2("topic", "echo", "--once", "--no-daemon", "/joint_commands", "sensor_msgs/msg/JointState",
                     timeout=25)
        assert r.rc == 0 and "effort:" in r.stdout, f"no command while active: {r.describe()}"
        _set(ros, "/rpp_controller", "deactivate")
        _set(ros, "/rpp_controller", "cleanup")
        _expect_state(ros, "/rpp_controller", "unconfigured [1]")
        _set(ros, "/rpp_controller", "configure")
        _set(ros, "/rpp_controller", "shutdown")
        _set(ros, "/rpp_sim", "shutdown")
        _wait_exit((sim, ctl))
        assert (ctl.poll(), sim.poll()) == (0, 0), f"exit codes {ctl.poll()}, {sim.poll()}\n{ctl.log()}\n{sim.log()}"
