"""The live view in a real browser: rpp_sim + rpp_controller + rpp_view, and the Lichtblick web
app (../shared/lichtblick-web/app, served on loopback) in headless chromium with the shipped
layout launch_scripts/foxglove_layout.json, connected with ``?ds=foxglove-websocket``.

Checked, in this order (one node stack and one browser for the module):

* negative control: the shipped layout with the 3D panel's /robot_description layer hidden
  draws the scene (the grid, which is placed in base_link and so needs /tf) and has ~no pixel
  of the arm's orange material inside the 3D panel;
* the shipped layout: a curve is drawn in the positions plot (the time from page load to it is
  reported, out/browser/timings.json); the app is connected (the app bar names ws://…/rpp_view
  and the Alerts tab — Lichtblick's "Problems" — says "No alerts found"); the relayed topics are
  listed in the Topics tab with a message count; after the demo's Table 4 step (send_setpoint.py
  --topic) the positions plot's legend shows each setpoint within 1e-3; the 3D panel has the
  arm's orange pixels.

Screenshots go to out/browser/ (lichtblick_live.png is the one for docs/figures/). Every wait is
bounded; everything started is stopped at the end of the module, pass or fail.

Run: bash tests/browser/run.sh   (or python3 -m pytest -q tests/browser)
"""
from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import pytest

import lichtblick_util as u

REASON = u.missing_reason()
# the whole module's bound (RPP_BROWSER_DEADLINE s): then everything is stopped and the run ends
DEADLINE_S = float(os.environ.get("RPP_BROWSER_DEADLINE", "240"))
if REASON is None:
    u.install_signal_handlers(DEADLINE_S)
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")

# the demo's setpoint (launch_scripts/demo.py, the paper's Table 4 step)
STEP = "theta1=10deg,d2=0.5,d3=1.0"
TARGET = {"theta1": math.radians(10.0), "d2": 0.5, "d3": 1.0}
TOPICS = ["/joint_states", "/joint_commands", "/rpp_controller/controller_state", "/rpp_controller/fuzzy_state",
          "/tf", "/robot_description"]
ARM_PANEL = "3D!arm"
POS_PANEL = "Plot!positions"
# orange pixels of the arm in the 3D panel (1600x1000 page: the arm covers thousands) and the
# most the empty scene may have (anti-aliased edges where a yellow frame line meets a red axis)
ARM_MIN_PIXELS = 400
EMPTY_MAX_PIXELS = 40
PAGE_TIMEOUT_MS = 60_000


def wait_for(pred, timeout: float, what: str, interval: float = 0.5):
    """``pred()`` until truthy (returned) or ``timeout`` s (AssertionError naming ``what`` and
    the last value / exception)."""
    end = time.monotonic() + timeout
    last = None
    while True:
        try:
            v = pred()
            if v:
                return v
            last = v
        except Exception as e:  # noqa: BLE001 - retried until the deadline
            last = f"{type(e).__name__}: {e}"
        if time.monotonic() > end:
            raise AssertionError(f"{what}: not within {timeout} s (last: {str(last)[:1500]})")
        time.sleep(interval)


def shipped_layout() -> dict:
    return json.loads(u.LAYOUT.read_text())


# ----------------------------------------------------------------------------------------
# fixtures


@pytest.fixture(scope="module", autouse=True)
def _deadline():
    """The alarm armed at import is this module's only: cancelled when its tests are done."""
    yield
    import signal
    signal.alarm(0)


@pytest.fixture(scope="module")
def out_dir() -> Path:
    u.OUT_DIR.mkdir(parents=True, exist_ok=True)
    for old in u.OUT_DIR.glob("failed_*.png"):  # a former run's
        old.unlink()
    return u.OUT_DIR


@pytest.fixture(scope="module")
def stack(out_dir, request):
    st = u.Stack(out_dir / "logs")
    yield st
    dead = st.alive()
    st.close()
    if dead or request.session.testsfailed:
        print(st.logs())


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright
    pw = sync_playwright().start()
    try:
        br = u.launch_browser(pw)
        try:
            yield br
        finally:
            br.close()
    finally:
        pw.stop()


@pytest.fixture(scope="module")
def timings(out_dir):
    t: dict = {}
    yield t
    (out_dir / "timings.json").write_text(json.dumps(t, indent=2) + "\n")


def open_app(stack, browser, layout: dict, name: str):
    page = u.new_page(browser)
    url = stack.app_url(stack.put_layout(name, layout))
    t0 = time.monotonic()
    page.goto(url, timeout=PAGE_TIMEOUT_MS, wait_until="load")
    page.rpp_t0 = t0
    return page


def save_failure_shot(page, out_dir: Path, name: str) -> None:
    try:
        page.screenshot(path=str(out_dir / f"failed_{name}.png"), timeout=60_000)
    except Exception as e:  # noqa: BLE001
        print(f"no failure screenshot: {e}")
    print("browser console (last 40):\n" + "\n".join(page.rpp_console[-40:]))


@pytest.fixture(scope="module")
def live(stack, browser, out_dir, timings, request):
    """The app with the shipped layout, its first drawn curve awaited (and timed)."""
    page = open_app(stack, browser, shipped_layout(), "shipped_layout.json")
    try:
        timings["page_load_s"] = round(time.monotonic() - page.rpp_t0, 2)
        polls = []  # (s since goto when a poll began, when it ended, line pixels)

        def drawn():
            t = time.monotonic() - page.rpp_t0
            n = curve_pixels(page, POS_PANEL)
            polls.append((round(t, 2), round(time.monotonic() - page.rpp_t0, 2), n))
            return n if n >= 150 else None
        first = wait_for(drawn, 60, "a curve drawn in the positions plot", interval=0.2)
        # a poll (a clip screenshot) takes 1-7 s here: the curve was first drawn after the last
        # empty poll ended (or the first poll began) and by the time the successful one ended
        empty = [p for p in polls if p[2] < 150]
        timings["first_curve_after_s"] = empty[-1][1] if empty else polls[0][0]
        timings["first_curve_by_s"] = polls[-1][1]
        timings["first_curve_pixels"] = first
        # the detector's baseline: polls before the curve (the canvas before data) count ~0
        timings["curve_pixel_polls"] = polls[-20:]
        yield page
    except BaseException:
        save_failure_shot(page, out_dir, "live_setup")
        raise
    finally:
        if request.session.testsfailed:
            save_failure_shot(page, out_dir, "live")
        page.context.close()


# ----------------------------------------------------------------------------------------
# reading the app


def panel_rect(page, panel_id: str, css: str, timeout_ms: float = 20_000) -> dict:
    """Bounding box (page pixels) of element ``css`` inside panel ``panel_id``."""
    return page.locator(f'[data-testid="panel-mouseenter-container {panel_id}"] {css}').first.bounding_box(
        timeout=timeout_ms)


def shot(page, rect: dict, path: Path = None) -> bytes:
    clip = {k: rect[k] for k in ("x", "y", "width", "height")}
    return page.screenshot(clip=clip, timeout=PAGE_TIMEOUT_MS, animations="disabled", caret="hide",
                           path=str(path) if path else None)


def curve_pixels(page, panel_id: str) -> int:
    """Pixels of the series' lines in the panel's plot canvas (``u.is_line``), its floating legend
    masked. Before data the canvas has only the grid and the axis labels: 0."""
    canvas = panel_rect(page, panel_id, '[data-testid="vertical-bar-wrapper"] canvas')
    # the floating legend: its toggle button and its grid of rows (their container spans the plot)
    legend = page.evaluate(
        """(id) => {
            const p = document.querySelector(`[data-testid="panel-mouseenter-container ${id}"]`);
            const l = p && p.querySelector('[data-testid="plot-legend-row-path-label"]');
            const f = l && l.closest('[class*="rootFloating"]');
            return f ? Array.from(f.children).map(e => {
                const r = e.getBoundingClientRect();
                return {x: r.x, y: r.y, width: r.width, height: r.height};
            }) : [];
        }""", panel_id)
    exclude = [(r["x"] - canvas["x"], r["y"] - canvas["y"], r["width"], r["height"]) for r in legend]
    return u.colour_counts(shot(page, canvas), {"lines": u.is_line}, exclude=exclude)["lines"]


def legend_values(page, panel_id: str) -> dict:
    """{series label: the value its legend row shows (text)}."""
    return page.evaluate(
        """(id) => {
            const p = document.querySelector(`[data-testid="panel-mouseenter-container ${id}"]`);
            const out = {};
            if (!p) return out;
            for (const l of p.querySelectorAll('[data-testid="plot-legend-row-path-label"]')) {
                const v = l.parentElement.parentElement.querySelector('[class*="plotValue"]');
                out[l.textContent] = v ? v.textContent : null;
            }
            return out;
        }""", panel_id)


def open_sidebar_tab(page, testid: str):
    tab = page.locator(f'[data-testid="{testid}"]')
    if tab.get_attribute("aria-selected", timeout=PAGE_TIMEOUT_MS) != "true":
        tab.click(timeout=PAGE_TIMEOUT_MS)
    return page.locator('[data-testid="sidebar-left"]')


def alerts(page) -> dict:
    """The Alerts tab (Lichtblick 1.28's name for Foxglove's "Problems"): its badge and entries."""
    sidebar = open_sidebar_tab(page, "alerts-left")
    return page.evaluate(
        """() => {
            const sb = document.querySelector('[data-testid="sidebar-left"]');
            const badge = document.querySelector('[data-testid="alerts-left"] .MuiBadge-badge');
            return {
                badge: badge ? (badge.className.includes('MuiBadge-invisible') ? '' : badge.textContent) : null,
                entries: Array.from(sb.querySelectorAll('.MuiAccordionSummary-root')).map(
                    e => e.getAttribute('title') || e.textContent),
                details: Array.from(sb.querySelectorAll('.MuiAccordion-root')).map(e => e.innerText),
                empty: sb.innerText.includes('No alerts found'),
            };
        }""") if sidebar else {}


def topic_rows(page) -> dict:
    """{topic: {"schema", "count"}} from the Topics tab."""
    open_sidebar_tab(page, "topics-left")
    return page.evaluate(
        """() => {
            const out = {};
            for (const r of document.querySelectorAll('[data-testid="topic-row"]')) {
                const spans = r.querySelectorAll('.MuiTypography-root span');
                const name = spans[0] ? spans[0].textContent : '';
                const count = r.querySelector('[data-topic-stat="count"]');
                out[name] = {schema: spans[1] ? spans[1].textContent : '', count: count ? count.textContent : ''};
            }
            return out;
        }""")


def arm_pixels(page, path: Path) -> tuple:
    """(orange arm pixels, grid-blue pixels) in the 3D panel's canvas; the clip saved to ``path``."""
    rect = panel_rect(page, ARM_PANEL, 'canvas[data-engine^="three.js"]')
    png = shot(page, rect, path)
    c = u.colour_counts(png, {"arm": u.is_arm_orange, "grid": u.hex_colour_test("#248eff", 60)})
    return c["arm"], c["grid"]


# ----------------------------------------------------------------------------------------
# the tests


def test_empty_scene_has_no_arm_colour(stack, browser, out_dir, timings):
    """Negative control of the pixel test: the shipped layout with the 3D panel's
    /robot_description hidden — same panel geometry, same camera, same /tf, grid drawn — has ~no
    orange. (Its plots are emptied: they would only cost time here.)"""
    layout = shipped_layout()
    for pid, cfg in layout["configById"].items():
        if pid.startswith("Plot!"):
            cfg["paths"] = []
    arm_cfg = layout["configById"][ARM_PANEL]
    arm_cfg.setdefault("topics", {})["/robot_description"] = {"visible": False}
    page = open_app(stack, browser, layout, "no_robot_layout.json")
    t0 = page.rpp_t0
    try:
        # the sidebar closed as in the live page's 3D check: the same canvas size and framing
        page.locator('[data-testid="sidebar-close-left"]').click(timeout=PAGE_TIMEOUT_MS)
        counts = wait_for(lambda: (lambda c: c if c[1] >= 200 else None)(
            arm_pixels(page, out_dir / "3d_no_robot.png")), 60, "the 3D panel drawing its grid (in base_link)",
            interval=0.5)
        orange, grid = counts
        timings["no_robot_grid_drawn_s"] = round(time.monotonic() - t0, 2)
        timings["no_robot_orange_pixels"], timings["no_robot_grid_pixels"] = orange, grid
        assert orange <= EMPTY_MAX_PIXELS, (f"{orange} arm-orange pixels in the 3D panel without a robot "
                                            f"(grid pixels {grid}); see {out_dir / '3d_no_robot.png'}")
    except BaseException:
        save_failure_shot(page, out_dir, "no_robot")
        raise
    finally:
        page.context.close()


def test_app_is_connected_without_alerts(live, stack):
    header = live.locator("header").first.inner_text(timeout=PAGE_TIMEOUT_MS)
    flat = "".join(header.split())
    assert stack.ws_url in flat and "rpp_view" in flat, f"app bar: {header!r} (want {stack.ws_url} rpp_view)"
    a = alerts(live)
    assert not a["entries"] and a["empty"] and not a["badge"], (
        "Alerts (Lichtblick's Problems) not empty: " + json.dumps(a, indent=1))


def test_relayed_topics_are_listed(live):
    rows = wait_for(lambda: (lambda r: r if all(t in r for t in TOPICS) else None)(topic_rows(live)), 20,
                    "every relayed topic in the Topics tab")
    assert rows["/joint_states"]["schema"] == "sensor_msgs/msg/JointState", rows
    assert rows["/tf"]["schema"] == "tf2_msgs/msg/TFMessage", rows
    assert rows["/robot_description"]["schema"] == "std_msgs/msg/String", rows
    for t in ("/joint_states", "/rpp_controller/controller_state", "/tf"):
        n = int(rows[t]["count"].replace(",", "") or 0)
        assert n > 10, f"{t}: {rows[t]['count']!r} messages received"


def test_step_setpoint_shown_in_plot_legend(live, stack, out_dir, timings):
    # the sidebar is done with (Alerts, Topics): closed now, the layout gets the full width for the
    # figure and the panels' resize is over before the step, which then sits mid-window
    w0 = panel_rect(live, ARM_PANEL, 'canvas[data-engine^="three.js"]')["width"]
    live.locator('[data-testid="sidebar-close-left"]').click(timeout=PAGE_TIMEOUT_MS)
    wait_for(lambda: panel_rect(live, ARM_PANEL, 'canvas[data-engine^="three.js"]')["width"] > w0 + 50
             and arm_pixels(live, out_dir / "3d_arm.png")[1] >= 200, 30,
             "the 3D panel wider and drawn again after the sidebar closed", interval=1.0)
    res = stack.send_setpoint(STEP)
    assert res.get("_rc") == 0 and res.get("sent", True), f"send_setpoint.py: {res}"
    t0 = time.monotonic()

    def at_setpoint():
        v = legend_values(live, POS_PANEL)
        got = {j: float(v.get(f"{j} setpoint") or "nan") for j in TARGET}
        return got if all(abs(got[j] - TARGET[j]) <= 1e-3 for j in TARGET) else None
    got = wait_for(at_setpoint, 20, f"the positions legend showing the setpoint {TARGET} within 1e-3")
    timings["setpoint_in_legend_after_step_s"] = round(time.monotonic() - t0, 2)
    # and the arm follows: positions within 1e-2 of the setpoint (the step settles in ~2 s)
    pos = wait_for(lambda: (lambda v: v if all(abs(float(v.get(f"{j} position") or "nan") - TARGET[j]) <= 1e-2
                                               for j in TARGET) else None)(legend_values(live, POS_PANEL)),
                   20, "the positions legend reaching the setpoint within 1e-2")
    timings["positions_in_legend_after_step_s"] = round(time.monotonic() - t0, 2)
    print(f"legend setpoints {got}, positions {pos}")


def test_3d_panel_draws_the_arm(live, out_dir, timings):
    orange, grid = wait_for(lambda: (lambda c: c if c[0] >= ARM_MIN_PIXELS else None)(
        arm_pixels(live, out_dir / "3d_arm.png")), 30,
        f"at least {ARM_MIN_PIXELS} pixels of the arm's orange (rpp_orange) in the 3D panel", interval=1.0)
    timings["arm_orange_pixels"], timings["grid_pixels"] = orange, grid
    assert grid > 0, "the grid is not drawn"


def test_full_page_screenshot(live, out_dir, timings):
    """The figure for docs/figures/: the layout at full width a few seconds after the step."""
    t0 = time.monotonic()
    path = out_dir / "lichtblick_live.png"
    live.screenshot(path=str(path), timeout=120_000, animations="disabled", caret="hide")
    timings["full_screenshot_s"] = round(time.monotonic() - t0, 2)
    assert path.stat().st_size > 20_000
