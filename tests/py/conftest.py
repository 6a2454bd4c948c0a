"""pytest fixtures for the bus tests (tests/py/).

* ``repo_root``  — the repository root (a Path).
* ``domain_id``  — a DDS domain unique to this test: 100..199, from a counter and the pid,
                   so parallel runs rarely collide (``next_domain_id()``; no lock file).
* ``ros_env``    — an environment dict for child processes: ROS_DOMAIN_ID=domain_id,
                   ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, CYCLONEDDS_URI=file://…/cyclonedds_lo.xml,
                   RUST_LOG=warn, RPP_BUS_BACKEND=cyclonedds, PYTHONUNBUFFERED=1.
* ``spawn``      — ``spawn(cmd, name=None, env=None, cwd=None)`` starts a process in its own
                   process group, stdout/stderr to files under tmp_path; returns a ``Proc``
                   (``.popen``, ``.pid``, ``.returncode``, ``.stdout_path``, ``.stderr_path``,
                   ``.log()`` (whole output), ``.stdout()``, ``.wait(timeout)``, ``.stop()``
                   (SIGINT, 3 s), ``.wait_output(text, timeout)``, ...). Every spawned group
                   is killed at teardown, pass or fail, and the logs of failed/leftover ones
                   are printed.
* ``rust_bin``   — ``rust_bin("rpp_controller")`` -> Path of $CARGO_TARGET_DIR/debug/<name>,
                   else target/debug/<name> (``find_binary``), or skips the test if it is not
                   built.
* ``local_bus``  — ``local_bus(name="test", namespace="/")``: an in-process cyclonedds
                   ``rpp_bus.Bus`` on this test's domain, closed at teardown.

The test process itself is put on loopback too: CYCLONEDDS_URI and
ROS_AUTOMATIC_DISCOVERY_RANGE are set in os.environ (if unset) for the session.

``Proc``, the binary lookup, the domain counter and the phase reports are those of
tests/pyutil/rpp_testutil.py, shared with tests/ros2 (its docstring says what differs).
"""
from __future__ import annotations

import itertools
import os
import sys
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import pytest

_PYUTIL = str(Path(__file__).resolve().parents[1] / "pyutil")
if _PYUTIL not in sys.path:
    sys.path.insert(0, _PYUTIL)
import rpp_testutil as rt  # noqa: E402
from rpp_testutil import LAUNCH_SCRIPTS, REPO_ROOT, Proc  # noqa: E402,F401  (re-exported)

TESTS_PY = Path(__file__).resolve().parent
LO_XML = TESTS_PY / "cyclonedds_lo.xml"

if str(LAUNCH_SCRIPTS) not in sys.path:
    sys.path.insert(0, str(LAUNCH_SCRIPTS))

DOMAIN_POOL = rt.DomainPool(range(100, 200), stride=17)   # tests/ros2: 200..230, fault_util: 200..229


def pytest_configure(config):
    # keep the in-process participants of the tests on loopback as well
    os.environ.setdefault("CYCLONEDDS_URI", LO_XML.as_uri())
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def next_domain_id() -> int:
    return DOMAIN_POOL.next()


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture
def domain_id() -> int:
    return next_domain_id()


@pytest.fixture
def ros_env(domain_id) -> Dict[str, str]:
    env = dict(os.environ)
    env.update({
        "ROS_DOMAIN_ID": str(domain_id),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "CYCLONEDDS_URI": LO_XML.as_uri(),
        "RUST_LOG": "warn",
        "RPP_BUS_BACKEND": "cyclonedds",
        "PYTHONUNBUFFERED": "1",
    })
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


@pytest.fixture
def spawn(ros_env, tmp_path, request):
    procs: List[Proc] = []
    counter = itertools.count()

    def _spawn(cmd: Sequence[str], name: Optional[str] = None, env: Optional[Dict[str, str]] = None,
               cwd: Optional[os.PathLike] = None) -> Proc:
        p = rt.start_proc(cmd, rt.proc_name(cmd, name), tmp_path, next(counter),
                          env=env if env is not None else ros_env, cwd=cwd, width=2, log_tail=None, stop_grace=3.0)
        procs.append(p)
        return p

    yield _spawn

    failed = rt.failed_so_far(request.node)
    for p in procs:
        was_running = p.popen.poll() is None
        p.stop()
        if failed or was_running:
            print(p.log())


pytest_runtest_makereport = pytest.hookimpl(tryfirst=True, hookwrapper=True)(rt.keep_phase_reports)


def find_binary(name: str) -> Optional[Path]:
    """$CARGO_TARGET_DIR/debug/NAME, else target/debug/NAME (None: not built)."""
    return rt.find_binary(name, profiles=("debug",))


@pytest.fixture
def rust_bin():
    def _get(name: str) -> Path:
        p = find_binary(name)
        if p is None:
            pytest.skip(f"{name} not built (cargo build --bin {name}); looked in target/debug")
        return p
    return _get


@pytest.fixture
def local_bus(domain_id):
    from rpp_bus import Bus
    buses = []

    def _make(name: str = "test", namespace: str = "/") -> "Bus":
        b = Bus(name, namespace=namespace, domain_id=domain_id, backend="cyclonedds")
        buses.append(b)
        return b

    yield _make
    for b in buses:
        b.close()
