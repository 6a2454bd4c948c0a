#!/usr/bin/env python3
"""Bus benchmark of the nodes (release build): the closed loop sim + controller over DDS
on loopback, for `--seconds` at each rate in `--rates`, then a lockstep run.

Reports per run: cycles, missed cycles (%), period jitter p50/p99/max, compute time,
state->command latency p50/p99 (from each state to the first command computed from it; cycles
that found no new state and held the last one: "held %"), controller peak RSS (VmHWM), the CPU of
each process (controller and sim: utime + stime from /proc/PID/stat over the steady part of the run,
after start-up and the setpoint, in % of one core) and its context switches per plant period
(all threads, and by thread name in the JSON: `*_switches_per_cycle`, `*_switches_by_thread`;
each wake-up of a thread is one; the CPU by thread name too: `*_cpu_by_thread`), and for lockstep the real-time factor (plant time / wall time).

With `--anchor`: the controller's CPU against a bare rclcpp node's, in the same run. Right after
the 1 kHz wall-clock runs (without 1000 in `--rates`: each round after a controller run at 1 kHz of its own),
`rpp_sim` at 1 kHz is answered by `rpp_anchor` (benches/rclcpp_anchor: one rclcpp node, one
joint_commands per joint_states, no timer) instead of the controller, once under each RMW of
`--anchor-rmws` (default rmw_fastrtps_cpp and rmw_cyclonedds_cpp), `--repeats` times, each
`--seconds` long and measured like the controller (CPU over the same steady part). The anchor is
built first with colcon against the ROS 2 bundle (`--ros2-env`, default ../shared/ros2-jazzy/env.sh;
benches/rclcpp_anchor/build.sh into `--anchor-build-dir`, rebuilt only when its sources change);
without a ROS 2 to build against the bench prints "anchor: skipped (<reason>)" and runs the rest.
Each anchor run checks that every state was answered (states received, commands sent, against
the sim's steps) and that the sim took the commands (its "commands resumed" / "no command" log).
`--domain-base B` (default 150) moves every run's ROS_DOMAIN_ID: rates B+i, lockstep B+9, the
anchor's controller run B+6 and its RMWs B+7, B+8, recorder pairs B+10.., phase pairs B+30..,
state-subscriber pairs B+40.., view pairs B+50.., browser pairs B+70..; the bench refuses a base
whose runs would go past 232, the last ROS 2 domain ID.

With `--phase-pairs N`: N pairs of 1 kHz runs with the controller's phase lock off and on
(`phase_lock.enabled`), for the state->command latency with and without it.
`--ctl-param NAME:=VALUE` (repeatable) passes a parameter to the controller in every run,
`--sim-param NAME:=VALUE` one to the plant (after the bench's own `realtime.priority`).

With `--recorder-pairs N`: N pairs of 1 kHz wall-clock runs, each pair once without and
once with `rpp_record` recording joint_states, joint_commands and controller_state (3
topics x 1 kHz) from the live nodes, so the loop's statistics with and without the
recorder come from one benchmark run; also the recorder's CPU (% of one core) and its
received/written/dropped counts. Runs alternate (A B A B ...) so drift of a shared
machine hits both sides; the table ends with the medians of each side.

With `--view-pairs N`: the same with `rpp_view` (the Foxglove relay) instead of the recorder,
with one Foxglove WebSocket client (tests/py/test_view.py's) subscribed to the same three
topics and reading everything; also the relay's CPU and the client's message rate.
With `--browser-pairs N`: the same with the Lichtblick web app (../shared/lichtblick-web, as
tests/browser runs it: headless chromium via Playwright) showing the shipped layout
(launch_scripts/foxglove_layout.json) from `rpp_view` at its default `--max-rate`; also the
browser's CPU (all its processes). Domains B+70...
With `--state-sub-pairs N`: N pairs of 1 kHz wall-clock runs, each once without and once with
one reliable subscriber on controller_state (benches/state_sub.py: Eclipse Cyclone DDS for
Python, depth 100, reading everything; started before the nodes), for the controller's CPU with
a client attached (controller_state is published every cycle by default); also the
subscriber's received rate. Domains B+40...

The floor: before and after each wall-clock run, `rpp_floor` (the controller's absolute-deadline
loop with nothing in it, same rate and priority) runs for `--floor-seconds` (default: half of
`--seconds` each, so the floor is exposed as long as the run to this VM's rare multi-ms stalls,
which decide the missed-cycle figures); every figure is printed beside the floor's (the mean of
the two) and as a ratio. With `--floor-during`, one more `rpp_floor` runs beside the
controller for its whole life ('floor∥'): a stall of the whole VM then lands in both at once,
so the missed cycles can be compared in the same seconds (its lateness includes what the nodes
do to it, so the lateness ratio stays against the floors before and after). `--repeats N`
runs each rate N times (floor, run, floor, run, ..., floor) and adds a row of medians: one
stall in one run, the controller's or a floor's, then moves neither side. `--load N` runs N CPU-bound
processes (`yes > /dev/null`) at normal priority during all of it, floors included.

With `--secure`: every node under SROS2 (ROS_SECURITY_ENABLE=true, Enforce) with a keystore
the bench makes (`ros2 security`, an allow-all enclave per domain): the cost of DDS Security.

Usage: python3 benches/bus_bench.py [--seconds 60] [--rates 1000,2000,5000] [--priority 0] [--secure]
       [--floor-seconds SECONDS/2] [--floor-during] [--repeats 1] [--load 0]
       [--lockstep-seconds 20] [--recorder-pairs 0] [--view-pairs 0] [--browser-pairs 0] [--state-sub-pairs 0]
       [--bin-dir target/release]
       [--anchor] [--anchor-rmws rmw_fastrtps_cpp,rmw_cyclonedds_cpp] [--anchor-build-dir out/rclcpp_anchor_ws]
       [--ros2-env ../shared/ros2-jazzy/env.sh] [--domain-base 150] [--json out.json]
"""
import argparse
import json
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from procstat import CLK_TCK, by_name, cpu_ticks, parse_stat, thread_switches, thread_ticks, vm_hwm_kb

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "launch_scripts"))

SUB_LINE = re.compile(r"state_sub: received (\d+) in ([\d.]+) s")
FLOOR = re.compile(r"floor summary: (\d+) cycles at ([\d.]+) Hz, missed (\d+) \(([\d.]+) %\); lateness p50 ([\d.]+) µs "
                   r"p99 ([\d.]+) µs p99.9 ([\d.]+) µs max ([\d.]+) µs")


def floor(bin_dir, rate, seconds, priority):
    """One rpp_floor run: {missed_pct, lateness_p50_us, lateness_p99_us, lateness_max_us} (or {})."""
    if seconds <= 0:
        return {}
    r = subprocess.run([str(bin_dir / "rpp_floor"), "--rate", str(rate), "--seconds", str(seconds), "--priority",
                        str(priority)], capture_output=True, text=True, timeout=seconds + 30)
    f = parse_floor(r.stdout)
    if not f:
        print(f"rpp_floor failed: {r.stdout} {r.stderr}", file=sys.stderr)
    return f


def parse_floor(text):
    """rpp_floor's summary line: {missed_pct, lateness_p50_us, lateness_p99_us, lateness_max_us} (or {})."""
    m = FLOOR.search(text)
    if not m:
        return {}
    g = [float(x) for x in m.groups()]
    return {"missed_pct": g[3], "lateness_p50_us": g[4], "lateness_p99_us": g[5], "lateness_max_us": g[7]}


def floors_mean(a, b):
    return {k: (a[k] + b[k]) / 2 for k in a if k in b}


SUMMARY = re.compile(
    r"loop summary: (\d+) cycles at ([\d.]+) Hz, missed (\d+) \(([\d.]+) %\), stale (\d+), saturated (\d+), dropped (\d+); "
    r"jitter p50 ([\d.]+) µs p99 ([\d.]+) µs max ([\d.]+) µs; compute p50 ([\d.]+) µs p99 ([\d.]+) µs; "
    r"latency p50 ([\d.]+) µs p99 ([\d.]+) µs max ([\d.]+) µs(?:; held (\d+) \(([\d.]+) %\))?")


RECORDED = ("joint_states", "joint_commands", "rpp_controller/controller_state")


def switches_by_thread(pid):
    """{thread name: voluntary + involuntary context switches} of `pid`, summed over the threads
    of one name; {} when it is gone. Every wake-up of a thread is a switch, and on this VM each
    costs ≈ 25 µs of CPU (docs/speed.md), so per cycle it says where a node's CPU goes."""
    return by_name(thread_switches(pid))


def ticks_by_thread(pid):
    """{thread name: utime + stime in clock ticks} of `pid`, summed over the threads of one name;
    {} when it is gone: where a node's CPU goes, thread by thread."""
    return by_name(thread_ticks(pid))


def cpu_pct_by_thread(a, b, dt):
    """{thread: % of one core} between two `ticks_by_thread` readings `dt` s apart (threads
    under 0.1 % left out)."""
    per = {k: round(100.0 * (b[k] - a.get(k, 0)) / CLK_TCK / dt, 1) for k in b}
    return {k: v for k, v in per.items() if v >= 0.1}


def switches_per_cycle(a, b, dt, rate):
    """(total, {thread: per cycle}) between two `switches_by_thread` readings `dt` s apart."""
    per = {k: round((b[k] - a.get(k, 0)) / dt / rate, 2) for k in b if (b[k] - a.get(k, 0)) / dt / rate >= 0.05}
    return round(sum(per.values()), 2), per


class ViewClient:
    """rpp_view plus one client: a Foxglove client reading RECORDED (in a thread of this
    process), or with `browser` the Lichtblick web app (../shared/lichtblick-web) in headless
    chromium with the shipped layout (launch_scripts/foxglove_layout.json), as
    tests/browser does. rpp_view runs with its defaults (`--max-rate` 60 Hz) in both."""

    def __init__(self, bin_dir, env, port, browser=False):
        self.port = port
        self.browser = browser
        self.proc = subprocess.Popen([str(bin_dir / "rpp_view"), "--port", str(port)], env=env,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                                     start_new_session=True)
        self.n = 0
        self.cl = None
        self.stop = None
        self.th = None
        self.pw = self.br = self.http = self.page = None
        self.tmp = None
        self.relayed = None

    def connect(self):
        if self.browser:
            return self._open_browser()
        import threading
        sys.path.insert(0, str(REPO / "tests" / "py"))
        from test_view import FoxgloveClient
        deadline = time.monotonic() + 10
        while True:
            try:
                self.cl = FoxgloveClient(f"ws://127.0.0.1:{self.port}")
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        topics = ["/" + t for t in RECORDED]
        self.cl.wait_topics(topics, 10)
        for t in topics:
            self.cl.subscribe(t)
        self.stop = threading.Event()

        def reader():
            while not self.stop.is_set():
                f = self.cl.recv(0.2)
                if f and f[0] == "data":
                    self.n += 1
        self.th = threading.Thread(target=reader, daemon=True)
        self.th.start()

    def _open_browser(self):
        """Lichtblick connected to this rpp_view with the shipped layout; returns when its
        positions plot has drawn (the app is subscribed and drawing)."""
        sys.path.insert(0, str(REPO / "tests" / "browser"))
        import lichtblick_util as u
        why = u.missing_reason()
        if why:
            raise RuntimeError(f"--browser-pairs: {why}")
        from playwright.sync_api import sync_playwright
        self.tmp = Path(tempfile.mkdtemp(prefix="bus_bench_browser_"))
        shutil.copy(u.LAYOUT, self.tmp / "layout.json")
        self.http = u.HttpServer(u.app_dir(), self.tmp)
        self.pw = sync_playwright().start()
        self.br = u.launch_browser(self.pw)
        self.page = u.new_page(self.br)
        url = u.app_url(self.http.base, f"ws://127.0.0.1:{self.port}", f"{self.http.base}/rpp/layout.json")
        self.page.goto(url, timeout=60_000, wait_until="load")
        # connected: the app bar names the data source; then a few seconds for the panels to subscribe
        self.page.get_by_text("rpp_view").first.wait_for(timeout=60_000)
        time.sleep(5.0)

    def browser_ticks(self):
        """utime + stime of the browser's processes (every descendant of the Playwright driver)."""
        if not self.pw:
            return None
        me = os.getpid()
        kids = {}
        for d in Path("/proc").iterdir():
            if d.name.isdigit():
                try:
                    fields = parse_stat((d / "stat").read_text())[1]
                except OSError:
                    continue
                kids.setdefault(int(fields[1]), []).append(int(d.name))
        total, todo = 0, list(kids.get(me, []))
        while todo:
            pid = todo.pop()
            t = cpu_ticks(pid)
            total += t or 0
            todo += kids.get(pid, [])
        return total

    def close(self):
        if self.stop:
            self.stop.set()
            self.th.join(5)
            self.cl.close()
        for f in (lambda: self.br.close(), lambda: self.pw.stop(), lambda: self.http.close()):
            try:
                f()
            except Exception:  # noqa: BLE001 - teardown goes on
                pass
        if self.tmp:
            shutil.rmtree(self.tmp, ignore_errors=True)
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                out = self.proc.communicate(timeout=10)[0]
                m = re.findall(r"\(relayed (\d+)\)", out or "")
                self.relayed = sum(int(x) for x in m) if m else None
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)


# --secure: where the bench's keystores go (one per domain, each with an allow-all enclave
# /bench<domain>)
SECURE = {"keystore": None, "enclaves": set()}


def secure_env(domain):
    """SROS2 environment for the nodes of a run on `domain` (`--secure`), making the domain's
    enclave on first use with the ROS 2 bundle's `ros2 security` (permissions are per domain)."""
    if SECURE["keystore"] is None:
        return {}
    # governance and permissions both name the domain: a keystore per domain
    ks = SECURE["keystore"] / f"domain{domain}"
    enclave = f"/bench{domain}"
    if enclave not in SECURE["enclaves"]:
        env_sh = REPO.parent / "shared" / "ros2-jazzy" / "env.sh"
        src = f'source "{env_sh}" >/dev/null 2>&1;' if env_sh.is_file() else ""
        cmd = (f'{src} export ROS_DOMAIN_ID={domain}; ros2 security create_keystore "{ks}" >/dev/null && '
               f'ros2 security create_enclave "{ks}" {enclave} >/dev/null')
        subprocess.run(["bash", "-c", cmd], check=True, stderr=subprocess.DEVNULL, timeout=120)
        SECURE["enclaves"].add(enclave)
    return {"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_STRATEGY": "Enforce", "ROS_SECURITY_KEYSTORE": str(ks),
            "ROS_SECURITY_ENCLAVE_OVERRIDE": enclave}


# the sim's "commands resumed" (info) and "no command for" (warn) lines: did it take the commands;
# its lifecycle lines (info): when its plant started publishing (configuring → inactive)
SIM_LOG = "warn,rustdds=off,ros2_client=off,rpp_control::node::sim=info,rpp_control::ros::lifecycle_services=info"
SIM_LOG_TIME = re.compile(r"^(\d{4}-\d\d-\d\dT[\d:.]+)Z\s+INFO .*?(configuring → inactive|commands resumed)", re.M)


def sim_first_command_ms(out_sim):
    """ms from the sim's plant starting (configuring → inactive) to its first command (commands
    resumed), from the timestamps of its log; None without both lines."""
    from datetime import datetime
    t = {}
    for m in SIM_LOG_TIME.finditer(out_sim):
        t.setdefault(m.group(2), datetime.fromisoformat(m.group(1)))
    if len(t) < 2:
        return None
    return round((t["commands resumed"] - t["configuring → inactive"]).total_seconds() * 1000, 1)


# rpp_anchor's line at exit
ANCHOR_LINE = re.compile(r"rpp_anchor: (\S+): received (\d+) states, sent (\d+) commands, skipped (\d+)")


# `--sim-param`s, as -p pairs (set by main)
SIM_EXTRA: list = []

def floor_med(runs, key):
    """The median of ``key`` of the floors run beside ``runs`` (``--floor-during``)."""
    v = [r["floor_during"][key] for r in runs if r.get("floor_during") and key in r["floor_during"]]
    return statistics.median(v) if v else float("nan")


def run(bin_dir, rate, seconds, priority, sim_time, domain, extra_ctl=(), record=False, view=False,
        floor_during=False, anchor=None, state_sub=False):
    """One run of the sim with the controller; with `anchor` = {"exe", "rmw", "env"} (the ROS 2
    bundle's environment), with rpp_anchor under that RMW instead (wall clock, no setpoint)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               RUST_LOG="warn,rustdds=off,ros2_client=off", **secure_env(domain))
    sim_env = dict(env, RUST_LOG=SIM_LOG)
    rec = rec_dir = rec_log = ctl = sim = fl = None
    if record:
        rec_dir = Path(tempfile.mkdtemp(prefix="bus_bench_rec_"))
        rec_log = open(rec_dir / "rpp_record.log", "w+")
        # started first, so it has matched the publishers before they publish
        rec = subprocess.Popen([str(bin_dir / "rpp_record"), *RECORDED, "-o", str(rec_dir / "bag")], stdout=rec_log,
                               stderr=subprocess.STDOUT, text=True, env=env, start_new_session=True)
    viewer = sub = None
    if state_sub:
        # started first, so it has matched the controller's writer before it publishes
        sub = subprocess.Popen([sys.executable, str(REPO / "benches" / "state_sub.py"), str(domain)],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                               start_new_session=True)
    try:
        viewer = ViewClient(bin_dir, env, 8790 + domain % 100, browser=view == "browser") if view else None
        common = ["--ros-args", "-p", f"rate_hz:={float(rate)}", "-p", f"use_sim_time:={'true' if sim_time else 'false'}"]
        if anchor:
            # the anchor in the bundle's environment, under its RMW; the rest of the run's (domain,
            # discovery range, security) on top
            a_env = dict(anchor["env"], **{k: v for k, v in env.items() if k.startswith("ROS_")},
                         RMW_IMPLEMENTATION=anchor["rmw"])
            ctl = subprocess.Popen([str(anchor["exe"])], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                   env=a_env, start_new_session=True)
        else:
            ctl = subprocess.Popen([str(bin_dir / "rpp_controller"), *common, "-p", f"realtime.priority:={priority}",
                                    *extra_ctl], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                                   start_new_session=True)
        # the floor beside the controller, for as long as the controller's statistics run (its
        # whole life): a stall of the whole VM hits both at the same moment
        fl = subprocess.Popen([str(bin_dir / "rpp_floor"), "--rate", str(rate), "--seconds", str(seconds + 1.0),
                               "--priority", str(priority)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              start_new_session=True) if floor_during and not sim_time else None
        time.sleep(1.0)
        if sim_time:
            # the setpoint first, then the plant (lockstep starts with the first state)
            subprocess.run([sys.executable, str(REPO / "launch_scripts" / "send_setpoint.py"), "--joints",
                            "theta1=10deg,d2=0.5,d3=1.0", "--topic", "--no-watch", "--timeout", "5"], env=env, capture_output=True)
        sim = subprocess.Popen([str(bin_dir / "rpp_sim"), *common, "-p", f"realtime.priority:={priority}", *SIM_EXTRA], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               env=sim_env, start_new_session=True)
        t0 = time.monotonic()
        if not sim_time:
            time.sleep(1.0)
        if not sim_time and not anchor:
            subprocess.run([sys.executable, str(REPO / "launch_scripts" / "send_setpoint.py"), "--joints",
                            "theta1=10deg,d2=0.5,d3=1.0", "--topic", "--no-watch", "--timeout", "5"], env=env, capture_output=True)
        if viewer:
            viewer.connect()
            rec = viewer.proc       # its CPU is measured like the recorder's
        # the recorder's (or relay's) CPU over the steady part (after start-up and the setpoint)
        if sub:
            rec = sub               # its CPU is measured like the recorder's
        rc0, rt0 = (cpu_ticks(rec.pid), time.monotonic()) if rec else (None, None)
        bt0 = viewer.browser_ticks() if viewer else None
        # the controller's and the plant's CPU over the same steady part
        nodes0 = (cpu_ticks(ctl.pid), cpu_ticks(sim.pid), time.monotonic())
        sw0 = (switches_by_thread(ctl.pid), switches_by_thread(sim.pid))
        th0 = (ticks_by_thread(ctl.pid), ticks_by_thread(sim.pid))
        n0 = viewer.n if viewer else 0
        time.sleep(max(0.0, seconds - (time.monotonic() - t0)))
        rss = vm_hwm_kb(ctl.pid)
        wall = time.monotonic() - t0
        rc1, rt1 = (cpu_ticks(rec.pid), time.monotonic()) if rec else (None, None)
        bt1 = viewer.browser_ticks() if viewer else None
        nodes1 = (cpu_ticks(ctl.pid), cpu_ticks(sim.pid), time.monotonic())
        sw1 = (switches_by_thread(ctl.pid), switches_by_thread(sim.pid))
        th1 = (ticks_by_thread(ctl.pid), ticks_by_thread(sim.pid))
        n1 = viewer.n if viewer else 0
        for p in (ctl, sim):
            os.killpg(p.pid, signal.SIGINT)
        out_ctl = ctl.communicate(timeout=10)[0]
        out_sim = sim.communicate(timeout=10)[0]
        out_fl = fl.communicate(timeout=30)[0] if fl else ""
        rec_line = sub_line = None
        if viewer:
            viewer.close()
        elif sub:
            os.killpg(sub.pid, signal.SIGINT)
            sub_line = SUB_LINE.search(sub.communicate(timeout=30)[0])
        elif rec:
            os.killpg(rec.pid, signal.SIGINT)
            rec.wait(timeout=30)
            rec_log.seek(0)
            lines = [ln for ln in rec_log.read().splitlines() if ln.startswith("rpp_record:")]
            rec_line = lines[-1] if lines else None
    finally:
        for p in (ctl, sim, rec, fl, sub, viewer.proc if viewer else None):
            if p is not None and p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(5)
        if rec_dir:
            rec_log.close()
            shutil.rmtree(rec_dir, ignore_errors=True)
    m = SUMMARY.search(out_ctl)
    res = {"rate_hz": rate, "seconds": round(wall, 1), "sim_time": sim_time, "priority": priority, "rss_mb": rss / 1024 if rss else None,
           "recorder": bool(record), "view": view or False, "state_sub": bool(state_sub),
           "secure": SECURE["keystore"] is not None}
    if anchor:
        res.update(node="rpp_anchor", rmw=anchor["rmw"])
    # no CPU figure from a window under 1 s (10 ms ticks; a short run whose setpoint took its time)
    if None not in nodes0 + nodes1 and nodes1[2] - nodes0[2] >= 1.0:
        dt = nodes1[2] - nodes0[2]
        res["cpu_window_s"] = round(dt, 2)
        res["anchor_cpu_pct" if anchor else "controller_cpu_pct"] = round(100.0 * (nodes1[0] - nodes0[0]) / CLK_TCK / dt, 1)
        res["sim_cpu_pct"] = round(100.0 * (nodes1[1] - nodes0[1]) / CLK_TCK / dt, 1)
        # context switches per cycle of the plant's rate, in total and by thread
        who = "anchor" if anchor else "controller"
        (res[f"{who}_switches_per_cycle"], res[f"{who}_switches_by_thread"]) = switches_per_cycle(sw0[0], sw1[0], dt, rate)
        (res["sim_switches_per_cycle"], res["sim_switches_by_thread"]) = switches_per_cycle(sw0[1], sw1[1], dt, rate)
        res[f"{who}_cpu_by_thread"] = cpu_pct_by_thread(th0[0], th1[0], dt)
        res["sim_cpu_by_thread"] = cpu_pct_by_thread(th0[1], th1[1], dt)
    res["sim_commands_resumed"] = out_sim.count("commands resumed")
    res["sim_command_timeouts"] = out_sim.count("no command for")
    first = sim_first_command_ms(out_sim)
    if first is not None and not sim_time:
        res["sim_first_command_ms"] = first
    if anchor:
        am = ANCHOR_LINE.search(out_ctl)
        if am:
            res.update(anchor_rmw_reported=am.group(1), anchor_received=int(am.group(2)), anchor_sent=int(am.group(3)),
                       anchor_skipped=int(am.group(4)))
        else:
            print(f"rpp_anchor ({anchor['rmw']}) printed no counts: {out_ctl[-2000:]}", file=sys.stderr)
    if viewer and rc0 is not None and rc1 is not None and rt1 > rt0:
        res["view_cpu_pct"] = round(100.0 * (rc1 - rc0) / CLK_TCK / (rt1 - rt0), 2)
        if viewer.browser:
            if bt0 is not None and bt1 is not None:
                res["browser_cpu_pct"] = round(100.0 * (bt1 - bt0) / CLK_TCK / (rt1 - rt0), 1)
            if viewer.relayed is not None:
                res["view_relayed"] = viewer.relayed
        else:
            res["view_client_msg_s"] = round((n1 - n0) / (rt1 - rt0))
    elif sub:
        if rc0 is not None and rc1 is not None and rt1 > rt0:
            res["state_sub_cpu_pct"] = round(100.0 * (rc1 - rc0) / CLK_TCK / (rt1 - rt0), 1)
        if sub_line and float(sub_line.group(2)) > 0:
            res["state_sub_received"] = int(sub_line.group(1))
            res["state_sub_msg_s"] = round(int(sub_line.group(1)) / float(sub_line.group(2)))
    elif rec:
        if rc0 is not None and rc1 is not None and rt1 > rt0:
            res["recorder_cpu_pct"] = round(100.0 * (rc1 - rc0) / CLK_TCK / (rt1 - rt0), 2)
        if rec_line:
            res.update({f"recorder_{k}": int(v) for k, v in re.findall(r"(received|written|dropped): (\d+)", rec_line)})
    if m:
        g = [float(x) if x is not None else float("nan") for x in m.groups()]
        res.update(cycles=int(g[0]), missed=int(g[2]), missed_pct=g[3], stale=int(g[4]), jitter_p50_us=g[7], jitter_p99_us=g[8],
                   jitter_max_us=g[9], compute_p50_us=g[10], compute_p99_us=g[11], latency_p50_us=g[12], latency_p99_us=g[13],
                   latency_max_us=g[14], held_pct=g[16])
    if fl:
        res["floor_during"] = parse_floor(out_fl)
        if not res["floor_during"]:
            print(f"rpp_floor (during) failed: {out_fl}", file=sys.stderr)
    sm = re.search(r"stopped after (\d+) steps \(([\d.]+) s of plant time\)", out_sim)
    if sm:
        res["plant_time_s"] = float(sm.group(2))
        res["real_time_factor"] = float(sm.group(2)) / wall
        res["sim_steps"] = int(sm.group(1))
        if "anchor_sent" in res and res["sim_steps"]:
            # states answered: the anchor starts first and stops with the sim; the states the sim
            # published before the first command came back (discovery: its writer had not matched
            # the anchor yet) are unanswered by construction, the rest should all be answered
            res["answered_pct"] = round(100.0 * res["anchor_sent"] / res["sim_steps"], 3)
            res["unanswered"] = res["sim_steps"] - res["anchor_sent"]
            if "sim_first_command_ms" in res:
                res["unanswered_after_first"] = res["unanswered"] - round(res["sim_first_command_ms"] * rate / 1000)
    if sim_time and res.get("real_time_factor"):
        # lockstep: a cycle is a plant step, rate × the real-time factor of them a second
        f = res["real_time_factor"]
        for k in [k for k in res if k.endswith("_switches_per_cycle")]:
            res[k] = round(res[k] / f, 2)
        for k in [k for k in res if k.endswith("_switches_by_thread")]:
            res[k] = {t: round(v / f, 2) for t, v in res[k].items()}
    return res


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60)
    ap.add_argument("--rates", default="1000,2000,5000")
    ap.add_argument("--priority", type=int, default=0,
                    help="realtime.priority of the controller's and the plant's loops (0 = off; their realtime.io_priority "
                         "is automatic: priority - 10)")
    ap.add_argument("--lockstep-seconds", type=float, default=20)
    ap.add_argument("--recorder-pairs", type=int, default=0,
                    help="pairs of 1 kHz runs without/with rpp_record (0 = none)")
    ap.add_argument("--view-pairs", type=int, default=0,
                    help="pairs of 1 kHz runs without/with rpp_view and one Foxglove client (0 = none)")
    ap.add_argument("--browser-pairs", type=int, default=0,
                    help="pairs of 1 kHz runs without/with rpp_view and Lichtblick in headless chromium (shipped layout)")
    ap.add_argument("--state-sub-pairs", type=int, default=0,
                    help="pairs of 1 kHz runs without/with one reliable controller_state subscriber")
    ap.add_argument("--phase-pairs", type=int, default=0,
                    help="pairs of 1 kHz runs with phase_lock.enabled false/true (0 = none)")
    ap.add_argument("--ctl-param", action="append", default=[], metavar="NAME:=VALUE",
                    help="extra controller parameter for every run (repeatable)")
    ap.add_argument("--sim-param", action="append", default=[], metavar="NAME:=VALUE",
                    help="extra rpp_sim parameter for every run (repeatable)")
    ap.add_argument("--floor-seconds", type=float, default=None,
                    help="rpp_floor before and after each wall-clock run (0 = no floor; default: half of "
                         "--seconds each, so the floor is measured as long as the run)")
    ap.add_argument("--floor-during", action="store_true",
                    help="also run rpp_floor beside the controller during each wall-clock run (same rate and "
                         "priority, the controller's whole life): missed cycles from stalls of the whole VM then "
                         "show in both; its figures are printed as 'floor∥'")
    ap.add_argument("--repeats", type=int, default=1,
                    help="runs at each rate (and lockstep), floors shared between neighbours; with more than one "
                         "a 'median' row per rate gives the medians of the runs and of all their floors")
    ap.add_argument("--load", type=int, default=0, help="CPU-bound processes at normal priority during the bench")
    ap.add_argument("--bin-dir", default=str(REPO / "target" / "release"))
    ap.add_argument("--secure", action="store_true",
                    help="run the nodes under SROS2 (DDS Security, Enforce) with a keystore made for the bench")
    ap.add_argument("--anchor", action="store_true",
                    help="also run rpp_sim at 1 kHz with rpp_anchor (a bare rclcpp node, benches/rclcpp_anchor) "
                         "instead of the controller, under each of --anchor-rmws: the CPU of both side by side")
    ap.add_argument("--anchor-rmws", default="rmw_fastrtps_cpp,rmw_cyclonedds_cpp")
    ap.add_argument("--anchor-build-dir", default=str(REPO / "out" / "rclcpp_anchor_ws"),
                    help="colcon workspace of the anchor (benches/rclcpp_anchor/build.sh OUT_DIR; cached)")
    ap.add_argument("--ros2-env", default=str(REPO.parent / "shared" / "ros2-jazzy" / "env.sh"),
                    help="the ROS 2 environment script the anchor is built and run with")
    ap.add_argument("--domain-base", type=int, default=150,
                    help="ROS_DOMAIN_ID of the first rate's run; every other run's moves with it")
    ap.add_argument("--json")
    a = ap.parse_args()
    top = highest_domain(a)
    if a.domain_base < 0 or top > MAX_DOMAIN_ID:
        ap.error(f"--domain-base {a.domain_base}: this bench's runs would use ROS_DOMAIN_IDs up to {top}; "
                 f"ROS 2 domain IDs are 0..{MAX_DOMAIN_ID} (the nodes refuse the rest)")
    if a.secure:
        SECURE["keystore"] = Path(tempfile.mkdtemp(prefix="bus_bench_ks_"))
    if a.floor_seconds is None:
        a.floor_seconds = a.seconds / 2
    bin_dir = Path(a.bin_dir)
    hogs = [subprocess.Popen(["yes"], stdout=subprocess.DEVNULL, start_new_session=True) for _ in range(a.load)]
    try:
        bench(a, bin_dir)
    finally:
        for h in hogs:
            h.kill()
            h.wait(5)


MAX_DOMAIN_ID = 232   # the largest ROS 2 domain ID whose RTPS ports fit (ROS 2 docs, "The ROS_DOMAIN_ID")


def highest_domain(a) -> int:
    """The largest ROS_DOMAIN_ID the runs `a` asks for use (the offsets of the module's text)."""
    n_rates = len([x for x in a.rates.split(",") if x])
    used = [n_rates - 1] if n_rates else [0]
    if a.anchor:
        used.append(8)
    if a.lockstep_seconds > 0:
        used.append(9)
    for first, pairs in ((10, a.recorder_pairs), (30, a.phase_pairs), (40, a.state_sub_pairs),
                         (50, a.view_pairs), (70, a.browser_pairs)):
        if pairs > 0:
            used.append(first + 2 * pairs - 1)
    return a.domain_base + max(used)


def med_dict(ds):
    """Per key, the median over the dicts that have it (numbers only)."""
    keys = {k for d in ds for k, v in d.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
    return {k: statistics.median(d[k] for d in ds if k in d) for k in sorted(keys)}


def median_row(runs, floors):
    """The medians of `runs` (and of every floor around them) as one more row."""
    row = med_dict(runs)
    row.update(rate_hz=runs[0]["rate_hz"], sim_time=runs[0]["sim_time"], median_of=len(runs))
    fl = [f for f in floors if f]
    if fl:
        row["floor"] = med_dict(fl)
    during = [r["floor_during"] for r in runs if r.get("floor_during")]
    if during:
        row["floor_during"] = med_dict(during)
    return row


def rate_runs(a, bin_dir, rate, domain, extra):
    """`--repeats` wall-clock runs at `rate`, each between two floors (floor, run, floor, run, floor:
    a floor serves the runs on both sides), and, with more than one, their medians."""
    floors = [floor(bin_dir, rate, a.floor_seconds, a.priority)]
    runs = []
    for _ in range(a.repeats):
        res = run(bin_dir, rate, a.seconds, a.priority, False, domain, extra, floor_during=a.floor_during)
        floors.append(floor(bin_dir, rate, a.floor_seconds, a.priority))
        f0, f1 = floors[-2], floors[-1]
        if f0 and f1:
            res.update(floor=floors_mean(f0, f1), floor_before=f0, floor_after=f1)
        res["load"] = a.load
        runs.append(res)
        print(json.dumps(res), flush=True)
    return runs + ([median_row(runs, floors)] if len(runs) > 1 else [])


def prepare_anchor(a):
    """Build rpp_anchor (cached) and read the ROS 2 bundle's environment: ({"exe", "env", "rmws"}, None),
    or (None, the reason it cannot run)."""
    env_sh = Path(a.ros2_env)
    if not env_sh.is_file():
        return None, f"no ROS 2: {env_sh} not found"
    build = REPO / "benches" / "rclcpp_anchor" / "build.sh"
    t = time.monotonic()
    try:
        r = subprocess.run(["bash", str(build), a.anchor_build_dir], capture_output=True, text=True, timeout=900,
                           env=dict(os.environ, ROS2_JAZZY_ENV=str(env_sh)))
    except subprocess.TimeoutExpired:
        return None, "colcon build of benches/rclcpp_anchor timed out"
    if r.returncode != 0:
        why = r.stderr.strip().splitlines()
        return None, (why[0] if r.returncode == 2 and why else
                      f"colcon build of benches/rclcpp_anchor failed (exit {r.returncode}): " + " | ".join(why[-5:]))
    exe = Path(r.stdout.strip().splitlines()[-1])
    print(f"anchor: {exe} ({r.stderr.strip().splitlines()[-1] if r.stderr.strip() else 'ok'}; "
          f"{time.monotonic() - t:.1f} s)", flush=True)
    # the bundle's environment, as env.sh makes it, for the anchor's processes
    e = subprocess.run(["bash", "-c", f'source "{env_sh}" >/dev/null && env -0'], capture_output=True, check=True,
                       timeout=60, env={k: v for k, v in os.environ.items() if k != "RMW_IMPLEMENTATION"})
    ros_env = dict(kv.split("=", 1) for kv in e.stdout.decode().split("\0") if "=" in kv)
    lib = Path(ros_env.get("ROS2_JAZZY_ROOT", env_sh.parent)) / "ros" / "lib"
    rmws, missing = [], []
    for rmw in (x for x in a.anchor_rmws.split(",") if x):
        (rmws if (lib / f"lib{rmw}.so").is_file() else missing).append(rmw)
    for rmw in missing:
        print(f"anchor {rmw}: skipped (no {lib / f'lib{rmw}.so'})", flush=True)
    if not rmws:
        return None, "none of the RMWs of --anchor-rmws is in the bundle"
    # the anchor's ROS logs beside its build, not in ~/.ros
    ros_env.setdefault("ROS_LOG_DIR", str(Path(a.anchor_build_dir) / "ros_log"))
    return {"exe": exe, "env": ros_env, "rmws": rmws}, None


def anchor_runs(a, bin_dir, anchor, ctl_runs, base, extra):
    """The anchor block: `--repeats` rounds of one anchor run per RMW (RMWs alternating), after the
    controller's 1 kHz runs of the rates (`ctl_runs`); without those, each round starts with a
    controller run at 1 kHz of its own (no floors). Returns (controller runs, those made here,
    anchor runs)."""
    ctl = [r for r in ctl_runs if not r.get("median_of")]
    own = not ctl
    made = []
    runs = []
    for _ in range(a.repeats):
        if own:
            ctl.append(run(bin_dir, 1000, a.seconds, a.priority, False, base + 6, extra))
            ctl[-1]["load"] = a.load
            print(json.dumps(ctl[-1]), flush=True)
            made.append(ctl[-1])
        for i, rmw in enumerate(anchor["rmws"]):
            res = run(bin_dir, 1000, a.seconds, 0, False, base + 7 + i, anchor=dict(anchor, rmw=rmw))
            res["load"] = a.load
            runs.append(res)
            print(json.dumps(res), flush=True)
    return ctl, made, runs


def print_anchor(ctl, runs, rmws):
    """The anchor table: the controller's and the anchor's CPU (and the sim's beside each)."""
    print()
    print("anchor: rpp_sim at 1000 Hz (wall clock) answered by rpp_controller or by rpp_anchor (bare rclcpp, one "
          "joint_commands per joint_states); CPU = utime+stime over the steady part, % of one core")
    print("  (states/commands: the anchor's counts, the controller's cycles; answered % = commands / the sim's steps;"
          " 1st cmd ms: from the sim's plant start to its first command; unanswered after: the sim's steps without"
          " a command, less those before the first command)")
    print("  (switches/cycle: context switches of all the process's threads per plant period — each wake-up is one)")
    print(f"{'node':>15} {'rmw':>19} {'node CPU %':>10} {'sim CPU %':>9} {'node sw/cyc':>11} {'sim sw/cyc':>10} "
          f"{'window s':>8} {'states':>7} {'commands':>8} "
          f"{'answered %':>10} {'1st cmd ms':>10} {'unanswered after':>16} {'RSS MB':>7} {'sim resumed':>11} "
          f"{'sim timeouts':>12}")
    nan = float("nan")

    def row(name, rmw, r):
        # the controller answers no state: it commands once a cycle (its cycles under 'commands')
        cpu = r.get("anchor_cpu_pct", r.get("controller_cpu_pct", nan))
        states = r.get("anchor_received", "-")
        sw = r.get("anchor_switches_per_cycle", r.get("controller_switches_per_cycle", nan))
        print(f"{name:>15} {rmw:>19} {cpu:>10.1f} {r.get('sim_cpu_pct', nan):>9.1f} {sw:>11.2f} "
              f"{r.get('sim_switches_per_cycle', nan):>10.2f} {r.get('cpu_window_s', nan):>8.1f} "
              f"{states:>7} {r.get('anchor_sent', r.get('cycles', 0)):>8} "
              f"{r.get('answered_pct', nan):>10.3f} {r.get('sim_first_command_ms', nan):>10.1f} "
              f"{r.get('unanswered_after_first', '-'):>16} {r.get('rss_mb') or 0:>7.1f} {r.get('sim_commands_resumed', 0):>11} "
              f"{r.get('sim_command_timeouts', 0):>12}")
    for r in ctl:
        row("rpp_controller", "rustdds", r)
    for r in runs:
        row("rpp_anchor", r["rmw"], r)
    if len(ctl) > 1 or len(runs) > len(rmws):
        def med(rs, k):
            v = [r[k] for r in rs if k in r]
            return statistics.median(v) if v else nan
        print(f"{'median ctl':>15} {'rustdds':>19} {med(ctl, 'controller_cpu_pct'):>10.1f} {med(ctl, 'sim_cpu_pct'):>9.1f}")
        for rmw in rmws:
            rs = [r for r in runs if r["rmw"] == rmw]
            print(f"{'median anchor':>15} {rmw:>19} {med(rs, 'anchor_cpu_pct'):>10.1f} {med(rs, 'sim_cpu_pct'):>9.1f}")


def print_state_sub(subs, floor_during):
    """The controller with and without one reliable controller_state subscriber."""
    nan = float("nan")
    print()
    print("state subscriber: rpp_controller at 1 kHz without / with one reliable controller_state reader "
          "(benches/state_sub.py); CPU % of one core")
    cols = (f"{'subscriber':>10} {'missed %':>9} {'jit p99 µs':>11} {'lat p50 µs':>11} {'lat p99 µs':>11} "
            f"{'ctl CPU %':>9} {'sim CPU %':>9} {'ctl/sim':>7} {'ctl sw/cyc':>10} {'sub CPU %':>9} {'sub msg/s':>9}")
    print(cols + (f" {'floor∥ %':>9}" if floor_during else ""))

    def line(name, g):
        ratio = g("controller_cpu_pct") / g("sim_cpu_pct") if g("sim_cpu_pct") else nan
        print(f"{name:>10} {g('missed_pct'):>9.3f} {g('jitter_p99_us'):>11.1f} {g('latency_p50_us'):>11.1f} "
              f"{g('latency_p99_us'):>11.1f} {g('controller_cpu_pct'):>9.1f} {g('sim_cpu_pct'):>9.1f} {ratio:>7.2f} "
              f"{g('controller_switches_per_cycle'):>10.2f} {g('state_sub_cpu_pct'):>9.1f} {g('state_sub_msg_s'):>9.0f}"
              + (f" {g('floor_missed_pct'):>9.3f}" if floor_during else ""))

    def getter(rs):
        def g(k):
            v = [r.get("floor_during", {}).get("missed_pct") if k == "floor_missed_pct" else r.get(k) for r in rs]
            v = [x for x in v if x is not None]
            return statistics.median(v) if v else nan
        return g
    for r in subs:
        line("with" if r["state_sub"] else "without", getter([r]))
    if len(subs) > 2:
        for side in (False, True):
            line("med " + ("with" if side else "w/o"), getter([r for r in subs if r["state_sub"] == side]))


def bench(a, bin_dir):
    extra = [x for p in a.ctl_param for x in ("-p", p)]
    SIM_EXTRA[:] = [x for p in a.sim_param for x in ("-p", p)]
    base = a.domain_base
    anchor = skipped = None
    if a.anchor:
        anchor, skipped = prepare_anchor(a)
        if skipped:
            print(f"anchor: skipped ({skipped})", flush=True)
    results = []
    ctl_1k = None
    for i, r in enumerate(int(x) for x in a.rates.split(",") if x):
        results += rate_runs(a, bin_dir, r, base + i, extra)
        if r == 1000 and ctl_1k is None:
            ctl_1k = [x for x in results if x["rate_hz"] == 1000 and not x["sim_time"]]
            if anchor:
                # right after the controller's 1 kHz runs, so both meet the same machine
                ctl_1k, _, anchored = anchor_runs(a, bin_dir, anchor, ctl_1k, base, extra)
    if anchor and ctl_1k is None:
        ctl_1k, made, anchored = anchor_runs(a, bin_dir, anchor, [], base, extra)
        results += made + ([median_row(made, [])] if len(made) > 1 else [])
    if a.lockstep_seconds > 0:
        steps = []
        for _ in range(a.repeats):
            steps.append(run(bin_dir, 1000, a.lockstep_seconds, 0, True, base + 9, extra))
            print(json.dumps(steps[-1]), flush=True)
        results += steps + ([median_row(steps, [])] if len(steps) > 1 else [])
    pairs = []
    for i in range(a.recorder_pairs):
        for rec in (False, True):
            pairs.append(run(bin_dir, 1000, a.seconds, a.priority, False, base + 10 + 2 * i + int(rec), extra, record=rec))
            print(json.dumps(pairs[-1]), flush=True)
    views = []
    for i in range(a.view_pairs):
        for v in (False, "client"):
            views.append(run(bin_dir, 1000, a.seconds, a.priority, False, base + 50 + 2 * i + int(bool(v)), extra, view=v,
                             floor_during=a.floor_during))
            print(json.dumps(views[-1]), flush=True)
    for i in range(a.browser_pairs):
        for v in (False, "browser"):
            views.append(run(bin_dir, 1000, a.seconds, a.priority, False, base + 70 + 2 * i + int(bool(v)), extra, view=v,
                             floor_during=a.floor_during))
            print(json.dumps(views[-1]), flush=True)
    subs = []
    for i in range(a.state_sub_pairs):
        for on in (False, True):
            subs.append(run(bin_dir, 1000, a.seconds, a.priority, False, base + 40 + 2 * i + int(on), extra,
                            floor_during=a.floor_during, state_sub=on))
            print(json.dumps(subs[-1]), flush=True)
    phase = []
    for i in range(a.phase_pairs):
        for on in (False, True):
            lock = ["-p", f"phase_lock.enabled:={'true' if on else 'false'}"]
            phase.append(run(bin_dir, 1000, a.seconds, a.priority, False, base + 30 + 2 * i + int(on), extra + lock))
            phase[-1]["phase_lock"] = on
            print(json.dumps(phase[-1]), flush=True)
    results += pairs + views + subs + phase
    print()
    print(f"load {a.load}, priority {a.priority}; 'floor' = rpp_floor at the same rate and priority (mean of before/after)")
    print(f"{'mode':>15} {'rate':>6} {'cycles':>8} {'missed %':>9} {'floor %':>8} {'late p99 µs':>11} {'floor µs':>9} "
          f"{'ratio':>6} {'late max µs':>11} {'comp p99 µs':>11} {'lat p50 µs':>11} {'lat p99 µs':>11} {'RSS MB':>7} "
          f"{'RT factor':>9} {'held %':>7} {'ctl CPU %':>9} {'sim CPU %':>9} {'ctl sw/cyc':>10} {'sim sw/cyc':>10}"
          + (f" {'floor∥ %':>9} {'floor∥ p99':>10}" if a.floor_during else ""))
    for r in results:
        f = r.get("floor", {})
        fp99 = f.get("lateness_p99_us", float("nan"))
        ratio = r.get("jitter_p99_us", 0) / fp99 if fp99 and fp99 == fp99 else float("nan")
        mode = ("median " if r.get("median_of") else "") + ("lockstep" if r["sim_time"] else "wall")
        print(f"{mode:>15} {r['rate_hz']:>6} {r.get('cycles', 0):>8.0f} {r.get('missed_pct', 0):>9.3f} "
              f"{f.get('missed_pct', float('nan')):>8.3f} {r.get('jitter_p99_us', 0):>11.1f} {fp99:>9.1f} {ratio:>6.2f} "
              f"{r.get('jitter_max_us', 0):>11.1f} {r.get('compute_p99_us', 0):>11.1f} {r.get('latency_p50_us', 0):>11.1f} "
              f"{r.get('latency_p99_us', 0):>11.1f} {r.get('rss_mb') or 0:>7.1f} {r.get('real_time_factor', 0):>9.2f} "
              f"{r.get('held_pct', float('nan')):>7.3f} {r.get('controller_cpu_pct', float('nan')):>9.1f} "
              f"{r.get('sim_cpu_pct', float('nan')):>9.1f} {r.get('controller_switches_per_cycle', float('nan')):>10.2f} "
              f"{r.get('sim_switches_per_cycle', float('nan')):>10.2f}"
              + (f" {r.get('floor_during', {}).get('missed_pct', float('nan')):>9.3f}"
                 f" {r.get('floor_during', {}).get('lateness_p99_us', float('nan')):>10.1f}" if a.floor_during else ""))
    if pairs:
        print()
        print(f"{'recorder':>9} {'missed %':>9} {'jit p50 µs':>11} {'jit p99 µs':>11} {'lat p50 µs':>11} {'lat p99 µs':>11} "
              f"{'rec CPU %':>9} {'received':>9} {'dropped':>8}")
        for r in pairs:
            print(f"{'with' if r['recorder'] else 'without':>9} {r.get('missed_pct', 0):>9.3f} {r.get('jitter_p50_us', 0):>11.1f} "
                  f"{r.get('jitter_p99_us', 0):>11.1f} {r.get('latency_p50_us', 0):>11.1f} {r.get('latency_p99_us', 0):>11.1f} "
                  f"{r.get('recorder_cpu_pct', float('nan')):>9.2f} {r.get('recorder_received', 0):>9} "
                  f"{r.get('recorder_dropped', 0):>8}")
        for side in (False, True):
            rs = [r for r in pairs if r["recorder"] == side]

            def med(k):
                v = [r[k] for r in rs if k in r]
                return statistics.median(v) if v else float("nan")
            print(f"{'median ' + ('with' if side else 'w/o'):>9} {med('missed_pct'):>9.3f} {med('jitter_p50_us'):>11.1f} "
                  f"{med('jitter_p99_us'):>11.1f} {med('latency_p50_us'):>11.1f} {med('latency_p99_us'):>11.1f} "
                  f"{med('recorder_cpu_pct'):>9.2f}")
    if views:
        print()
        print(f"{'view':>9} {'missed %':>9} {'jit p50 µs':>11} {'jit p99 µs':>11} {'lat p50 µs':>11} {'lat p99 µs':>11} "
              f"{'ctl CPU %':>9} {'sim CPU %':>9} {'view CPU %':>10} {'client msg/s':>12} {'browser CPU %':>13}"
              + (f" {'floor∥ %':>9} {'floor∥ p99':>10}" if a.floor_during else ""))
        for r in views:
            print(f"{r['view'] or 'without':>9} {r.get('missed_pct', 0):>9.3f} {r.get('jitter_p50_us', 0):>11.1f} "
                  f"{r.get('jitter_p99_us', 0):>11.1f} {r.get('latency_p50_us', 0):>11.1f} {r.get('latency_p99_us', 0):>11.1f} "
                  f"{r.get('controller_cpu_pct', float('nan')):>9.1f} {r.get('sim_cpu_pct', float('nan')):>9.1f} "
                  f"{r.get('view_cpu_pct', float('nan')):>10.2f} {r.get('view_client_msg_s', ''):>12} "
                  f"{r.get('browser_cpu_pct', float('nan')):>13.1f}"
                  + (f" {r.get('floor_during', {}).get('missed_pct', float('nan')):>9.3f}"
                     f" {r.get('floor_during', {}).get('lateness_p99_us', float('nan')):>10.1f}" if a.floor_during else ""))
        for side in (False, "client", "browser"):
            rs = [r for r in views if r["view"] == side]
            if not rs:
                continue

            def vmed(k):
                v = [r[k] for r in rs if k in r]
                return statistics.median(v) if v else float("nan")
            print(f"{'med ' + (side or 'w/o'):>9} {vmed('missed_pct'):>9.3f} {vmed('jitter_p50_us'):>11.1f} "
                  f"{vmed('jitter_p99_us'):>11.1f} {vmed('latency_p50_us'):>11.1f} {vmed('latency_p99_us'):>11.1f} "
                  f"{vmed('controller_cpu_pct'):>9.1f} {vmed('sim_cpu_pct'):>9.1f} {vmed('view_cpu_pct'):>10.2f} "
                  f"{'':>12} {vmed('browser_cpu_pct'):>13.1f}"
                  + (f" {floor_med(rs, 'missed_pct'):>9.3f} {floor_med(rs, 'lateness_p99_us'):>10.1f}"
                     if a.floor_during else ""))
    if subs:
        print_state_sub(subs, a.floor_during)
    if phase:
        print()
        print(f"{'phase lock':>10} {'missed %':>9} {'jit p99 µs':>11} {'lat p50 µs':>11} {'lat p99 µs':>11}")
        for r in phase:
            print(f"{'on' if r['phase_lock'] else 'off':>10} {r.get('missed_pct', 0):>9.3f} {r.get('jitter_p99_us', 0):>11.1f} "
                  f"{r.get('latency_p50_us', 0):>11.1f} {r.get('latency_p99_us', 0):>11.1f}")
        for side in (False, True):
            v = [r["latency_p50_us"] for r in phase if r["phase_lock"] == side and "latency_p50_us" in r]
            w = [r["latency_p99_us"] for r in phase if r["phase_lock"] == side and "latency_p99_us" in r]
            if v:
                print(f"{'median ' + ('on' if side else 'off'):>10} {'':>9} {'':>11} {statistics.median(v):>11.1f} "
                      f"{statistics.median(w):>11.1f}")
    if anchor:
        print_anchor(ctl_1k, anchored, anchor["rmws"])
        results += anchored
    elif a.anchor:
        print(f"\nanchor: skipped ({skipped})")
        results.append({"anchor": "skipped", "reason": skipped})
    if a.json:
        Path(a.json).write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
