"""5. ``ros2 launch`` and the installed packages (rmw_fastrtps_cpp and rmw_cyclonedds_cpp,
LOCALHOST).

* ``test_launch_by_path`` — ``ros2 launch launch_scripts/rpp.launch.py bin_dir:=DIR`` from
  the checkout: both nodes appear in ``ros2 node list``; SIGINT to the launch's process
  group stops everything within 10 s, both nodes "finished cleanly", nothing left over.
* ``test_launch_autostart_false`` — the same with ``autostart:=false``: both LifecycleNodes
  wait unconfigured until ``ros2 lifecycle set`` configures and activates them.
* With the colcon workspace (``tests/colcon_ws.sh WS --profile debug``, built once per
  session; skipped when the script is absent) and ``source WS/install/setup.bash``:
  ``test_interface_show`` (``ros2 interface show rpp_msgs/msg/FuzzyPdState`` is our
  .msg), ``test_ros2_run_packages`` (``ros2 run rpp_control rpp_controller`` and ``ros2
  run rpp_sim rpp_sim``; ``ros2 topic echo --once /rpp_controller/fuzzy_state`` decodes
  the custom message, an rclpy subscriber to rpp_msgs/msg/FuzzyPdState receives one) and
  ``test_launch_by_package`` (``ros2 launch rpp_control rpp.launch.py``, as by path).
"""
from __future__ import annotations

import json
import re
import signal
import shutil
import time
from typing import Dict

import pytest
import yaml

import ros_util as ru

SHUTDOWN_S = 10.0


def _stop_launch(ros: ru.RosEnv, launch: ru.Proc) -> Dict[str, object]:
    """SIGINT to the launch's group; measure until the group is empty (bounded)."""
    members = ru.group_members(launch.pid)
    t0 = time.monotonic()
    launch.signal_group(signal.SIGINT)
    deadline = t0 + SHUTDOWN_S + 5
    while time.monotonic() < deadline and (launch.poll() is None or ru.group_members(launch.pid)):
        time.sleep(0.05)
    took = time.monotonic() - t0
    left = ru.group_members(launch.pid)
    tagged = [p for p in ros.tagged_pids() if p != launch.pid]
    launch.stop(signal.SIGTERM)          # whatever is left: TERM, KILL (reported above)
    return {"members": members, "seconds": took, "left_in_group": left, "tagged_left": tagged, "rc": launch.poll()}


# What each node prints last when it stops normally (after its threads have joined).
_STOP_LINE = {"rpp_sim": r"stopped after \d+ steps", "rpp_controller": r"loop summary: \d+ cycles"}


def _exit_status_lost(out: str, node: str) -> bool:
    """Python 3.11's asyncio (Jazzy's launch runs on it) can lose a child's exit status: when a
    child exits, the transport's ``close()`` calls ``Popen.poll()``, which may reap it before
    the ThreadedChildWatcher's ``waitpid`` does; the watcher then logs "Unknown child process
    pid P, will report returncode 255" and launch reports exit code 255. Seen once in 4 launch
    runs of a CI run, with the node's own clean stop line printed. True only for exactly that:
    launch's line for this node's pid, the node's stop line, and no ERROR/panic from the node."""
    m = re.search(rf"\[{node}-\d+\]: process started with pid \[(\d+)\]", out)
    if not m or f"Unknown child process pid {m.group(1)}, will report returncode 255" not in out:
        return False
    own = [line for line in out.splitlines() if line.startswith(f"[{node}-")]
    if not any(re.search(_STOP_LINE[node], line) for line in own):
        return False
    return not any(" ERROR " in line or "panicked" in line for line in own)


def _check_launch_run(ros: ru.RosEnv, launch: ru.Proc) -> None:
    ru.wait_for_nodes(ros, procs=(launch,), timeout=40)
    names = " ".join(cmd for _, cmd in ru.group_members(launch.pid))
    assert "rpp_sim" in names and "rpp_controller" in names, ru.group_members(launch.pid)
    res = _stop_launch(ros, launch)
    out = launch.output()
    problems = []
    if res["seconds"] > SHUTDOWN_S:
        problems.append(f"shutdown took {res['seconds']:.1f} s (> {SHUTDOWN_S} s)")
    if res["left_in_group"] or res["tagged_left"]:
        problems.append(f"left over: group {res['left_in_group']}, tagged pids {res['tagged_left']}")
    for n in ("rpp_sim", "rpp_controller"):
        if re.search(rf"\[{n}-\d+\]: process has finished cleanly", out):
            continue
        if _exit_status_lost(out, n):
            ru.EXTRA_REPORT.append(f"{ros.cfg.id}: launch lost {n}'s exit status (asyncio child-watcher race); "
                                   f"{n} itself stopped normally")
            continue
        problems.append(f"{n} did not finish cleanly")
    ru.EXTRA_REPORT.append(f"{ros.cfg.id}: ros2 launch stopped in {res['seconds']:.1f} s (launch rc {res['rc']})")
    assert not problems, f"{problems} [{ros.describe()}]\n{launch.log(8000)}"


@pytest.mark.parametrize("cfg", ru.LOCALHOST_CONFIGS, ids=lambda c: c.id)
def test_launch_by_path(cfg, open_config, bins, tmp_path):
    """ros2 launch of the checkout's launch file with bin_dir:= the built binaries."""
    bin_dir = bins["rpp_controller"].parent
    assert (bin_dir / "rpp_sim").is_file(), f"rpp_sim and rpp_controller must be in one directory ({bin_dir})"
    # rviz:=true where rviz2 is absent (this bundle has none): the launch says so and runs the nodes
    no_rviz = shutil.which("rviz2") is None
    with open_config(cfg, tmp_path) as ros:
        launch = ros.spawn(["ros2", "launch", ru.LAUNCH_SCRIPTS / "rpp.launch.py", f"bin_dir:={bin_dir}",
                            *(["rviz:=true"] if no_rviz else [])], name="ros2_launch")
        _check_launch_run(ros, launch)
        if no_rviz:
            assert "rviz2 is not installed here" in launch.output(), launch.log(4000)


@pytest.mark.parametrize("cfg", ru.LOCALHOST_CONFIGS, ids=lambda c: c.id)
def test_launch_autostart_false(cfg, open_config, bins, tmp_path):
    """``ros2 launch ... autostart:=false``: both LifecycleNodes wait unconfigured (no
    joint_states); ``ros2 lifecycle set`` configures and activates them; launch logs their
    transitions; SIGINT stops everything as in ``test_launch_by_path``."""
    bin_dir = bins["rpp_controller"].parent
    with open_config(cfg, tmp_path) as ros:
        launch = ros.spawn(["ros2", "launch", ru.LAUNCH_SCRIPTS / "rpp.launch.py", f"bin_dir:={bin_dir}",
                            "autostart:=false"], name="ros2_launch_lc")
        ru.wait_for_nodes(ros, procs=(launch,), timeout=40)
        for n in ("/rpp_sim", "/rpp_controller"):
            r = ros.ros2("lifecycle", "get", n, "--no-daemon", timeout=25)
            assert r.stdout.strip() == "unconfigured [1]", f"{n}: {r.describe()}\n{launch.log()}"
        for n in ("/rpp_sim", "/rpp_controller"):
            for t in ("configure", "activate"):
                r = ros.ros2("lifecycle", "set", n, t, "--no-daemon", timeout=25)
                assert "Transitioning successful" in r.stdout, f"{n} {t}: {r.describe()}\n{launch.log()}"
        r = ros.ros2("topic", "echo", "--once", "--no-daemon", "/joint_commands", "sensor_msgs/msg/JointState",
                     timeout=25)
        assert r.rc == 0 and "effort:" in r.stdout, f"no command after activation: {r.describe()}"
        _check_launch_run(ros, launch)


# ----------------------------------------------------------------------------------------
# the colcon workspace


@pytest.fixture(scope="module")
def ws_env(colcon_ws, ros_base_env) -> Dict[str, str]:
    return ru.sourced_ws_env(ros_base_env, colcon_ws)


def _msg_fields(text: str) -> list:
    """Non-comment, non-blank lines of a .msg (comments stripped, whitespace normalised)."""
    out = []
    for ln in text.splitlines():
        ln = ln.split("#", 1)[0].strip()
        if ln:
            out.append(" ".join(ln.split()))
    return out


def test_interface_show(ws_env, open_config, tmp_path):
    """``ros2 interface show rpp_msgs/msg/FuzzyPdState`` prints our message definition
    (fields and constants of msgs/msg/FuzzyPdState.msg)."""
    with open_config(ru.LOCALHOST_CONFIGS[0], tmp_path, base_env=ws_env) as ros:
        r = ros.ros2("interface", "show", "rpp_msgs/msg/FuzzyPdState", timeout=30)
    assert r.rc == 0, r.describe()
    want = _msg_fields((ru.REPO_ROOT / "msgs" / "msg" / "FuzzyPdState.msg").read_text())
    # top-level lines are the message's own; nested types (std_msgs/Header) are indented
    got = _msg_fields("\n".join(ln for ln in r.stdout.splitlines() if not ln.startswith((" ", "\t"))))
    assert got == want, f"interface show:\n{r.stdout}\nvs the fields of msgs/msg/FuzzyPdState.msg: {want}"


@pytest.mark.parametrize("cfg", ru.LOCALHOST_CONFIGS, ids=lambda c: c.id)
def test_ros2_run_packages(cfg, ws_env, open_config, tmp_path):
    """``ros2 run rpp_control rpp_controller`` + ``ros2 run rpp_sim rpp_sim`` (the installed
    executables): listed; ``ros2 topic echo --once /rpp_controller/fuzzy_state`` decodes
    rpp_msgs/FuzzyPdState; an rclpy subscriber (rpp_msgs from the workspace) receives one."""
    with open_config(cfg, tmp_path, base_env=ws_env) as ros:
        # ros2 run does not forward SIGINT: the whole group is signalled at teardown
        ctl = ros.spawn(["ros2", "run", "rpp_control", "rpp_controller"], name="ros2_run_controller")
        sim = ros.spawn(["ros2", "run", "rpp_sim", "rpp_sim"], name="ros2_run_sim")
        ru.wait_for_nodes(ros, procs=(ctl, sim), timeout=40)
        exe = " ".join(c for p in (ctl, sim) for _, c in ru.group_members(p.pid))
        assert "install/rpp_control/lib/rpp_control/rpp_controller" in exe or "lib/rpp_control/rpp_controller" in exe, exe
        echo = ros.run(["ros2", "topic", "echo", "--once", "--no-daemon", "--spin-time", "3",
                        "/rpp_controller/fuzzy_state"], timeout=30)
        sub = ros.run(["python3", ru.TESTS_ROS2 / "rclpy_probe.py", "listen", "--topic", "/rpp_controller/fuzzy_state",
                       "--type", "rpp_msgs/msg/FuzzyPdState", "--timeout", "15"], timeout=40)
        for p in (ctl, sim):
            assert p.poll() is None, p.log()
    assert echo.rc == 0 and not echo.timed_out, echo.describe()
    msg = yaml.safe_load(echo.stdout.split("---")[0])
    assert msg["joint_names"] == ["theta1", "d2", "d3"] and msg["mode"] == "fuzzy_pd", msg
    assert len(msg["kp"]) == 3 and len(msg["effort_unsaturated"]) == 3, msg
    assert sub.rc == 0, sub.describe()
    got = json.loads([ln for ln in sub.stdout.splitlines() if ln.startswith("{")][-1])
    assert got["rmw"] == cfg.rmw, got
    assert got["message"]["joint_names"] == ["theta1", "d2", "d3"] and got["message"]["mode"] == "fuzzy_pd", got


@pytest.mark.parametrize("cfg", ru.LOCALHOST_CONFIGS, ids=lambda c: c.id)
def test_launch_by_package(cfg, ws_env, open_config, tmp_path):
    """``ros2 launch rpp_control rpp.launch.py`` of the installed package: both nodes
    listed; SIGINT stops everything within 10 s, nothing left over."""
    with open_config(cfg, tmp_path, base_env=ws_env) as ros:
        launch = ros.spawn(["ros2", "launch", "rpp_control", "rpp.launch.py"], name="ros2_launch_pkg")
        _check_launch_run(ros, launch)
