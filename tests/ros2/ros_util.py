"""Helpers of the real-ROS 2 suite (tests/ros2/): the ROS 2 Jazzy environment, the four
test configurations, network namespaces, process handling and CLI bookkeeping.

Everything here is bounded in time and cleans up after itself:

* ``ros_environment()`` — the environment of a sourced Jazzy (``env.sh`` of the bundle
  sourced once in bash, or the calling environment when Jazzy is already sourced), or
  ``None`` and the reason.
* ``Config`` — an RMW × discovery setup: ``localhost`` (ROS_AUTOMATIC_DISCOVERY_RANGE=
  LOCALHOST on the host) or ``netns`` (ROS 2 default discovery, no range / localhost-only
  / CYCLONEDDS_URI, inside a private network namespace — the only place default
  discovery is ever used, so no traffic leaves the machine).
* ``Netns`` — ``ip netns add``, loopback up, a veth pair with both ends inside, a
  multicast route; ``delete()`` at teardown (also from an atexit safety net).
* ``RosEnv`` — one configuration's world: env (RMW, a ROS domain of its own in 200..230
  held by a lock file, ROS_HOME/ROS_LOG_DIR in a tmp dir, a unique tag), optional netns. ``spawn()`` starts a background process in its own
  process group, ``run()`` runs one to completion (bounded), ``close()`` kills everything
  it started and every process still carrying its tag (a ros2 daemon, a launch child).
* ``CliResult`` — one finished command: rc, output, time, ``crash`` (negative rc = killed
  by a signal, or 128+N from a shell) and ``outcome``.
* ``repeat()`` — run a job N times, P at a time, collecting every outcome (a crash does
  not stop the run: the point is the crash *rate*); stops early only when a command
  hangs every time (timeouts, no success).
* ``REPORT`` — per (configuration, command) counts, printed by the conftest at the end
  of the session and written as JSON.

``Proc``, ``rc_text``, ``group_members``, the binary lookup (``profiles``,
``find_node_binary``), the domain lease and the namespace cleanup are those of
tests/pyutil/rpp_testutil.py, shared with tests/py (standard library only; its docstring
says what differed between the two suites' former copies); they are re-exported here, so
``ru.Proc`` etc. keep working.
"""
from __future__ import annotations

import atexit
import itertools
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

_PYUTIL = str(Path(__file__).resolve().parents[1] / "pyutil")
if _PYUTIL not in sys.path:
    sys.path.insert(0, _PYUTIL)
import rpp_testutil as rt  # noqa: E402
from rpp_testutil import (LAUNCH_SCRIPTS, REPO_ROOT, SIGNAL_NAMES, Proc, group_members,  # noqa: E402,F401
                          profiles, rc_text)

TESTS_ROS2 = Path(__file__).resolve().parent

# RPP_ROS2_FULL=1: the brief's full counts (20 CLI runs per command and configuration,
# the demo run in a network namespace too); the default fits CI's ~10 minutes
FULL = os.environ.get("RPP_ROS2_FULL", "") not in ("", "0")
FASTRTPS = "rmw_fastrtps_cpp"
CYCLONE = "rmw_cyclonedds_cpp"
TYPE_HASH_WARNING = "Failed to parse type hash"

# ----------------------------------------------------------------------------------------
# the ROS 2 environment


def _bundle_env_sh() -> Optional[Path]:
    for p in (os.environ.get("ROS2_ENV"), str(REPO_ROOT.parent / "shared" / "ros2-jazzy" / "env.sh")):
        if p and Path(p).is_file():
            return Path(p)
    return None


_env_cache: Dict[str, Tuple[Optional[Dict[str, str]], str]] = {}


def ros_environment() -> Tuple[Optional[Dict[str, str]], str]:
    """``(env, how)`` of a ROS 2 Jazzy: the bundle's env.sh sourced in bash, or the calling
    environment when Jazzy is already sourced; ``(None, reason)`` when there is none."""
    if "env" in _env_cache:
        return _env_cache["env"]
    sh = _bundle_env_sh()
    if sh is not None:
        try:
            out = subprocess.run(["bash", "-c", f'source "{sh}" >/dev/null && env -0'], capture_output=True,
                                 timeout=60, check=True).stdout
            env = dict(kv.split("=", 1) for kv in out.decode(errors="replace").split("\0") if "=" in kv)
            res: Tuple[Optional[Dict[str, str]], str] = (env, f"sourced {sh}")
        except (subprocess.SubprocessError, OSError) as e:
            res = (None, f"sourcing {sh} failed: {e}")
    elif os.environ.get("ROS_DISTRO") == "jazzy" and shutil.which("ros2"):
        res = (dict(os.environ), "the calling environment (ROS_DISTRO=jazzy, ros2 on PATH)")
    else:
        res = (None, "no ROS 2 Jazzy: neither ../shared/ros2-jazzy/env.sh (or $ROS2_ENV) nor a sourced "
                     "Jazzy (ROS_DISTRO=jazzy and ros2 on PATH)")
    _env_cache["env"] = res
    return res


def find_node_binary(name: str) -> Optional[Path]:
    """target/<profile>/NAME for the first profile of ``profiles()`` that has it
    ($CARGO_TARGET_DIR, else the repository's target/; see ``rpp_testutil.find_binary``)."""
    return rt.find_binary(name, profiles())


# ----------------------------------------------------------------------------------------
# configurations and domains


@dataclass(frozen=True)
class Config:
    rmw: str
    discovery: str          # "localhost" | "netns"

    @property
    def id(self) -> str:
        return f"{self.rmw.split('_')[1]}-{self.discovery}"

    @property
    def cyclone(self) -> bool:
        return self.rmw == CYCLONE


ALL_CONFIGS = [Config(FASTRTPS, "localhost"), Config(CYCLONE, "localhost"),
               Config(FASTRTPS, "netns"), Config(CYCLONE, "netns")]
LOCALHOST_CONFIGS = [c for c in ALL_CONFIGS if c.discovery == "localhost"]

# 200..230: Cyclone DDS refuses a governance document naming a domain above 230 ("Can not
# parse governance file", code 137: rclpy's secured node is never created), so a secured test
# on 231 or 232 failed under rmw_cyclonedds_cpp whatever the nodes did
DOMAINS = range(200, 231)           # tests/py: 100..199 (conftest), 200..229 (fault_util, no lock)
DOMAIN_POOL = rt.DomainPool(DOMAINS, stride=7)


class DomainLease(rt.DomainLease):
    """A ROS domain in 200..230 held exclusively (an flock on /tmp/rpp_ros2_domain_N.lock)
    while this object lives, so two runs of the suite on one machine (or two fixtures of
    one run) never share a domain. Released by ``release()`` or at process exit."""

    def __init__(self, timeout: float = 120.0):
        super().__init__(DOMAIN_POOL, timeout)


# ----------------------------------------------------------------------------------------
# network namespaces


class NetnsUnavailable(RuntimeError):
    pass


_live_netns: Dict[str, "Netns"] = {}
_netns_counter = itertools.count()


class Netns:
    """A private network namespace with lo up and a veth pair (both ends inside):
    10.213.0.1/24 on ``va``, 10.213.1.1/24 on ``vb``, multicast routed via ``va``."""

    def __init__(self, name: str):
        self.name = name

    @classmethod
    def create(cls) -> "Netns":
        if shutil.which("ip") is None:
            raise NetnsUnavailable("`ip` (iproute2) not found")
        name = f"rpp_t{os.getpid()}_{next(_netns_counter)}"
        r = subprocess.run(["ip", "netns", "add", name], capture_output=True, text=True, timeout=20)
        if r.returncode != 0:
            raise NetnsUnavailable(f"`ip netns add` not permitted here: {r.stderr.strip() or r.returncode}")
        ns = cls(name)
        _live_netns[name] = ns
        steps = [["link", "set", "lo", "up"],
                 ["link", "add", "va", "type", "veth", "peer", "name", "vb"],
                 ["addr", "add", "10.213.0.1/24", "dev", "va"],
                 ["addr", "add", "10.213.1.1/24", "dev", "vb"],
                 ["link", "set", "va", "up"],
                 ["link", "set", "vb", "up"],
                 ["route", "add", "224.0.0.0/4", "dev", "va"]]
        for s in steps:
            r = subprocess.run(["ip", "-n", name, *s], capture_output=True, text=True, timeout=20)
            if r.returncode != 0:
                ns.delete()
                raise NetnsUnavailable(f"`ip -n {name} {' '.join(s)}` failed: {r.stderr.strip()}")
        return ns

    def wrap(self, cmd: Sequence[str]) -> List[str]:
        return rt.netns_exec(self.name, cmd)

    def pids(self) -> List[int]:
        return rt.netns_pids(self.name)

    def delete(self) -> None:
        # whatever still runs in it is ours (only our processes were started there)
        rt.netns_delete(self.name)
        _live_netns.pop(self.name, None)


# ----------------------------------------------------------------------------------------
# processes

def is_crash(rc: Optional[int]) -> bool:
    """Killed by a signal (negative rc), or a shell's 128+N (e.g. 139 = SIGSEGV, 134 = SIGABRT)."""
    return rc is not None and (rc < 0 or rc in (128 + 4, 128 + 6, 128 + 7, 128 + 8, 128 + 11))


@dataclass
class CliResult:
    argv: List[str]
    rc: Optional[int]
    stdout: str
    stderr: str
    seconds: float
    timed_out: bool = False

    @property
    def crash(self) -> bool:
        return not self.timed_out and is_crash(self.rc)

    @property
    def output(self) -> str:
        return self.stdout + self.stderr

    def outcome(self, bad_output: Optional[str] = None) -> str:
        """"ok" | "crash:SIGSEGV" | "timeout" | "rc=N" | "bad-output"."""
        if self.timed_out:
            return "timeout"
        if self.crash:
            sig = -self.rc if self.rc < 0 else self.rc - 128
            return f"crash:{SIGNAL_NAMES.get(sig, sig)}"
        if self.rc != 0:
            return f"rc={self.rc}"
        return "bad-output" if bad_output else "ok"

    def describe(self, tail: int = 1500) -> str:
        def t(s: str) -> str:
            return s if len(s) <= tail else "…" + s[-tail:]
        state = "timed out" if self.timed_out else rc_text(self.rc)
        return (f"$ {' '.join(self.argv)}  [{state}, {self.seconds:.1f} s]\n--- stdout:\n{t(self.stdout)}"
                f"\n--- stderr:\n{t(self.stderr)}")


_all_envs: List["RosEnv"] = []
_tag_counter = itertools.count()


class RosEnv:
    """The environment of one configuration: every process is started through it, so the
    netns wrapping (default discovery) and the cleanup cannot be forgotten."""

    def __init__(self, base_env: Dict[str, str], cfg: Config, tmp_dir: Path, netns: Optional[Netns] = None):
        if cfg.discovery == "netns" and netns is None:
            raise ValueError("default discovery only inside a network namespace")
        self.lease = DomainLease()
        self.cfg, self.domain_id, self.netns = cfg, self.lease.domain_id, netns
        self.tmp = Path(tmp_dir)
        self.tmp.mkdir(parents=True, exist_ok=True)
        self.tag = f"rpp_ros2_{os.getpid()}_{next(_tag_counter)}"
        env = dict(base_env)
        for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY", "CYCLONEDDS_URI", "ROS_STATIC_PEERS",
                  "RPP_BUS_BACKEND", "FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE",
                  "ROS_DISCOVERY_SERVER"):
            env.pop(k, None)
        if cfg.discovery == "localhost":
            env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env.update({
            "RMW_IMPLEMENTATION": cfg.rmw,
            "ROS_DOMAIN_ID": str(self.domain_id),
            "ROS_HOME": str(self.tmp / "ros_home"),
            "ROS_LOG_DIR": str(self.tmp / "ros_log"),
            "RUST_LOG": "warn",
            "PYTHONUNBUFFERED": "1",
            "RPP_ROS2_TEST_TAG": self.tag,
        })
        self.env = env
        self.procs: List[Proc] = []
        self._count = itertools.count()
        self._lock = threading.Lock()
        _all_envs.append(self)

    def describe(self) -> str:
        where = f"netns {self.netns.name}, default discovery" if self.netns else "host, LOCALHOST"
        return f"{self.cfg.rmw}, domain {self.domain_id}, {where}"

    def argv(self, cmd: Sequence[object]) -> List[str]:
        cmd = [str(c) for c in cmd]
        return self.netns.wrap(cmd) if self.netns else cmd

    def _env(self, extra: Optional[Dict[str, Optional[str]]]) -> Dict[str, str]:
        env = dict(self.env)
        for k, v in (extra or {}).items():
            if v is None:
                env.pop(k, None)
            else:
                env[k] = v
        if self.cfg.discovery == "localhost":      # never let an override open the host network
            env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        return env

    def spawn(self, cmd: Sequence[object], name: Optional[str] = None,
              env: Optional[Dict[str, Optional[str]]] = None, cwd: Optional[os.PathLike] = None) -> Proc:
        with self._lock:
            i = next(self._count)
        p = rt.start_proc(self.argv(cmd), rt.proc_name(cmd, name), self.tmp, i, env=self._env(env), cwd=cwd,
                          width=3, log_tail=4000, stop_grace=5.0)
        with self._lock:
            self.procs.append(p)
        return p

    def run(self, cmd: Sequence[object], timeout: float = 20.0, env: Optional[Dict[str, Optional[str]]] = None,
            cwd: Optional[os.PathLike] = None) -> CliResult:
        """Run to completion in its own process group; on timeout the group is killed."""
        argv = self.argv(cmd)
        t0 = time.monotonic()
        popen = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                                 env=self._env(env), cwd=str(cwd or REPO_ROOT), start_new_session=True)
        timed_out = False
        try:
            out, err = popen.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            timed_out = True
            try:
                os.killpg(popen.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            out, err = popen.communicate(timeout=10)
        finally:
            try:                          # anything the command left behind in its group
                os.killpg(popen.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        return CliResult(argv, popen.returncode, out.decode(errors="replace"), err.decode(errors="replace"),
                         time.monotonic() - t0, timed_out)

    def ros2(self, *args: object, timeout: float = 20.0, **kw) -> CliResult:
        return self.run(["ros2", *args], timeout=timeout, **kw)

    def tagged_pids(self) -> List[int]:
        """Live processes carrying this environment's tag (started by us, directly or not)."""
        return rt.pids_with_env("RPP_ROS2_TEST_TAG", self.tag)

    def close(self) -> List[str]:
        """Stop every spawned process group (SIGINT, TERM, KILL) and kill leftover tagged
        processes; returns a note per process that had to be killed as a leftover."""
        notes = []
        for p in list(self.procs):
            p.stop(grace=3.0)
        for pid in self.tagged_pids():
            try:
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                os.kill(pid, signal.SIGKILL)
                notes.append(f"leftover pid {pid}: {cmd[:200]}")
            except (ProcessLookupError, OSError):
                pass
        self.lease.release()
        if self in _all_envs:
            _all_envs.remove(self)
        return notes


@atexit.register
def _safety_net() -> None:
    for e in list(_all_envs):
        try:
            e.close()
        except Exception:
            pass
    for ns in list(_live_netns.values()):
        try:
            ns.delete()
        except Exception:
            pass


# ----------------------------------------------------------------------------------------
# repeated CLI runs and the report


@dataclass
class Attempt:
    outcome: str
    results: List[CliResult]
    problem: Optional[str] = None          # what was wrong (output check) or None


@dataclass
class Tally:
    config: str
    label: str
    attempts: List[Attempt] = field(default_factory=list)
    planned: int = 0
    seconds: float = 0.0
    note: str = ""

    def counts(self) -> Dict[str, int]:
        out: Dict[str, int] = {}
        for a in self.attempts:
            out[a.outcome] = out.get(a.outcome, 0) + 1
        return out

    @property
    def runs(self) -> int:
        return len(self.attempts)

    @property
    def ok(self) -> int:
        return sum(1 for a in self.attempts if a.outcome == "ok")

    @property
    def crashes(self) -> int:
        return sum(1 for a in self.attempts if a.outcome.startswith("crash"))

    @property
    def processes(self) -> int:
        return sum(len(a.results) for a in self.attempts)

    def warnings(self, text: str = TYPE_HASH_WARNING) -> int:
        return sum(r.output.count(text) for a in self.attempts for r in a.results)

    def summary(self) -> str:
        c = ", ".join(f"{k} {v}" for k, v in sorted(self.counts().items()))
        skipped = self.planned - self.runs
        s = f"{self.label} [{self.config}]: {self.runs} runs ({c})"
        if skipped > 0:
            s += f", {skipped} not run ({self.note})"
        return s + f", {self.seconds:.0f} s"

    def first_failures(self, n: int = 2) -> str:
        out = []
        for a in self.attempts:
            if a.outcome != "ok" and len(out) < n:
                last = a.results[-1] if a.results else None
                out.append(f"[{a.outcome}] {a.problem or ''}\n{last.describe() if last else ''}")
        return "\n".join(out)

    def as_dict(self) -> dict:
        return {"config": self.config, "command": self.label, "planned": self.planned, "runs": self.runs,
                "counts": self.counts(), "crashes": self.crashes, "processes": self.processes,
                "type_hash_warnings": self.warnings(), "seconds": round(self.seconds, 1), "note": self.note,
                "failures": [f"[{a.outcome}] {a.problem or ''} " + (a.results[-1].describe(600) if a.results else "")
                             for a in self.attempts if a.outcome != "ok"][:3]}


REPORT: List[Tally] = []
EXTRA_REPORT: List[str] = []        # free-form lines (warning counts, hashes) for the summary


def repeat(config_id: str, label: str, job: Callable[[int], Attempt], n: int, parallel: int,
           hang_limit: int = 1) -> Tally:
    """Run ``job(i)`` for i in 0..n-1, ``parallel`` at a time; every attempt is kept (a
    crash does not stop the run). Stops starting new attempts only when ``hang_limit``
    attempts timed out before any succeeded: a command that hangs from the start would
    otherwise cost n/parallel × the timeout (the attempts in flight still finish)."""
    tally = Tally(config_id, label, planned=n)
    REPORT.append(tally)
    lock = threading.Lock()
    stop = threading.Event()
    t0 = time.monotonic()

    def one(i: int) -> None:
        if stop.is_set():
            return
        a = job(i)
        with lock:
            tally.attempts.append(a)
            timeouts = sum(1 for x in tally.attempts if x.outcome in ("timeout", "exit-hang"))
            if timeouts >= hang_limit and not any(x.outcome in ("ok", "slow-discovery") for x in tally.attempts):
                stop.set()
                tally.note = f"stopped after {timeouts} timeouts and no success"

    with ThreadPoolExecutor(max_workers=max(1, parallel)) as ex:
        list(ex.map(one, range(n)))
    tally.seconds = time.monotonic() - t0
    return tally


def single(result: CliResult, check: Optional[Callable[[CliResult], Optional[str]]] = None) -> Attempt:
    """An Attempt of one command; ``check(result)`` returns a problem text or None. A
    timeout after the complete expected output is "exit-hang" (stuck in its teardown)."""
    if result.timed_out and check is not None and (result.stdout or result.stderr) and check(result) is None:
        return Attempt("exit-hang", [result], "printed everything, then did not exit")
    problem = None
    if not result.timed_out and result.rc == 0 and check is not None:
        problem = check(result)
    return Attempt(result.outcome(problem), [result], problem)


def write_report(path: Path) -> None:
    data = {"tallies": [t.as_dict() for t in REPORT], "notes": EXTRA_REPORT}
    path.write_text(json.dumps(data, indent=1))


def format_report() -> List[str]:
    if not REPORT and not EXTRA_REPORT:
        return []
    lines = [] if not REPORT else [f"{'configuration':20} {'command':38} {'runs':>4} {'ok':>3} {'slow':>4} {'crash':>5} {'other':>5} "
             f"{'hash-warn':>9} {'s':>4}"]
    for t in REPORT:
        slow = t.counts().get("slow-discovery", 0)
        other = t.runs - t.ok - t.crashes - slow
        lines.append(f"{t.config:20} {t.label[:38]:38} {t.runs:>4} {t.ok:>3} {slow:>4} {t.crashes:>5} {other:>5} "
                     f"{t.warnings():>9} {t.seconds:>4.0f}")
        odd = {k: v for k, v in t.counts().items() if k not in ("ok", "slow-discovery")}
        if odd or t.note:
            lines.append(f"{'':20}   -> {odd}{'; ' + t.note if t.note else ''}")
    by_cfg: Dict[str, List[Tally]] = {}
    for t in REPORT:
        by_cfg.setdefault(t.config, []).append(t)
    for cfg, ts in by_cfg.items():
        procs = sum(t.processes for t in ts)
        crashes = sum(1 for t in ts for a in t.attempts for r in a.results if r.crash)
        rate = 100.0 * crashes / procs if procs else 0.0
        lines.append(f"{cfg}: {crashes} of {procs} CLI processes crashed ({rate:.0f} %)")
    lines.extend(EXTRA_REPORT)
    return lines


# ----------------------------------------------------------------------------------------
# parsing ros2cli output


def parse_topic_info(text: str) -> List[Dict[str, str]]:
    """Endpoint blocks of ``ros2 topic info -v``: dicts with node, namespace, type, hash, kind."""
    eps: List[Dict[str, str]] = []
    cur: Dict[str, str] = {}
    keys = {"Node name": "node", "Node namespace": "namespace", "Topic type": "type",
            "Topic type hash": "hash", "Endpoint type": "kind", "GID": "gid"}
    for line in text.splitlines():
        m = re.match(r"^(Node name|Node namespace|Topic type hash|Topic type|Endpoint type|GID): (.*)$", line.strip())
        if not m:
            continue
        k, v = keys[m.group(1)], m.group(2).strip()
        if k == "node" and cur:
            eps.append(cur)
            cur = {}
        cur[k] = v
    if cur:
        eps.append(cur)
    return eps


def wait_until(pred: Callable[[], object], timeout: float, what: str, poll: float = 0.2,
               on_fail: Optional[Callable[[], str]] = None) -> object:
    deadline = time.monotonic() + timeout
    while True:
        v = pred()
        if v:
            return v
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}"
                                 + (f"; {on_fail()}" if on_fail else ""))
        time.sleep(poll)


# ----------------------------------------------------------------------------------------
# the nodes


def wait_for_nodes(ros: RosEnv, names=("/rpp_controller", "/rpp_sim"), timeout: float = 30.0,
                   procs=()) -> None:
    """Poll ``ros2 node list`` until every name is listed (bounded)."""
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        for p in procs:
            assert p.poll() is None, f"{p.name} exited:\n{p.log()}"
        last = ros.ros2("node", "list", "--no-daemon", "--spin-time", "1.5", timeout=20)
        listed = set(last.stdout.split())
        if all(n in listed for n in names):
            return
    raise AssertionError(f"nodes {list(names)} not listed within {timeout} s ({ros.describe()}); last:\n"
                         f"{last.describe() if last else None}\n" + "\n".join(p.log() for p in procs))


def node_cmds(bins: Dict[str, Path], sim_args=(), ctl_args=()) -> Tuple[list, list]:
    sim = [str(bins["rpp_sim"]), "--ros-args", *sim_args]
    ctl = [str(bins["rpp_controller"]), "--ros-args", *ctl_args]
    return sim, ctl


def start_nodes(ros: RosEnv, bins: Dict[str, Path], sim_args=(), ctl_args=(), wait: bool = True,
                log: str = "info,rustdds=error,ros2_client=error"):
    """Start rpp_sim and rpp_controller in ``ros`` (own process groups); wait until listed."""
    sim_cmd, ctl_cmd = node_cmds(bins, sim_args, ctl_args)
    sim = ros.spawn(sim_cmd, name="rpp_sim", env={"RUST_LOG": log})
    ctl = ros.spawn(ctl_cmd, name="rpp_controller", env={"RUST_LOG": log})
    if wait:
        wait_for_nodes(ros, procs=(sim, ctl))
    return sim, ctl


def sourced_ws_env(base_env: Dict[str, str], ws: Path) -> Dict[str, str]:
    """base_env plus ``source WS/install/setup.bash`` (with set +u)."""
    out = subprocess.run(["bash", "-c", f'set +u; source "{ws}/install/setup.bash" >/dev/null 2>&1; env -0'],
                         capture_output=True, env=base_env, timeout=60, check=True).stdout
    return dict(kv.split("=", 1) for kv in out.decode(errors="replace").split("\0") if "=" in kv)
