#!/usr/bin/env python3
"""rpp_record benchmark: 3 topics x 1 kHz (joint_states, joint_commands,
rpp_controller/controller_state) from a cyclonedds publisher on loopback, recorded by
rpp_record for `--seconds` (default 60; the issue's claim is for 600).

Reports: published / received / written / dropped per topic and in total, the messages
in the bag (MCAP statistics of every file), the recorder's CPU use in % of one core
(utime+stime from /proc/<pid>/stat over the publishing window), its peak RSS, and the
publisher's achieved rate. Exit code 1 if anything published is missing from the bag
or the recorder reports dropped > 0.

Usage: python3 benches/record_bench.py [--seconds 60] [--rate 1000] [--bin target/release/rpp_record]
       [--domain 79] [--keep DIR] [--json out.json]
"""
import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from procstat import CLK_TCK, cpu_ticks, thread_ticks, vm_hwm_kb

REPO = Path(__file__).resolve().parents[1]
TESTS_PY = REPO / "tests" / "py"


def thread_ticks_by_tid(pid):
    """{"name#tid": utime + stime} for every thread of `pid`."""
    return {f"{name}#{tid}": v for tid, (name, v) in thread_ticks(pid).items()}


def default_bin():
    for d in ("release", "debug"):
        p = REPO / "target" / d / "rpp_record"
        if p.is_file():
            return p
    return REPO / "target" / "release" / "rpp_record"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rate", type=float, default=1000.0, help="messages per second per topic")
    ap.add_argument("--bin", type=Path, default=None)
    ap.add_argument("--domain", type=int, default=79)
    ap.add_argument("--keep", type=Path, default=None, help="keep the bag here")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    binary = args.bin or default_bin()
    if not binary.is_file():
        sys.exit(f"{binary} not built (cargo build --release --bin rpp_record)")
    env = dict(os.environ)
    env.update({"ROS_DOMAIN_ID": str(args.domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                "CYCLONEDDS_URI": (TESTS_PY / "cyclonedds_lo.xml").as_uri(), "RUST_LOG": "warn",
                "PYTHONUNBUFFERED": "1"})
    env.pop("ROS_LOCALHOST_ONLY", None)
    work = Path(tempfile.mkdtemp(prefix="record_bench_"))
    bag = work / "bench_bag"
    steps = int(round(args.seconds * args.rate))
    # the recorder's output goes to files: an undrained pipe would block its logging threads
    rec_out, rec_err = open(work / "rpp_record.stdout", "w+"), open(work / "rpp_record.stderr", "w+")
    rec = subprocess.Popen([str(binary), "joint_states", "joint_commands", "rpp_controller/controller_state",
                            "-o", str(bag)], env=env, stdout=rec_out, stderr=rec_err, text=True,
                           start_new_session=True)
    pub = subprocess.Popen([sys.executable, str(TESTS_PY / "record_util.py"), "publish", "--count", str(steps),
                            "--rate", str(args.rate), "--topics", "js,jc,cs", "--wait-matched", "30"],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           start_new_session=True)
    result = {}
    try:
        line = pub.stdout.readline()
        if "matched" not in line:
            raise SystemExit(f"publisher did not match: {line!r} {pub.stderr.read()}")
        t0, c0, th0 = time.monotonic(), cpu_ticks(rec.pid), thread_ticks_by_tid(rec.pid)
        out, err = pub.communicate(timeout=args.seconds * 3 + 60)
        t1, c1, th1 = time.monotonic(), cpu_ticks(rec.pid), thread_ticks_by_tid(rec.pid)
        if pub.returncode != 0:
            raise SystemExit(f"publisher failed: {err}")
        published = {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", out.strip().splitlines()[-1])}
        hwm = vm_hwm_kb(rec.pid)
        rec.send_signal(signal.SIGINT)
        rec.wait(timeout=60)
        rec_out.seek(0)
        rout = rec_out.read()
        lines = [l for l in rout.splitlines() if l.startswith("rpp_record:")]
        if not lines:
            rec_err.seek(0)
            raise SystemExit(f"no summary from rpp_record (rc {rec.returncode}): {rec_err.read()[-2000:]}")
        line = lines[-1]
        per = dict((t, int(n)) for t, n in re.findall(r"(/[\w/]+) (\d+)", line.split(";")[0]))
        tail = dict((k, int(v)) for k, v in re.findall(r"(received|written|dropped): (\d+)", line))
        # what is in the bag
        sys.path.insert(0, str(TESTS_PY))
        from mcap.reader import make_reader
        in_bag = {}
        files = sorted(bag.glob("*.mcap"))
        for f in files:
            with open(f, "rb") as fh:
                s = make_reader(fh).get_summary()
            for cid, n in s.statistics.channel_message_counts.items():
                t = s.channels[cid].topic
                in_bag[t] = in_bag.get(t, 0) + n
        name = {"js": "/joint_states", "jc": "/joint_commands", "cs": "/rpp_controller/controller_state"}
        wall = t1 - t0
        cpu_pct = 100.0 * (c1 - c0) / CLK_TCK / wall
        result = {
            "seconds": args.seconds, "rate_per_topic": args.rate, "binary": str(binary),
            "publish_wall_s": round(wall, 2),
            "published": {name[k]: v for k, v in published.items()},
            "achieved_rate_per_topic": round(min(published.values()) / wall, 1),
            "recorder_line": line, "recorded_per_topic": per, **tail,
            "in_bag": in_bag, "files": len(files), "bag_bytes": sum(f.stat().st_size for f in files),
            "recorder_cpu_percent_of_one_core": round(cpu_pct, 2), "recorder_vm_hwm_kb": hwm,
            "recorder_cpu_percent_by_thread": {
                k: round(100.0 * (v - th0.get(k, 0)) / CLK_TCK / wall, 2)
                for k, v in sorted(th1.items(), key=lambda kv: -(kv[1] - th0.get(kv[0], 0)))
                if v - th0.get(k, 0) > 0},
        }
        lost = {t: result["published"][t] - in_bag.get(t, 0) for t in result["published"]}
        result["missing_from_bag"] = lost
        print(json.dumps(result, indent=2))
        print(f"\n{args.seconds:.0f} s, 3 topics x {args.rate:.0f} Hz: published {sum(published.values())}, "
              f"received {tail.get('received')}, written {tail.get('written')}, dropped {tail.get('dropped')}, "
              f"in bag {sum(in_bag.values())}; recorder CPU {cpu_pct:.2f} % of one core, peak RSS "
              f"{(hwm or 0) / 1024:.1f} MiB")
        if args.json:
            args.json.write_text(json.dumps(result, indent=2))
        ok = all(v == 0 for v in lost.values()) and tail.get("dropped") == 0
        return 0 if ok else 1
    finally:
        for p in (pub, rec):
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait(5)
        if args.keep:
            if args.keep.exists():
                shutil.rmtree(args.keep)
            shutil.move(str(bag), str(args.keep))
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
