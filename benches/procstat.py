"""What the benches read from /proc (proc(5)), written once: a process's CPU time, its threads'
CPU time and context switches, its peak RSS. Every reader returns None (or {}) for a process that
is gone instead of raising, so a bench can read a node that has just exited."""

import os
from pathlib import Path

CLK_TCK = os.sysconf("SC_CLK_TCK")


def parse_stat(text):
    """(comm, [field 3, field 4, ...]) of one /proc/<pid>[/task/<tid>]/stat line (the comm may
    hold spaces and parentheses: it ends at the last ')')."""
    return text[text.index("(") + 1:text.rindex(")")], text[text.rindex(")") + 2:].split()


def stat_ticks(fields):
    """utime + stime (fields 14 and 15) in clock ticks, from `parse_stat`'s fields."""
    return int(fields[11]) + int(fields[12])


def cpu_ticks(pid):
    """utime + stime of `pid` (all its threads) in clock ticks; None when it is gone."""
    try:
        return stat_ticks(parse_stat(Path(f"/proc/{pid}/stat").read_text())[1])
    except OSError:
        return None


def _tasks(pid, read):
    """{tid: read(task dir)} over the threads of `pid` (a thread that exits meanwhile is left
    out); {} when the process is gone."""
    try:
        tasks = list(Path(f"/proc/{pid}/task").iterdir())
    except OSError:
        return {}
    out = {}
    for t in tasks:
        try:
            out[int(t.name)] = read(t)
        except OSError:
            continue
    return out


def thread_ticks(pid):
    """{tid: (thread name, utime + stime in clock ticks)} of `pid`."""
    def read(t):
        name, fields = parse_stat((t / "stat").read_text())
        return name, stat_ticks(fields)
    return _tasks(pid, read)


def thread_switches(pid):
    """{tid: (thread name, voluntary + involuntary context switches)} of `pid`."""
    def read(t):
        f = dict(ln.split(":\t", 1) for ln in (t / "status").read_text().splitlines() if ":\t" in ln)
        return f["Name"].strip(), int(f["voluntary_ctxt_switches"]) + int(f["nonvoluntary_ctxt_switches"])
    return _tasks(pid, read)


def by_name(per_tid):
    """{thread name: sum} of a {tid: (name, value)} reading (threads of one name summed)."""
    out = {}
    for name, v in per_tid.values():
        out[name] = out.get(name, 0) + v
    return out


def vm_hwm_kb(pid):
    """Peak resident set (VmHWM, kB) of `pid`; None when it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None
