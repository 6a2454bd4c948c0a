"""What the real-browser suite (tests/browser/) needs besides pytest: where chromium, Playwright
and the Lichtblick web build are (and why the suite skips when one is missing), a loopback HTTP
server for the app and the layout, the node stack (rpp_sim, rpp_controller, rpp_view on a DDS
domain of their own), the browser with the flags that make WebGL work headless, and the pixel
tests on screenshots. Standard library, Playwright (imported lazily), PIL and numpy (both in requirements.txt).

Every wait is bounded; everything started here is stopped by ``Stack.close()`` (processes by
their process group, the HTTP server thread by ``shutdown()``).
"""
from __future__ import annotations

import functools
import http.server
import json
import math
import os
import re
import shutil
import socket
import sys
import tempfile
import threading
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
sys.path.insert(0, str(REPO / "tests" / "pyutil"))
import rpp_testutil as rt  # noqa: E402

LAYOUT = REPO / "launch_scripts" / "foxglove_layout.json"
OUT_DIR = REPO / "out" / "browser"
LO_XML = REPO / "tests" / "py" / "cyclonedds_lo.xml"
# tests/py: 80..89 (test_view), 100..199; tests/ros2 and fault_util: 200..230
DOMAIN_POOL = rt.DomainPool(range(90, 100), stride=7, lock_path="/tmp/rpp_browser_domain_{}.lock")

# Flags that make WebGL (the 3D panel) work in headless chromium here (SwiftShader through
# ANGLE), plus --disable-gpu-compositing: the page is composited in software while WebGL still
# renders in the GPU process. With GPU compositing on SwiftShader every frame of the page waited
# on the GPU process (requestAnimationFrame at 1-3 Hz, a screenshot 7-80 s); without it 6-8 Hz
# and ~2 s with the 3D panel, 55-60 Hz without. The host resolver maps every name but 127.0.0.1
# to "not found" (nothing leaves the machine even where no route catches it).
CHROMIUM_ARGS = ["--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-gpu-compositing", "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
                 "--disable-dev-shm-usage", "--no-first-run", "--no-default-browser-check",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--disable-features=Translate,MediaRouter,OptimizationHints",
                 "--disable-renderer-backgrounding", "--disable-background-timer-throttling",
                 "--disable-backgrounding-occluded-windows"]
# requests Playwright aborts: every URL not on 127.0.0.1 (a pattern, not a Python callable, so
# the app's own requests are not routed through this process)
NOT_LOOPBACK = re.compile(r"^(https?|wss?)://(?!127\.0\.0\.1([:/?#]|$))")


# ----------------------------------------------------------------------------------------
# what is there


def chromium_path() -> Optional[str]:
    """$RPP_CHROMIUM when set (only that), else chromium / chromium-browser on PATH, else
    /usr/bin/chromium."""
    env = os.environ.get("RPP_CHROMIUM")
    for c in ([env] if env else [shutil.which("chromium"), shutil.which("chromium-browser"), "/usr/bin/chromium"]):
        if c and os.path.isfile(c) and os.access(c, os.X_OK):
            return c
    return None


def app_dir() -> Optional[Path]:
    """The Lichtblick web build: $RPP_LICHTBLICK_APP when set (only that), else
    ../shared/lichtblick-web/app beside the checkout (a directory with index.html)."""
    c = os.environ.get("RPP_LICHTBLICK_APP") or str(REPO.parent / "shared" / "lichtblick-web" / "app")
    return Path(c).resolve() if (Path(c) / "index.html").is_file() else None


def missing_reason() -> Optional[str]:
    """Why the suite cannot run here (None: it can)."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "Playwright for Python is not installed (python3 -m pip install playwright)"
    for mod in ("numpy", "PIL"):
        try:
            __import__(mod)
        except ImportError:
            return f"python package {mod} missing (python3 -m pip install -r requirements.txt)"
    if chromium_path() is None:
        return (f"no chromium at $RPP_CHROMIUM={os.environ['RPP_CHROMIUM']}" if os.environ.get("RPP_CHROMIUM")
                else "no chromium (apt-get install -y chromium, or set RPP_CHROMIUM)")
    if app_dir() is None:
        where = os.environ.get("RPP_LICHTBLICK_APP") or REPO.parent / "shared" / "lichtblick-web" / "app"
        return f"no Lichtblick web build (index.html) at {where} (or set RPP_LICHTBLICK_APP)"
    missing = [b for b in ("rpp_sim", "rpp_controller", "rpp_view") if rt.find_binary(b) is None]
    if missing:
        return f"not built: {', '.join(missing)} (cargo build --workspace --bins)"
    return None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ----------------------------------------------------------------------------------------
# HTTP: the app (read-only, from its directory) and /rpp/<file> from a temporary directory


class _Handler(http.server.SimpleHTTPRequestHandler):
    extra_dir: Path = Path(".")

    def translate_path(self, path: str) -> str:
        p = path.split("?", 1)[0].split("#", 1)[0]
        if p.startswith("/rpp/"):
            return str(self.extra_dir / Path(p[len("/rpp/"):]).name)
        return super().translate_path(path)

    def end_headers(self) -> None:
        # the layout is fetched cross-origin by nothing, but allow it anyway; no caching
        self.send_header("Access-Control-Allow-Origin", "*")
        self.send_header("Cache-Control", "no-store")
        super().end_headers()

    def log_message(self, fmt, *args) -> None:  # quiet
        pass


def app_url(base: str, ws_url: str, layout_url: str) -> str:
    """The app at ``base`` connected to the Foxglove WebSocket ``ws_url`` with the layout at
    ``layout_url`` (Lichtblick's ``?ds=foxglove-websocket`` deep link)."""
    from urllib.parse import quote
    return f"{base}/?ds=foxglove-websocket&ds.url={quote(ws_url, safe='')}&layoutUrl={quote(layout_url, safe='')}"


class HttpServer:
    """The app directory at http://127.0.0.1:PORT/ and ``extra_dir``'s files at /rpp/NAME."""

    def __init__(self, app: Path, extra_dir: Path):
        handler = type("Handler", (_Handler,), {"extra_dir": Path(extra_dir)})
        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0),
                                                     functools.partial(handler, directory=str(app)))
        self.httpd.daemon_threads = True
        self.port = self.httpd.server_address[1]
        self.thread = threading.Thread(target=self.httpd.serve_forever, kwargs={"poll_interval": 0.2},
                                       name="lichtblick-http", daemon=True)
        self.thread.start()

    @property
    def base(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
        self.thread.join(timeout=5)


# ----------------------------------------------------------------------------------------
# the nodes


_LIVE: List["Stack"] = []


def _close_all(*_args) -> None:
    for st in list(_LIVE):
        st.close()


def _on_signal(signum, _frame) -> None:
    """SIGTERM/SIGHUP (e.g. run.sh's timeout): stop what was started, then end as SIGINT would
    (pytest tears the fixtures down on KeyboardInterrupt; close() is idempotent)."""
    _close_all()
    raise KeyboardInterrupt(f"signal {signum}")


def install_signal_handlers(deadline_s: Optional[float] = None) -> None:
    """Called once by the test module (main thread only): SIGTERM/SIGHUP stop what was started
    and interrupt the run; with ``deadline_s`` a SIGALRM does the same after that long (the
    bound on the calls that take no timeout, such as Playwright's ``evaluate``)."""
    import atexit
    import signal
    atexit.register(_close_all)
    if threading.current_thread() is threading.main_thread():
        for s in (signal.SIGTERM, signal.SIGHUP, signal.SIGALRM):
            signal.signal(s, _on_signal)
        if deadline_s:
            signal.alarm(int(deadline_s))


class Stack:
    """rpp_sim, rpp_controller (optionally), rpp_view on a leased DDS domain (90..99), and the
    HTTP server. ``view_args``: extra arguments of rpp_view ($RPP_VIEW_ARGS is appended, e.g.
    ``--max-rate 60``)."""

    def __init__(self, log_dir: Path, view_args: Tuple[str, ...] = (), controller: bool = True):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.procs: List[rt.Proc] = []
        self.http: Optional[HttpServer] = None
        self.lease: Optional[rt.DomainLease] = None
        self.tmp = Path(tempfile.mkdtemp(prefix="rpp_browser_"))
        self._n = 0
        _LIVE.append(self)
        try:
            self._start(view_args, controller)
        except BaseException:
            self.close()
            raise

    def _spawn(self, argv, name: str, env=None) -> rt.Proc:
        p = rt.start_proc(argv, name, self.log_dir, self._n, env=env or self.env, width=2, log_tail=4000,
                          stop_grace=3.0)
        self._n += 1
        self.procs.append(p)
        return p

    def _start(self, view_args, controller: bool) -> None:
        self.lease = rt.DomainLease(DOMAIN_POOL, timeout=30)
        self.domain_id = self.lease.domain_id
        env = dict(os.environ)
        env.pop("ROS_LOCALHOST_ONLY", None)
        env.update({"ROS_DOMAIN_ID": str(self.domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                    "CYCLONEDDS_URI": LO_XML.as_uri(), "RPP_BUS_BACKEND": "cyclonedds",
                    "RUST_LOG": "warn", "PYTHONUNBUFFERED": "1"})
        self.env = env
        bins = {b: rt.find_binary(b) for b in ("rpp_sim", "rpp_controller", "rpp_view")}
        self.sim = self._spawn([bins["rpp_sim"], "--ros-args"], "rpp_sim")
        self.ctrl = (self._spawn([bins["rpp_controller"], "--ros-args", "-p", "state_timeout:=0.5"], "rpp_controller")
                     if controller else None)
        self.view_port = free_port()
        extra = list(view_args) + os.environ.get("RPP_VIEW_ARGS", "").split()
        self.view = self._spawn([bins["rpp_view"], "--port", str(self.view_port), *extra], "rpp_view",
                                env=dict(env, RUST_LOG="info,rustdds=off,ros2_client=error"))
        self.view.wait_output("rpp_view: serving", timeout=20, stream="stdout")
        self.ws_url = f"ws://127.0.0.1:{self.view_port}"
        self.http = HttpServer(app_dir(), self.tmp)

    def put_layout(self, name: str, layout: dict) -> str:
        """Write ``layout`` to the served temporary directory; returns its URL."""
        (self.tmp / name).write_text(json.dumps(layout))
        return f"{self.http.base}/rpp/{name}"

    def app_url(self, layout_url: str) -> str:
        return app_url(self.http.base, self.ws_url, layout_url)

    def send_setpoint(self, joints: str = "theta1=10deg,d2=0.5,d3=1.0", timeout: float = 15.0) -> dict:
        """launch_scripts/send_setpoint.py --topic (the demo's Table 4 step), not waiting for it
        to settle (--no-watch): returns its JSON line."""
        import subprocess
        r = subprocess.run([sys.executable, str(REPO / "launch_scripts" / "send_setpoint.py"), "--joints", joints,
                            "--topic", "--no-watch", "--match-timeout", "10"], capture_output=True, text=True,
                           env=self.env, timeout=timeout, cwd=str(REPO))
        lines = r.stdout.strip().splitlines()
        try:
            res = json.loads(lines[-1]) if lines else {}
        except ValueError:
            res = {}
        res["_rc"], res["_stderr"] = r.returncode, r.stderr[-2000:]
        return res

    def alive(self) -> List[str]:
        """Processes that have exited (names with their status); [] when all run."""
        return [f"{p.name} ({rt.rc_text(p.poll())})" for p in self.procs if p.poll() is not None]

    def logs(self) -> str:
        return "\n".join(p.log() for p in self.procs)

    def close(self) -> None:
        if self in _LIVE:
            _LIVE.remove(self)
        for p in reversed(self.procs):
            try:
                p.stop()
            except Exception:  # noqa: BLE001 - teardown goes on
                pass
        if self.http is not None:
            self.http.close()
            self.http = None
        if self.lease is not None:
            self.lease.release()
            self.lease = None
        shutil.rmtree(self.tmp, ignore_errors=True)


# ----------------------------------------------------------------------------------------
# the browser


def launch_browser(pw):
    return pw.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS, headless=True, timeout=30_000)


def new_page(browser, width: int = 1600, height: int = 1000):
    """A page in a fresh context (no stored layouts) whose requests to anything but 127.0.0.1
    are aborted (the app reaches for fonts and telemetry); console errors are kept in
    ``page.rpp_console``."""
    ctx = browser.new_context(viewport={"width": width, "height": height}, device_scale_factor=1,
                              service_workers="block")
    page = ctx.new_page()
    page.rpp_console = []
    page.rpp_blocked = []

    def abort(r):
        page.rpp_blocked.append(r.request.url)
        r.abort()
    ctx.route(NOT_LOOPBACK, abort)
    page.on("console", lambda m: page.rpp_console.append(f"{m.type}: {m.text}"))
    page.on("pageerror", lambda e: page.rpp_console.append(f"pageerror: {e}"))
    return page


# ----------------------------------------------------------------------------------------
# colour tests on screenshots (PIL + numpy: both come with requirements.txt, via matplotlib)


def rgb_array(png: bytes):
    """(height, width, 3) uint8 array of a PNG."""
    import io

    import numpy as np
    from PIL import Image
    with Image.open(io.BytesIO(png)) as im:
        return np.asarray(im.convert("RGB"))


def colour_counts(png: bytes, tests: Dict[str, "callable"],
                  exclude: Sequence[Tuple[float, float, float, float]] = ()) -> Dict[str, int]:
    """Pixels of a PNG for which each ``tests[name](rgb_array) -> bool mask`` is true, pixels
    inside the ``exclude`` rectangles (x, y, width, height in the PNG's pixels) left out."""
    a = rgb_array(png)
    keep = None
    if exclude:
        import numpy as np
        keep = np.ones(a.shape[:2], dtype=bool)
        for x, y, w, h in exclude:
            x0, y0 = max(0, int(x)), max(0, int(y))
            keep[y0:max(y0, int(math.ceil(y + h))), x0:max(x0, int(math.ceil(x + w)))] = False
    out = {}
    for k, t in tests.items():
        m = t(a)
        out[k] = int((m & keep).sum() if keep is not None else m.sum())
    return out


def hsv(a):
    """Hue (degrees), saturation, value (0..1) arrays of an RGB uint8 array."""
    import numpy as np
    f = a.astype(np.float32) / 255.0
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    mx, mn = f.max(axis=-1), f.min(axis=-1)
    d = mx - mn
    dd = np.where(d > 0, d, 1.0)
    h = np.where(mx == r, ((g - b) / dd) % 6.0, np.where(mx == g, (b - r) / dd + 2.0, (r - g) / dd + 4.0)) * 60.0
    h = np.where(d > 0, h, -1.0)
    s = np.where(mx > 0, d / np.where(mx > 0, mx, 1.0), 0.0)
    return h, s, mx


def is_arm_orange(a):
    """The radial arm's material rpp_orange (URDF 1.0 0.45 0.0: 255,115,0, hue 27 deg) under the
    3D panel's lighting: hue 18..38 deg, saturation >= 0.6, value >= 0.25 (shaded faces darken
    it, highlights desaturate it a little). Outside: the grid (#248eff), the frame axes (red,
    green, blue), the yellow frame links, the grey column (rpp_grey), the blue carriage
    (rpp_blue), the red tool marker (rpp_red, hue 0), the white labels."""
    h, s, v = hsv(a)
    return (h >= 18.0) & (h <= 38.0) & (s >= 0.6) & (v >= 0.25)


def is_line(a):
    """Pixels of a plot's lines: at least 40 (in a channel) off the canvas' background (its most
    common colour) and tinted (saturation >= 0.1). Thin anti-aliased lines come out pale, and two
    of complementary colours drawn over each other blend towards grey (blue over orange:
    (146,163,171), s 0.15); the grid (221,220,218) is too close to the background, the axis labels
    are untinted grey (s ~ 0)."""
    import numpy as np
    flat = a.reshape(-1, 3)
    vals, counts = np.unique(flat, axis=0, return_counts=True)
    bg = vals[counts.argmax()].astype(np.int16)
    far = (np.abs(a.astype(np.int16) - bg) >= 40).any(axis=-1)
    _, sat, _ = hsv(a)
    return far & (sat >= 0.1)


def hex_colour_test(hexcol: str, tol: int = 40):
    """Near ``#rrggbb`` (each channel within ``tol``), e.g. a plot series' line colour."""
    c = [int(hexcol.lstrip("#")[i:i + 2], 16) for i in (0, 2, 4)]
    return rgb_colour_test(c, tol)


def rgb_colour_test(c, tol: int = 40):
    import numpy as np
    c = np.array(c[:3], dtype=np.int16)
    return lambda a: (np.abs(a.astype(np.int16) - c) <= tol).all(axis=-1)
