"""pytest fixtures for the bus tests (tests/py/).

* ``repo_root``  — the repository root (a Path).
* ``domain_id``  — a DDS domain unique to this test: 100..199, from a counter and the pid,
                   so parallel runs rarely collide.
* ``ros_env``    — an environment dict for child processes: ROS_DOMAIN_ID=domain_id,
                   ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, CYCLONEDDS_URI=file://…/cyclonedds_lo.xml,
                   RUST_LOG=warn, RPP_BUS_BACKEND=cyclonedds, PYTHONUNBUFFERED=1.
* ``spawn``      — ``spawn(cmd, name=None, env=None, cwd=None)`` starts a process in its own
                   process group, stdout/stderr to files under tmp_path; returns a ``Proc``
                   (``.popen``, ``.pid``, ``.stdout_path``, ``.stderr_path``, ``.log()``,
                   ``.stdout()``, ``.wait(timeout)``, ``.stop()``). Every spawned group is killed
                   at teardown, pass or fail, and the logs of failed/leftover ones are printed.
* ``rust_bin``   — ``rust_bin("rpp_controller")`` -> Path of target/debug/<name> (or
                   $CARGO_TARGET_DIR/debug/<name>), or skips the test if it is not built.
* ``local_bus``  — ``local_bus(name="test", namespace="/")``: an in-process cyclonedds
                   ``rpp_bus.Bus`` on this test's domain, closed at teardown.

The test process itself is put on loopback too: CYCLONEDDS_URI and
ROS_AUTOMATIC_DISCOVERY_RANGE are set in os.environ (if unset) for the session.
"""
from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
TESTS_PY = Path(__file__).resolve().parent
LO_XML = TESTS_PY / "cyclonedds_lo.xml"
LAUNCH_SCRIPTS = REPO_ROOT / "launch_scripts"

if str(LAUNCH_SCRIPTS) not in sys.path:
    sys.path.insert(0, str(LAUNCH_SCRIPTS))

_domain_counter = itertools.count()


def pytest_configure(config):
    # keep the in-process participants of the tests on loopback as well
    os.environ.setdefault("CYCLONEDDS_URI", LO_XML.as_uri())
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def next_domain_id() -> int:
    return 100 + (os.getpid() * 17 + next(_domain_counter)) % 100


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


class Proc:
    def __init__(self, name: str, cmd: Sequence[str], popen: subprocess.Popen, stdout_path: Path,
                 stderr_path: Path):
        self.name, self.cmd, self.popen = name, list(cmd), popen
        self.stdout_path, self.stderr_path = stdout_path, stderr_path

    @property
    def pid(self) -> int:
        return self.popen.pid

    @property
    def returncode(self) -> Optional[int]:
        return self.popen.poll()

    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace") if self.stdout_path.exists() else ""

    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace") if self.stderr_path.exists() else ""

    def log(self) -> str:
        return (f"--- {self.name} (pid {self.pid}, rc {self.popen.poll()}): {' '.join(map(str, self.cmd))}\n"
                f"--- stdout:\n{self.stdout()}\n--- stderr:\n{self.stderr()}")

    def wait(self, timeout: float) -> int:
        """Wait for exit; on timeout the process group is killed and TimeoutExpired raised."""
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.stop()
            raise

    def stop(self, sig: int = signal.SIGINT, grace: float = 3.0) -> Optional[int]:
        """Signal the process group (SIGINT, then SIGTERM, then SIGKILL), bounded in time."""
        for s, g in ((sig, grace), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            if self.popen.poll() is not None:
                break
            try:
                os.killpg(self.popen.pid, s)
            except ProcessLookupError:
                break
            try:
                self.popen.wait(timeout=g)
            except subprocess.TimeoutExpired:
                pass
        # the leader may be gone while others in its group still run: kill the group
        try:
            os.killpg(self.popen.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        return self.popen.poll()


@pytest.fixture
def spawn(ros_env, tmp_path, request):
    procs: List[Proc] = []
    counter = itertools.count()

    def _spawn(cmd: Sequence[str], name: Optional[str] = None, env: Optional[Dict[str, str]] = None,
               cwd: Optional[os.PathLike] = None) -> Proc:
        i = next(counter)
        nm = name or Path(str(cmd[0])).name
        out, err = tmp_path / f"{i:02d}_{nm}.stdout", tmp_path / f"{i:02d}_{nm}.stderr"
        with open(out, "wb") as fo, open(err, "wb") as fe:
            popen = subprocess.Popen([str(c) for c in cmd], stdout=fo, stderr=fe, stdin=subprocess.DEVNULL,
                                     env=env if env is not None else ros_env, cwd=str(cwd or REPO_ROOT),
                                     start_new_session=True)
        p = Proc(nm, cmd, popen, out, err)
        procs.append(p)
        return p

    yield _spawn

    failed = any(getattr(request.node, f"rep_{w}", None) is not None and getattr(request.node, f"rep_{w}").failed
                 for w in ("setup", "call"))
    for p in procs:
        was_running = p.popen.poll() is None
        p.stop()
        if failed or was_running:
            print(p.log())


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, f"rep_{rep.when}", rep)


def find_binary(name: str) -> Optional[Path]:
    dirs = []
    if os.environ.get("CARGO_TARGET_DIR"):
        dirs.append(Path(os.environ["CARGO_TARGET_DIR"]) / "debug")
    dirs.append(REPO_ROOT / "target" / "debug")
    for d in dirs:
        p = d / name
        if p.is_file() and os.access(p, os.X_OK):
            return p
    return None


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
