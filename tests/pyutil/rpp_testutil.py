"""What the bus tests (tests/py/) and the real-ROS 2 suite (tests/ros2/) share: background
processes, where the built nodes are, DDS domain ids, the cleanup of a network namespace,
and the per-phase test reports. Standard library only (tests/ros2's pytest process must not
import rclpy, and neither suite needs more here). tests/py/conftest.py and
tests/ros2/ros_util.py import from it and re-export the names their callers use
(``conftest.find_binary``, ``ros_util.Proc``, ``ros_util.find_node_binary``,
``ros_util.DomainLease``, ``ros_util.group_members``, ``ros_util.rc_text``, ...); both put
this directory on sys.path themselves.

* ``Proc`` — a background process in its own process group, stdout and stderr to files:
  ``.name``, ``.argv`` (= ``.cmd``, strings), ``.popen``, ``.pid``, ``.t0``,
  ``.stdout_path``/``.stderr_path``, ``.returncode``/``.poll()``, ``.stdout()``,
  ``.stderr()``, ``.output()``, ``.log(tail)``, ``.wait(timeout)``, ``.wait_output(text,
  timeout, stream)``, ``.group_alive()``, ``.signal_group(sig)``, ``.stop(sig, grace)``.
  ``start_proc()`` starts one (``start_new_session``, stdin /dev/null, cwd the repository).
* ``rc_text(rc)`` — "running", "rc 1", "killed by SIGSEGV", "rc 139 (SIGSEGV)".
* ``group_members(pgid)``, ``pids_with_env(var, value)`` — live processes of a process
  group / carrying an environment entry, from /proc.
* ``profiles()``, ``find_binary(name, profiles)`` — target/<profile>/<name>.
* ``DomainPool(domains, stride)`` — ``.next()`` a domain id from a counter and the pid;
  ``DomainLease(pool)`` one held exclusively by a lock file.
* ``netns_exec(ns, cmd)``, ``netns_delete(ns)`` — run in / tear down a network namespace.
* ``keep_phase_reports`` (the body of a ``pytest_runtest_makereport`` hookwrapper) and
  ``failed_so_far(node)``.

Where the two suites' former copies differed, what is kept (the union of what callers rely
on; each suite's defaults are passed by its own module):

* ``Proc.log()``: tests/py printed stdout/stderr whole, tests/ros2 the last 4000 characters
  of each: ``log(tail=None)`` uses the ``log_tail`` given at construction (tests/py: None =
  whole, tests/ros2: 4000); ``log(N)`` still cuts at N. The header names the state with
  ``rc_text`` (tests/py printed the bare rc: "rc None" is now "running").
* ``Proc.stop()``: the same ladder in both (``sig``, then SIGTERM 2 s, then SIGKILL 2 s, and
  the whole group SIGKILLed at the end in any case, for children that outlive the leader);
  the default grace of the first signal is the ``stop_grace`` given at construction
  (tests/py 3 s, tests/ros2 5 s). ``signal_group`` ignores a group that is gone
  (ESRCH) and one it may not signal (EPERM), as tests/py's final kill did; the ladder
  stops early when the group is gone (tests/py), which is when the leader has been reaped.
* ``Proc.wait(timeout)`` (tests/py: on timeout the group is stopped and TimeoutExpired
  raised), ``wait_output``/``group_alive``/``output``/``poll``/``t0`` (tests/ros2) and
  ``returncode`` (tests/py) are all on the one class; ``.cmd`` and ``.argv`` are the same
  list of strings (tests/py kept the objects it was given; nothing read them but ``log``).
* Log file names: ``NN_name.stdout`` (tests/py, ``width=2``) and ``NNN_name.stdout``
  (tests/ros2, ``width=3``), as before.
* Binaries: tests/py looked in $CARGO_TARGET_DIR/debug, then target/debug; tests/ros2 in
  $CARGO_TARGET_DIR (else target/) for release, then debug, or the one profile of
  $RPP_ROS2_PROFILE. Now one function: for each target directory ($CARGO_TARGET_DIR, then
  the repository's target/ — the fallback tests/py had), for each of the profiles the
  caller passes (tests/py: debug; tests/ros2: ``profiles()``). A relative $CARGO_TARGET_DIR
  is taken from the repository root (as tests/ros2/run.sh checks it; tests/py took it from
  the working directory, which is the root when run as documented). For tests/ros2 the
  repository's target/ is new only as a fallback when $CARGO_TARGET_DIR has no such binary
  at all (run.sh has already refused that case).
* Domains: tests/py ``next_domain_id`` = 100 + (pid·17 + n) mod 100, with no lock (a test's
  domain is a number; a collision needs two runs at once); tests/py/fault_util.py 200 +
  (pid·7 + n) mod 30, no lock; tests/ros2 200..230 held by an flock on
  /tmp/rpp_ros2_domain_N.lock, the scan starting at (pid·7 + n). All three are
  ``DomainPool(range, stride)``: ``.next()`` is the counter, ``DomainLease(pool)`` the lock
  (same file names as before, so an older checkout's run still excludes a newer one's).
  Note that fault_util's 200..229 lies inside tests/ros2's range without taking the locks.
* Network namespaces: tests/ros2's ``Netns.delete`` and tests/py/test_two_hosts.py both
  SIGKILLed every pid in the namespace and then deleted it: ``netns_delete``.
"""
from __future__ import annotations

import itertools
import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

REPO_ROOT = Path(__file__).resolve().parents[2]
LAUNCH_SCRIPTS = REPO_ROOT / "launch_scripts"

# ----------------------------------------------------------------------------------------
# processes

SIGNAL_NAMES = {int(s): s.name for s in signal.Signals}


def rc_text(rc: Optional[int]) -> str:
    if rc is None:
        return "running"
    if rc < 0:
        return f"killed by {SIGNAL_NAMES.get(-rc, -rc)}"
    if rc > 128 and (rc - 128) in SIGNAL_NAMES:
        return f"rc {rc} ({SIGNAL_NAMES[rc - 128]})"
    return f"rc {rc}"


class Proc:
    """A background process in its own process group, stdout and stderr to files."""

    def __init__(self, name: str, argv: Sequence[object], popen: subprocess.Popen, stdout_path: Path,
                 stderr_path: Path, *, log_tail: Optional[int] = None, stop_grace: float = 3.0):
        self.name, self.argv, self.popen = name, [str(c) for c in argv], popen
        self.stdout_path, self.stderr_path = Path(stdout_path), Path(stderr_path)
        self.log_tail, self.stop_grace = log_tail, stop_grace
        self.t0 = time.monotonic()

    @property
    def cmd(self) -> List[str]:
        return self.argv

    @property
    def pid(self) -> int:
        return self.popen.pid

    def poll(self) -> Optional[int]:
        return self.popen.poll()

    @property
    def returncode(self) -> Optional[int]:
        return self.popen.poll()

    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace") if self.stdout_path.exists() else ""

    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace") if self.stderr_path.exists() else ""

    def output(self) -> str:
        return self.stdout() + self.stderr()

    def log(self, tail: Optional[int] = None) -> str:
        """A header, then stdout and stderr (each cut to its last ``tail`` characters;
        ``tail=None``: the ``log_tail`` of the constructor, None there = whole)."""
        n = tail if tail is not None else self.log_tail

        def t(s: str) -> str:
            return s if n is None or len(s) <= n else "…" + s[-n:]
        return (f"--- {self.name} (pid {self.pid}, {rc_text(self.poll())}): {' '.join(self.argv)}\n"
                f"--- stdout:\n{t(self.stdout())}\n--- stderr:\n{t(self.stderr())}")

    def wait(self, timeout: float) -> int:
        """Wait for exit; on timeout the process group is stopped and TimeoutExpired raised."""
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.stop()
            raise

    def wait_output(self, text: str, timeout: float, stream: str = "both") -> None:
        """Wait until ``text`` appears in its output ("stdout", "stderr" or both);
        AssertionError on exit or timeout."""
        deadline = time.monotonic() + timeout
        while True:
            out = {"stdout": self.stdout, "stderr": self.stderr}.get(stream, self.output)()
            if text in out:
                return
            if self.poll() is not None:
                raise AssertionError(f"{self.name} exited ({rc_text(self.poll())}) before printing {text!r}:\n"
                                     f"{self.log()}")
            if time.monotonic() > deadline:
                raise AssertionError(f"{self.name} did not print {text!r} within {timeout} s:\n{self.log()}")
            time.sleep(0.05)

    def group_alive(self) -> bool:
        try:
            os.killpg(self.pid, 0)
            return True
        except ProcessLookupError:
            return False
        except PermissionError:
            return True

    def signal_group(self, sig: int) -> bool:
        """``sig`` to the process group; False when the group is gone (or not ours to signal)."""
        try:
            os.killpg(self.pid, sig)
            return True
        except (ProcessLookupError, PermissionError):
            return False

    def stop(self, sig: int = signal.SIGINT, grace: Optional[float] = None) -> Optional[int]:
        """``sig`` to the process group (``grace`` s, default ``stop_grace``), then SIGTERM
        (2 s), then SIGKILL (2 s); the group is SIGKILLed at the end in any case (children
        that outlive the leader). Returns the leader's exit status (None: still running)."""
        g0 = self.stop_grace if grace is None else grace
        for s, g in ((sig, g0), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            if self.poll() is not None or not self.signal_group(s):
                break
            try:
                self.popen.wait(timeout=g)
            except subprocess.TimeoutExpired:
                pass
        self.signal_group(signal.SIGKILL)
        return self.poll()


def proc_name(cmd: Sequence[object], name: Optional[str] = None) -> str:
    """``name``, else the file name of the program (``cmd[0]``)."""
    return name or Path(str(cmd[0])).name


def start_proc(argv: Sequence[object], name: str, log_dir: Path, index: int, env: Dict[str, str],
               cwd: Optional[os.PathLike] = None, width: int = 2, **proc_kw) -> Proc:
    """Start ``argv`` in a new session (its own process group), stdin /dev/null, stdout and
    stderr to ``log_dir/<index>_<name>.stdout|.stderr``, cwd the repository root unless
    given. ``proc_kw``: ``log_tail``, ``stop_grace`` of the ``Proc``."""
    argv = [str(c) for c in argv]
    log_dir = Path(log_dir)
    out, err = log_dir / f"{index:0{width}d}_{name}.stdout", log_dir / f"{index:0{width}d}_{name}.stderr"
    with open(out, "wb") as fo, open(err, "wb") as fe:
        popen = subprocess.Popen(argv, stdout=fo, stderr=fe, stdin=subprocess.DEVNULL, env=env,
                                 cwd=str(cwd or REPO_ROOT), start_new_session=True)
    return Proc(name, argv, popen, out, err, **proc_kw)


def group_members(pgid: int) -> List[Tuple[int, str]]:
    """Live (non-zombie) processes of process group ``pgid``: (pid, command line)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            rest = (d / "stat").read_text().rsplit(")", 1)[1].split()
            if rest[0] != "Z" and int(rest[2]) == pgid:
                cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
                out.append((int(d.name), cmd))
        except (OSError, IndexError, ValueError):
            continue
    return out


def pids_with_env(var: str, value: str) -> List[int]:
    """Live (non-zombie) processes other than this one whose environment has VAR=VALUE."""
    needle = f"{var}={value}".encode()
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            envb = (d / "environ").read_bytes()
            if needle in envb.split(b"\0") and (d / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":
                pids.append(int(d.name))
        except (OSError, IndexError):
            continue
    return pids


# ----------------------------------------------------------------------------------------
# the built nodes


def profiles() -> List[str]:
    """Cargo profiles to take the nodes from: $RPP_ROS2_PROFILE (debug or release) only,
    else release, then debug."""
    p = os.environ.get("RPP_ROS2_PROFILE", "").strip()
    return [p] if p in ("debug", "release") else ["release", "debug"]


def target_dirs() -> List[Path]:
    """$CARGO_TARGET_DIR (relative: from the repository root), then the repository's target/."""
    out = []
    if os.environ.get("CARGO_TARGET_DIR"):
        root = Path(os.environ["CARGO_TARGET_DIR"])
        out.append(root if root.is_absolute() else REPO_ROOT / root)
    if REPO_ROOT / "target" not in out:
        out.append(REPO_ROOT / "target")
    return out


def find_binary(name: str, profiles: Sequence[str] = ("debug",)) -> Optional[Path]:
    """<target dir>/<profile>/NAME, an executable file: the first target dir of
    ``target_dirs()`` with one, there the first of ``profiles``; None when not built."""
    for root in target_dirs():
        for prof in profiles:
            p = root / prof / name
            if p.is_file() and os.access(p, os.X_OK):
                return p
    return None


# ----------------------------------------------------------------------------------------
# DDS domains


class DomainPool:
    """The DDS domains ``domains`` (a range) of one suite. ``next()``: one from a counter
    and the pid (``stride``·pid + n, wrapped), so concurrent runs rarely collide; nothing is
    held. ``DomainLease(pool)``: one held exclusively by a lock file."""

    def __init__(self, domains: range, stride: int, lock_path: str = "/tmp/rpp_ros2_domain_{}.lock"):
        self.domains, self.stride, self.lock_path = domains, stride, lock_path
        self._counter = itertools.count()

    def start(self) -> int:
        return os.getpid() * self.stride + next(self._counter)

    def next(self) -> int:
        return self.domains[self.start() % len(self.domains)]


class DomainLease:
    """A domain of ``pool`` held exclusively (an flock on ``pool.lock_path``) while this
    object lives, so two runs on one machine (or two fixtures of one run) never share it;
    the scan starts at ``pool.start()`` and waits up to ``timeout`` s for a free one.
    Released by ``release()`` or at process exit."""

    def __init__(self, pool: DomainPool, timeout: float = 120.0):
        import fcntl
        self._fcntl = fcntl
        self._file = None
        doms = pool.domains
        start = pool.start()
        deadline = time.monotonic() + timeout
        while True:
            for k in range(len(doms)):
                d = doms[(start + k) % len(doms)]
                f = open(pool.lock_path.format(d), "a")
                try:
                    fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError:
                    f.close()
                    continue
                self.domain_id, self._file = d, f
                return
            if time.monotonic() > deadline:
                raise RuntimeError(f"no free ROS domain in {doms.start}..{doms.stop - 1} within {timeout} s")
            time.sleep(0.5)

    def release(self) -> None:
        if self._file is not None:
            self._fcntl.flock(self._file.fileno(), self._fcntl.LOCK_UN)
            self._file.close()
            self._file = None


# ----------------------------------------------------------------------------------------
# network namespaces


def netns_exec(ns: str, cmd: Sequence[object]) -> List[str]:
    """``cmd`` run inside network namespace ``ns``."""
    return ["ip", "netns", "exec", ns, *[str(c) for c in cmd]]


def netns_pids(ns: str) -> List[int]:
    r = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True, timeout=10)
    return [int(x) for x in r.stdout.split() if x.isdigit()] if r.returncode == 0 else []


def netns_delete(ns: str) -> None:
    """SIGKILL whatever still runs in ``ns`` (only our processes were started there), then
    ``ip netns delete`` it (bounded; no error when it is gone already)."""
    for pid in netns_pids(ns):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    subprocess.run(["ip", "netns", "delete", ns], capture_output=True, timeout=20)


# ----------------------------------------------------------------------------------------
# pytest reports (no pytest import here: the conftests wrap these)


def keep_phase_reports(item, call):
    """The body of a ``pytest_runtest_makereport`` hookwrapper: keeps each phase's report
    as ``item.rep_setup`` / ``rep_call`` / ``rep_teardown``. A conftest installs it with
    ``pytest_runtest_makereport = pytest.hookimpl(tryfirst=True, hookwrapper=True)(keep_phase_reports)``."""
    outcome = yield
    rep = outcome.get_result()
    setattr(item, f"rep_{rep.when}", rep)


def failed_so_far(node) -> bool:
    """Did the setup or the call of test ``node`` (``request.node``) fail? (Needs
    ``keep_phase_reports`` installed.)"""
    return any(getattr(getattr(node, f"rep_{w}", None), "failed", False) for w in ("setup", "call"))
