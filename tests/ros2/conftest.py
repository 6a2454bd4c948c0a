"""pytest fixtures of the real-ROS 2 suite (tests/ros2/), run by tests/ros2/run.sh.

The pytest process itself does not import rclpy: ``ros_base_env`` is the environment of
a sourced ROS 2 Jazzy (see ``ros_util.ros_environment``), used for every child process.
Every test skips with the reason when there is no Jazzy.

* ``ros_base_env`` (session) — the Jazzy environment dict.
* ``bins`` (session) — ``{"rpp_sim": Path, "rpp_controller": Path, "rpp_record": Path}``
  from target/release, else target/debug ($RPP_ROS2_PROFILE: that profile only; skips if
  one is missing).
* ``open_config`` (session) — ``open_config(cfg, tmp, base_env=None)``: a context manager
  giving a ``ros_util.RosEnv`` for the configuration on its own ROS domain (200..230,
  exclusive across concurrent runs: a lock file per domain),
  inside a fresh network namespace for ``netns`` configurations (skips when ``ip netns
  add`` is not permitted); at exit every process it started is killed (process groups,
  then leftovers found by their tag) and the namespace deleted, pass or fail.
* ``colcon_ws`` (session) — ``tests/colcon_ws.sh WS --profile debug`` built once (or
  $RPP_ROS2_COLCON_WS if it holds a built workspace); skips when the script is absent,
  fails when the build does.

The nodes are started with ``ros_util.start_nodes`` (``EXE --ros-args ...``, waits until
``ros2 node list`` shows both).

At the end of the session the CLI tallies (runs, crashes, timeouts, type-hash warnings
per configuration and command) are printed and written as JSON to $RPP_ROS2_REPORT
(default: <basetemp>/rpp_ros2_report.json).
"""
from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, Iterator, Optional

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ros_util as ru  # noqa: E402
from rpp_testutil import keep_phase_reports  # noqa: E402  (tests/pyutil, on sys.path through ros_util)


def pytest_configure(config):
    # a SIGTERM (CI timeout) unwinds like Ctrl-C, so fixtures kill their processes and
    # delete their namespaces
    def _term(signum, frame):
        raise KeyboardInterrupt("SIGTERM")
    signal.signal(signal.SIGTERM, _term)


pytest_runtest_makereport = pytest.hookimpl(tryfirst=True, hookwrapper=True)(keep_phase_reports)


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    lines = ru.format_report()
    if not lines:
        return
    terminalreporter.section("ROS 2 CLI tallies (crashes / warnings per configuration)")
    for ln in lines:
        terminalreporter.write_line(ln)
    path = Path(os.environ.get("RPP_ROS2_REPORT") or (config._tmp_path_factory.getbasetemp() / "rpp_ros2_report.json"))
    try:
        ru.write_report(path)
        terminalreporter.write_line(f"report: {path}")
    except OSError as e:
        terminalreporter.write_line(f"report not written ({e})")


@pytest.fixture(scope="session")
def ros_base_env() -> Dict[str, str]:
    env, how = ru.ros_environment()
    if env is None:
        pytest.skip(how)
    return env


@pytest.fixture(scope="session")
def bins() -> Dict[str, Path]:
    out = {}
    for name in ("rpp_sim", "rpp_controller", "rpp_record"):
        p = ru.find_node_binary(name)
        if p is None:
            pytest.skip(f"{name} not built (cargo build --workspace --bins); looked in target/"
                        f"{' and target/'.join(ru.profiles())}")
        out[name] = p
    return out


@contextlib.contextmanager
def _open_config(base_env: Dict[str, str], cfg: ru.Config, tmp: Path) -> Iterator[ru.RosEnv]:
    """See the module docstring (``open_config``)."""
    netns = None
    if cfg.discovery == "netns":
        try:
            netns = ru.Netns.create()
        except ru.NetnsUnavailable as e:
            pytest.skip(f"{cfg.id}: {e}")
    ros = None
    try:
        ros = ru.RosEnv(base_env, cfg, tmp, netns)
        yield ros
    finally:
        notes = ros.close() if ros is not None else []
        if netns is not None:
            netns.delete()
        for n in notes:
            print(f"{cfg.id}: killed {n}")


@pytest.fixture(scope="session")
def open_config(ros_base_env):
    def _open(cfg: ru.Config, tmp: Path, base_env: Optional[Dict[str, str]] = None):
        return _open_config(base_env or ros_base_env, cfg, tmp)
    return _open


@pytest.fixture(scope="session")
def colcon_ws(ros_base_env, tmp_path_factory) -> Path:
    """The repository built as a colcon workspace (once per session), or skip."""
    script = ru.REPO_ROOT / "tests" / "colcon_ws.sh"
    if not script.is_file():
        pytest.skip("tests/colcon_ws.sh not present (the colcon workspace builder)")
    ws = Path(os.environ.get("RPP_ROS2_COLCON_WS") or tmp_path_factory.mktemp("colcon_ws"))
    if (ws / "install" / "setup.bash").is_file() and os.environ.get("RPP_ROS2_COLCON_WS"):
        return ws              # a workspace the caller built already
    log = ws.parent / f"{ws.name}_build.log"
    t0 = time.monotonic()
    with open(log, "wb") as f:
        # own process group, killed as a whole on any way out (timeout, Ctrl-C, SIGTERM):
        # subprocess.run would kill only the script, leaving colcon and cargo running
        p = subprocess.Popen(["bash", str(script), str(ws), "--profile", "debug"], stdout=f, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL, env=ros_base_env, cwd=str(ru.REPO_ROOT), start_new_session=True)
        try:
            rc = p.wait(timeout=900)
        except subprocess.TimeoutExpired:
            rc = "timeout (900 s)"
        finally:
            for sig in (signal.SIGTERM, signal.SIGKILL):
                try:
                    os.killpg(p.pid, sig)
                except ProcessLookupError:
                    break
                time.sleep(0.5)
            if p.poll() is None:
                p.wait(timeout=10)
    text = log.read_text(errors="replace")
    if rc != 0:
        pytest.fail(f"tests/colcon_ws.sh {ws} --profile debug failed ({rc}) after {time.monotonic() - t0:.0f} s:\n"
                    f"{text[-4000:]}", pytrace=False)
    ru.EXTRA_REPORT.append(f"colcon workspace built in {time.monotonic() - t0:.0f} s: {ws}")
    return ws
