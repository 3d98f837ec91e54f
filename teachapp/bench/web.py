"""``teachapp bench web``: the control loop while a real browser watches and a demo is recorded.

Example::

    teachapp bench web            # 60 s measurement
    teachapp bench web --quick    # 10 s

Set-up: ``teachapp serve`` in-process (simulated robot and 500 Hz control loop in the control
process, view thread and viser here), one headless Chromium (playwright) on the page holding
control, recording on, the hand driven along a slow circle as a dragging worker would (target
updates at 30 Hz). Printed:

- control-loop period and lateness (median, p99, max) and missed deadlines (> one period late),
  with the same figures for a baseline measured first in the same run: the control process alone
  (no viser, no browser, no recording);
- under each of those rows, the platform floor over the same seconds
  (:mod:`teachapp.bench.platform_probe`): how late this machine wakes a bare real-time thread
  that does nothing else, so that a late tick can be told from a late machine;
- the view update rate (frames drawn by the view thread per second), and how many frames per
  second the page itself drew meanwhile (``requestAnimationFrame``);
- key press → waypoint stored, three ways: from the key event's own time stamp in the page
  (``KeyboardEvent.timeStamp``: when the browser received the key, before it waited for the busy
  page) to the waypoint reaching this process from the control process; from
  ``page.keyboard.press("w")`` (adds playwright's injection); and the server's part (viser's
  command callback → stored);
- CPU per core over the measurement (psutil), and this process's and Chromium's share;
- the control-loop timing again with the browser as a separate process (plain headless
  Chromium, no playwright in this process: the set-up of a real user), recording on;
- a silently lost operator connection → hand released, over 20 simulated network losses, with
  the healthy ping round trip as its baseline (:mod:`teachapp.bench.silent_loss`);
- first, without a browser: the control loop with a recording, without and with publishing on
  ROS 2 over Zenoh (``serve --ros2``), the cost of a put, the tap's lag and the delivery time
  (:mod:`teachapp.bench.ros2`);
- then, also without a browser: the control-loop timing with the Foxglove server
  (``serve --foxglove``) off and on in the same run, one client reading every topic, and the
  cost of publishing (:mod:`teachapp.bench.foxglove_cost`).

The control thread runs real-time (SCHED_FIFO) when the OS allows it
(:mod:`teachapp.runtime.priority`), in the baseline too.

Numbers only, never asserted. Without Chromium or playwright it says so and measures nothing.
"""

from __future__ import annotations

import math
import os
import statistics
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from teachapp.bench.platform_probe import PlatformProbe, ProbeStats
from teachapp.geometry.rotation import xyzw_to_wxyz
from teachapp.webapp.headless import CHROMIUM_FLAGS, find_chromium

TOKEN = "bench-token"


def _chromium() -> str | None:
    return find_chromium()


KEY_STAMPS_JS = """() => {
  window.__teachappKeys = [];
  document.addEventListener("keydown", (e) => {
    if (e.key !== "w" || e.repeat) return;
    window.__teachappKeys.push(performance.timeOrigin + e.timeStamp);
  }, true);
}"""
"""Records, in the page, the wall-clock time [ms since the epoch] at which each W key event was
created (``KeyboardEvent.timeStamp``), before the page's busy main thread got to it."""

PAGE_FRAME_RATE_JS = """(ms) => new Promise((done) => {
  let n = 0;
  const t0 = performance.now();
  const frame = (t) => {
    n += 1;
    if (t - t0 < ms) requestAnimationFrame(frame);
    else done((1000 * n) / (t - t0));
  };
  requestAnimationFrame(frame);
})"""
"""Frames the page drew per second over ``ms`` [ms]; while the robot moves every frame has
something new to draw, so this is the rate the worker sees."""


def _jitter_line(name: str, st: Any) -> str:
    return (
        f"{name:<28} period median {st.period_median_s * 1e3:6.3f} ms  p99 "
        f"{st.period_p99_s * 1e3:6.3f} ms | lateness median {st.lateness_median_s * 1e6:5.0f} µs"
        f"  p99 {st.lateness_p99_s * 1e6:6.0f} µs  max {st.lateness_max_s * 1e6:7.0f} µs | "
        f"missed {st.missed_deadlines}, > 5 ms late {st.late_over_5ms} of {st.ticks}"
    )


def _baseline(duration_s: float) -> tuple[Any, ProbeStats | None]:
    """The control process alone at 500 Hz: no viser, no browser, no recording; and the platform
    probe at the same time."""
    from teachapp.kinematics.mobile_manipulator import RobotDescription
    from teachapp.webapp.session import TeachSession, serve_default_params

    with tempfile.TemporaryDirectory() as tmp:
        session = TeachSession(RobotDescription(), serve_default_params(), recordings_dir=Path(tmp))
        session.start()
        try:
            time.sleep(0.5)
            probe = PlatformProbe(duration_s).start()
            session.reset_stats()
            time.sleep(duration_s)
            stats = session.stats()
            return stats, probe.result()
        finally:
            session.close()


def _open_page(pw: Any, executable: str, url: str, *, width: int = 1280, height: int = 800) -> Any:
    browser = pw.chromium.launch(executable_path=executable, args=list(CHROMIUM_FLAGS))
    page = browser.new_page(viewport={"width": width, "height": height})
    page.goto(url)
    take = page.get_by_role("button", name="Take control")
    take.wait_for(timeout=60_000)
    page.locator("xpath=//label[normalize-space()='Token']/following::input[1]").fill(TOKEN)
    take.click()
    return browser, page


def _wait(cond: Any, timeout_s: float = 10.0) -> bool:
    t_end = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > t_end:
            return False
        time.sleep(0.005)
    return True


class _Operator(threading.Thread):
    """Moves the hand along a slow horizontal circle (radius 8 cm, 6 s a turn) at 30 Hz."""

    def __init__(self, app: Any, client_id: int, centre: np.ndarray, wxyz: Any) -> None:
        super().__init__(name="bench-operator", daemon=True)
        self.app, self.cid, self.centre, self.wxyz = app, client_id, centre, wxyz
        self.stop_event = threading.Event()

    def run(self) -> None:
        t0 = time.perf_counter()
        phase = "start"
        while not self.stop_event.wait(1 / 30):
            a = 2 * math.pi * (time.perf_counter() - t0) / 6.0
            p = self.centre + 0.08 * np.array([math.cos(a) - 1.0, math.sin(a), 0.0])
            self.app.drag_hand(self.cid, p, self.wxyz, phase)
            phase = "update"
        self.app.drag_hand(self.cid, self.centre, self.wxyz, "end")


def _external_browser_jitter(
    duration_s: float, executable: str
) -> tuple[Any, float, ProbeStats | None]:
    """Control-loop timing with the browser as a separate process, as in real use.

    Plain headless Chromium (no playwright: nothing of the browser runs in this process) shows
    the page; the hand moves along the same circle through the session's spring hand; recording
    is on. Returns (jitter stats, view frames per second, the platform probe's figures over the
    same time)."""
    import subprocess

    from teachapp.webapp.serve import start_teach_server

    with tempfile.TemporaryDirectory() as tmp, tempfile.TemporaryDirectory() as profile:
        ts = start_teach_server(port=0, recordings_dir=Path(tmp), token=False)
        browser = subprocess.Popen(
            [
                executable,
                *CHROMIUM_FLAGS,
                f"--user-data-dir={profile}",
                "--window-size=1024,640",
                ts.url,
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        stop = threading.Event()
        try:
            _wait(lambda: len(ts.server.get_clients()) > 0, 30.0)
            ts.session.start_recording("bench-external-browser")
            tick = ts.session.view.latest
            assert tick is not None
            centre = np.array(tick.tcp_position_world_m)
            quat = np.array(tick.tcp_quat_world_xyzw)

            def operate() -> None:
                t0 = time.perf_counter()
                while not stop.wait(1 / 30):
                    a = 2 * math.pi * (time.perf_counter() - t0) / 6.0
                    offset = 0.08 * np.array([math.cos(a) - 1.0, math.sin(a), 0.0])
                    ts.session.hand.set_target(centre + offset, quat)
                ts.session.hand.release()

            operator = threading.Thread(target=operate, name="bench-operator", daemon=True)
            operator.start()
            time.sleep(2.0)  # warm-up: first scene sent, page rendering
            probe = PlatformProbe(duration_s).start()
            ts.session.reset_stats()
            frames0, t0 = ts.app.stats.frames, time.perf_counter()
            time.sleep(duration_s)
            stats = ts.session.stats()
            floor = probe.result()
            rate = (ts.app.stats.frames - frames0) / (time.perf_counter() - t0)
            stop.set()
            operator.join()
            ts.session.stop_recording()
        finally:
            stop.set()
            browser.terminate()
            browser.wait(10)
            ts.close()
    return stats, rate, floor


def run(quick: bool) -> None:
    """Measure and print (module docstring)."""
    import psutil

    from teachapp.bench.foxglove_cost import measure_foxglove_cost, print_foxglove_cost
    from teachapp.safety.access import AccessToken
    from teachapp.webapp.serve import start_teach_server

    duration_s = 10.0 if quick else 60.0
    from teachapp.bench.ros2 import measure, print_ros2

    ros2_s = 5.0 if quick else 20.0
    print(f"ROS 2 over Zenoh: control loop {ros2_s:.0f} s without, {ros2_s:.0f} s with …")
    print_ros2(measure(ros2_s), _jitter_line)
    priority = "?"
    n_keys = 10 if quick else 30
    fox_s = min(duration_s, 10.0)
    print(f"Foxglove server off, then on, {fox_s:.0f} s each (hand moving) …", flush=True)
    fox_off, fox_on = measure_foxglove_cost(fox_s)
    print_foxglove_cost(fox_off, fox_on, _jitter_line)
    executable = _chromium()
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        print("bench web: python playwright is not installed; nothing measured")
        return
    if executable is None:
        print("bench web: chromium is missing (apt-get install chromium); nothing measured")
        return

    print(f"baseline: control loop alone for {min(duration_s, 10.0):.0f} s …", flush=True)
    base, base_floor = _baseline(min(duration_s, 10.0))

    with tempfile.TemporaryDirectory() as tmp:
        ts = start_teach_server(port=0, recordings_dir=Path(tmp), token=AccessToken(TOKEN))
        pw = sync_playwright().start()
        browser = None
        try:
            print("starting headless Chromium on the page …", flush=True)
            browser, page = _open_page(pw, executable, ts.url, width=1024, height=640)
            if not _wait(lambda: ts.app.gate.holder is not None, 20.0):
                print("bench web: the page did not take control; nothing measured")
                return
            cid = ts.app.gate.holder
            assert cid is not None
            priority = ts.session.realtime_priority
            page.mouse.click(150, 700)
            page.keyboard.press("r")
            if not _wait(lambda: ts.session.recording_path is not None):
                print("bench web: R did not start a recording; nothing measured")
                return
            tick = ts.session.view.latest
            assert tick is not None
            operator = _Operator(
                ts.app,
                cid,
                np.array(tick.tcp_position_world_m),
                xyzw_to_wxyz(tick.tcp_quat_world_xyzw),
            )
            operator.start()
            time.sleep(2.0)  # warm-up: first scene sent, page rendering
            print(f"measuring for {duration_s:.0f} s (browser connected, recording) …", flush=True)
            proc = psutil.Process()
            chrome = [p for p in proc.children(recursive=True) if "chrom" in p.name().lower()]
            for p in [proc, *chrome]:
                p.cpu_percent(None)
            psutil.cpu_percent(percpu=True)
            probe = PlatformProbe(duration_s).start()
            ts.session.reset_stats()
            frames0, t0 = ts.app.stats.frames, time.perf_counter()
            latencies: list[float] = []
            from_event: list[float] = []
            server_part: list[float] = []
            page_round_trips: list[float] = []
            callback_times: list[float] = []
            handler = ts.app.commands.handlers["waypoint"]

            def timed_handler(client_id: Any, client: Any) -> None:
                callback_times.append(time.time())
                handler(client_id, client)

            ts.app.commands.handlers["waypoint"] = timed_handler
            page.evaluate(KEY_STAMPS_JS)
            key_every_s = duration_s / (n_keys + 1)
            t_next = t0 + key_every_s
            while time.perf_counter() - t0 < duration_s:
                now = time.perf_counter()
                if len(latencies) < n_keys and now >= t_next:
                    n = len(ts.session.view.waypoint_times)
                    # Baseline: how long the headless browser takes to answer at all.
                    t_eval = time.perf_counter()
                    page.evaluate("0")
                    page_round_trips.append(time.perf_counter() - t_eval)
                    t_press = time.time()
                    page.keyboard.press("w")
                    if _wait(lambda n=n: len(ts.session.view.waypoint_times) > n, 2.0):
                        stored = ts.session.view.waypoint_times[-1]
                        latencies.append(stored - t_press)
                        if callback_times:
                            server_part.append(stored - callback_times[-1])
                        stamps = page.evaluate("window.__teachappKeys")
                        if stamps:
                            from_event.append(stored - float(stamps[-1]) * 1e-3)
                    t_next += key_every_s
                time.sleep(0.01)
            elapsed = time.perf_counter() - t0
            load = os.getloadavg()
            st = ts.session.stats()
            floor = probe.result()
            frames = ts.app.stats.frames - frames0
            cores = psutil.cpu_percent(percpu=True)
            cpu_self = proc.cpu_percent(None)
            cpu_chrome = 0.0
            for p in chrome:
                try:
                    cpu_chrome += p.cpu_percent(None)
                except psutil.Error:
                    pass
            page_fps = float(page.evaluate(PAGE_FRAME_RATE_JS, 3000))  # the robot still moving
            operator.stop_event.set()
            operator.join()
            page.keyboard.press("r")
            _wait(lambda: ts.session.recording_path is None)
        finally:
            if browser is not None:
                browser.close()
            pw.stop()
            ts.close()

    print(
        f"browser as its own process (plain Chromium, no playwright here) for {duration_s:.0f} s …",
        flush=True,
    )
    ext, ext_rate, ext_floor = _external_browser_jitter(duration_s, executable)
    from teachapp.bench.silent_loss import measure_silent_loss, print_silent_loss

    n_freezes = 5 if quick else 20
    print(f"silent network loss of the operator, {n_freezes} times …", flush=True)
    silent = measure_silent_loss(n_freezes, verbose=False)
    print(f"{'control thread':<28} {priority}")
    for name, stats, probe_stats in (
        ("baseline (loop alone)", base, base_floor),
        ("with browser + recording", st, floor),
        ("browser process + recording", ext, ext_floor),
    ):
        print(_jitter_line(name, stats))
        if probe_stats is not None:
            print(probe_stats.line("  platform floor, same time"))
    print(
        f"{'':<28} (browser process: what a user's own browser costs; with browser: playwright "
        "also runs inside this process and shares its interpreter lock)"
    )
    print(
        f"{'':<28} (platform floor: a bare Python real-time thread in a process of its own, "
        "same priority, same 2 ms grid: how late this machine wakes such a thread meanwhile)"
    )
    print(f"{'view update rate, browser process':<28} {ext_rate:.1f} Hz")
    if base.lateness_p99_s > 0:
        print(f"{'ratio p99 lateness':<28} {st.lateness_p99_s / base.lateness_p99_s:.2f}× baseline")
    print(f"{'view update rate':<28} {frames / elapsed:.1f} Hz (target ≥ 30 Hz)")
    print(
        f"{'  frames the page drew':<28} {page_fps:.1f} per second (requestAnimationFrame while "
        "the robot moves: this headless Chromium renders WebGL in software, without a GPU)"
    )
    if latencies:
        lat_ms = sorted(v * 1e3 for v in latencies)
        if from_event:
            ev = sorted(v * 1e3 for v in from_event)
            print(
                f"{'key W → waypoint stored':<28} median {statistics.median(ev):.1f} ms  "
                f"p99 {float(np.percentile(ev, 99)):.1f} ms  max {ev[-1]:.1f} ms over {len(ev)} "
                "presses, from the key event's time stamp in the page (target < 100 ms)"
            )
        p99 = float(np.percentile(lat_ms, 99))
        print(
            f"{'  from keyboard.press()':<28} median {statistics.median(lat_ms):.1f} ms  "
            f"p99 {p99:.1f} ms  max {lat_ms[-1]:.1f} ms (adds playwright's key injection)"
        )
        if server_part:
            srv = sorted(v * 1e3 for v in server_part)
            print(
                f"{'  of which on the server':<28} median {statistics.median(srv):.1f} ms  "
                f"max {srv[-1]:.1f} ms (command callback → stored on the control thread); "
                "the rest is the browser and the websocket"
            )
        if page_round_trips:
            rt = sorted(v * 1e3 for v in page_round_trips)
            print(
                f"{'  baseline: page round trip':<28} median {statistics.median(rt):.1f} ms  "
                f"max {rt[-1]:.1f} ms (playwright evaluate('0'): the browser's own "
                "responsiveness while it renders in software)"
            )
    else:
        print("key W → waypoint stored: no press reached the server")
    print_silent_loss(silent)
    print(
        f"{'CPU per core':<28} "
        + "  ".join(f"{c:.0f}%" for c in cores)
        + f" | this process {cpu_self:.0f}% of a core, Chromium {cpu_chrome:.0f}%"
        + f" | load average {load[0]:.1f} on {psutil.cpu_count()} cores"
    )


def _walk(session: Any, path: Any, stop: threading.Event, rate_hz: float = 50.0) -> None:
    """Move the hand along ``path`` (control time [s] → target or None) at ``rate_hz`` [Hz],
    as a browser drag would, until ``stop`` is set or the path ends."""
    from teachapp.geometry.rotation import quat_xyzw_from_matrix

    while not stop.wait(1.0 / rate_hz):
        tick = session.view.latest
        target = None if tick is None else path(tick.t_ns * 1e-9)
        if target is None:
            break
        p_world_m, R_world = target
        quat = None if R_world is None else np.array(quat_xyzw_from_matrix(R_world.tolist()))
        session.hand.set_target(p_world_m, quat)
    session.hand.release()


FRAMES_JS = """(n) => new Promise((done) => {
  let k = 0;
  const frame = () => (++k >= n ? done(k) : requestAnimationFrame(frame));
  requestAnimationFrame(frame);
})"""
"""Resolves after the page drew ``n`` more frames."""


def screenshot(path: str | Path, *, width: int = 1400, height: int = 860) -> Path:
    """A screenshot of the live page while the hand pulls the robot into Pull-Mode, with two
    waypoints marked (for the README)."""
    from teachapp.robot.operator import linear_path
    from teachapp.safety.access import AccessToken
    from teachapp.webapp.serve import start_teach_server

    executable = _chromium()
    if executable is None:
        raise RuntimeError("chromium is missing")
    from playwright.sync_api import sync_playwright

    out = Path(path)
    with tempfile.TemporaryDirectory() as tmp:
        ts = start_teach_server(port=0, recordings_dir=Path(tmp), token=AccessToken(TOKEN))
        pw = sync_playwright().start()
        try:
            browser = pw.chromium.launch(executable_path=executable, args=list(CHROMIUM_FLAGS))
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(ts.control_url)  # the terminal's one-click link: control without typing
            if not _wait(lambda: ts.app.gate.holder is not None, 180.0):
                raise RuntimeError("the page did not take control with the link")
            cid = ts.app.gate.holder
            # A picture of the simulated robot, not a safety check: on a busy machine without
            # a GPU the page answers pings late, and the watchdog would end the pictured pull.
            # Waypoints are marked from here, not with the W key, whose camera jump (viser's
            # WASD keys, undone only once the page reports its camera) a slow page may keep.
            ts.app.liveness.stop()
            # The page answers the link's token before it has drawn the scene's backlog (its
            # meshes come on another stream): give a slow page time to draw the robot.
            page.evaluate(FRAMES_JS, 5)
            time.sleep(45.0)
            tick = ts.session.view.latest
            assert tick is not None and cid is not None
            p0 = np.array(tick.tcp_position_world_m)
            ts.app.on_waypoint(cid, None)
            pull = np.array([-0.35, -0.1, 0.0])  # [m] out of the ring: Pull-Mode
            ts.app.drag_hand(cid, p0 + pull, None, "start")
            # The hand walks on backwards at 0.2 m/s, the base follows (forces stay visible).
            walk = linear_path(
                p0 + pull, np.array([-0.2, -0.05, 0.0]), start_s=tick.t_ns * 1e-9, move_s=60.0
            )
            walking = threading.Event()
            walker = threading.Thread(target=_walk, args=(ts.session, walk, walking), daemon=True)
            walker.start()
            time.sleep(2.5)
            ts.app.on_waypoint(cid, None)
            time.sleep(1.0)
            # Hide the toasts (the software-WebGL warning of headless Chromium, waypoint toasts).
            page.add_style_tag(content="[class*=Notification-root] { display: none !important; }")
            time.sleep(1.0)
            out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(out), timeout=180_000)
            walking.set()
            walker.join()
            browser.close()
        finally:
            pw.stop()
            ts.close()
    return out
