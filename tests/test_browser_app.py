"""The teaching page in a real browser: headless Chromium driven by playwright.

One server and one browser for the module: the main page, then one tab through a freezable
proxy for the token link and the liveness test. Chromium comes from Debian
(``apt-get install chromium``; ``make test`` installs it when run as root). Without it these
tests skip locally and FAIL when ``CI=true``, so CI cannot silently lose them.
"""

from __future__ import annotations

import io
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
from webapp_helpers import tick_after

from teachapp.recording.reader import load_recording
from teachapp.safety.access import AccessToken
from teachapp.webapp.headless import CHROMIUM_FLAGS, find_chromium
from teachapp.webapp.serve import TeachServer, start_teach_server
from teachapp.webapp.url_token import control_link

pytestmark = pytest.mark.browser

DX = np.array([0.1, 0.0, 0.0])  # [m] a hand offset
TOKEN = "browser-token-42"


def chromium_or_skip() -> str:
    """Path of Chromium and playwright; skip when missing, fail under CI=true."""
    path = find_chromium()
    if path is None and Path("/usr/bin/chromium").exists():
        path = "/usr/bin/chromium"
    missing = []
    if path is None:
        missing.append("chromium (Debian: apt-get install chromium)")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        missing.append("python playwright (pip install playwright)")
    if missing:
        message = "browser tests need " + " and ".join(missing)
        if os.environ.get("CI") == "true":
            pytest.fail(message + " — CI=true, so this is an error, not a skip")
        pytest.skip(message)
    assert path is not None
    return path


def wait_until(cond: Callable[[], bool], timeout_s: float = 30.0, what: str = "") -> None:
    t_end = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > t_end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


@pytest.fixture(scope="module")
def chromium(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """(server, browser): a teaching server with a known token and headless Chromium."""
    executable = chromium_or_skip()
    from playwright.sync_api import sync_playwright

    rec_dir = tmp_path_factory.mktemp("recordings")
    # Headless Chromium drawing in software on a busy 2-core machine reads its websocket late
    # (its renderer applies back-pressure, so a ping waits behind view updates): with the 60 ms
    # production deadline the watchdog drops the hold mid-test. These tests are about the page;
    # the watchdog itself is tested in test_webapp_liveness.py (a proxy that goes silent, and
    # Chromium with its own deadline).
    ts = start_teach_server(
        port=0, recordings_dir=rec_dir, token=AccessToken(TOKEN), liveness_deadline_s=2.0
    )
    pw = sync_playwright().start()
    browser = pw.chromium.launch(
        executable_path=executable, args=list(CHROMIUM_FLAGS), headless=True
    )
    try:
        yield ts, browser
    finally:
        browser.close()
        pw.stop()
        ts.close()


@pytest.fixture(scope="module")
def live(chromium: tuple[TeachServer, Any]) -> Any:
    """(server, page): the page loaded, the token typed, control taken."""
    ts, browser = chromium
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.goto(ts.url)
    take = page.get_by_role("button", name="Take control")
    take.wait_for(timeout=180_000)  # a busy machine without a GPU is slow
    page.locator("xpath=//label[normalize-space()='Token']/following::input[1]").fill(
        TOKEN, timeout=180_000
    )
    # A DOM click event, what a click delivers to the button (playwright's click first waits
    # for the button to be stable over frames: tens of seconds at 1-2 frames/s).
    take.dispatch_event("click", timeout=180_000)
    wait_until(lambda: ts.app.gate.holder is not None, what="the page to take control")
    yield ts, page


def robot_box_world(ts: TeachServer, tick: Any) -> np.ndarray:
    """The 8 corners (8, 3) in Σ_W [m] of the box of the robot's meshes at ``tick``: a fresh
    URDF (yourdfpy's own forward kinematics, not the page's) placed at the tick's base pose."""
    from teachapp.webapp.robot_model import view_urdf

    urdf = view_urdf(ts.session.desc)
    urdf.update_cfg(np.asarray(tick.q_rad, dtype=float))
    lo, hi = (np.asarray(v, dtype=float) for v in urdf.scene.bounds)
    corners = np.array(
        [
            [(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]]
            for i in (0, 1)
            for j in (0, 1)
            for k in (0, 1)
        ]
    )
    x, y, theta = (float(v) for v in tick.base_pose_world)
    c, s = np.cos(theta), np.sin(theta)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return corners @ R.T + np.array([x, y, 0.0])


FRAMES_JS = """(n) => new Promise((done) => {
  let k = 0;
  const frame = () => (++k >= n ? done(k) : requestAnimationFrame(frame));
  requestAnimationFrame(frame);
})"""
"""Resolves after the page drew ``n`` more frames."""


def settle(page: Any, frames: int = 3) -> None:
    """Let what the server sent arrive (0.5 s), then let the page draw ``frames`` frames:
    a page without a GPU on a busy machine draws about one a second."""
    time.sleep(0.5)
    page.evaluate(FRAMES_JS, frames)


def canvas_image(page: Any, box: Any) -> np.ndarray:
    """The canvas's pixels (H, W, 3) as a float array."""
    from PIL import Image

    clip = {k: box[k] for k in ("x", "y", "width", "height")}
    return np.asarray(Image.open(io.BytesIO(page.screenshot(clip=clip))).convert("RGB"), float)


def test_the_robot_is_drawn_where_it_is(live: tuple[TeachServer, Any]) -> None:
    """Hiding the robot's meshes changes the page's pixels, and the pixels that change lie in
    the robot's box projected through the page's own camera (pose and field of view as the
    browser reports them): the robot is drawn, where it is. Fails for a blank canvas, for a
    scene without the robot, and for a robot drawn elsewhere."""
    ts, page = live
    page.add_style_tag(content="[class*=Notification-root] { display: none !important; }")
    ts.session.release_hand()
    tick = tick_after(ts, 5)
    box = page.locator("canvas").first.bounding_box()
    assert box is not None and box["width"] > 100 and box["height"] > 100
    client = ts.server.get_clients()[ts.app.gate.holder]
    eye = np.asarray(client.camera.position, dtype=float)
    w, x, y, z = (float(v) for v in client.camera.wxyz)
    R_world_cam = pin.Quaternion(w, x, y, z).toRotationMatrix()
    uv = np.array(
        [_project(eye, R_world_cam, client.camera.fov, p, box) for p in robot_box_world(ts, tick)]
    ) - np.array([box["x"], box["y"]])
    for _ in range(6):  # a slow page may still be drawing the scene's backlog (the meshes)
        settle(page)
        shown = canvas_image(page, box)
        try:
            ts.app.scene.urdf.show_visual = False
            settle(page)
            hidden = canvas_image(page, box)
        finally:
            ts.app.scene.urdf.show_visual = True
        changed = np.max(np.abs(shown - hidden), axis=2) > 30.0
        if changed.mean() > 0.01:
            break
    rows, cols = np.nonzero(changed)
    margin_px = 8.0  # antialiasing, outlines
    (u0, v0), (u1, v1) = uv.min(axis=0) - margin_px, uv.max(axis=0) + margin_px
    inside = (cols >= u0) & (cols <= u1) & (rows >= v0) & (rows <= v1)
    area_px = (u1 - u0) * (v1 - v0)
    assert len(rows) > 0.05 * area_px, "hiding the robot hardly changed the page"
    assert float(inside.mean()) > 0.97, "pixels changed outside the robot's projected box"


def _project(
    eye: np.ndarray, R_world_cam: np.ndarray, fov_rad: float, p_world: np.ndarray, box: Any
) -> tuple[float, float]:
    """Pixel of a world point for a pinhole camera at ``eye`` with orientation ``R_world_cam``
    (viser's camera axes: x right, y down, z forward; vertical field of view ``fov_rad``)."""
    p_cam = R_world_cam.T @ (np.asarray(p_world) - eye)
    f_px = (box["height"] / 2) / np.tan(fov_rad / 2)
    return (
        box["x"] + box["width"] / 2 + f_px * p_cam[0] / p_cam[2],
        box["y"] + box["height"] / 2 + f_px * p_cam[1] / p_cam[2],
    )


def test_dragging_the_gizmo_moves_the_robot(live: tuple[TeachServer, Any]) -> None:
    """A mouse drag on the gizmo's x arrow at the TCP sets the spring hand's target; the TCP
    follows it (it moves along the target offset), and letting go releases the hand."""
    from teachapp.webapp.app import GIZMO_SCALE

    ts, page = live
    ts.session.reset_protective_stop()
    client = ts.server.get_clients()[ts.app.gate.holder]
    eye = np.asarray(client.camera.position, dtype=float)  # as the browser reports it
    w, x, y, z = (float(v) for v in client.camera.wxyz)
    R_world_cam = pin.Quaternion(w, x, y, z).toRotationMatrix()
    time.sleep(0.3)
    box = page.locator("canvas").first.bounding_box()
    tick = ts.session.view.latest
    assert tick is not None
    p0 = np.array(tick.tcp_position_world_m)
    qx, qy, qz, qw = (float(v) for v in tick.tcp_quat_world_xyzw)
    x_axis = pin.Quaternion(qw, qx, qy, qz).toRotationMatrix()[:, 0]
    grabbed = None
    for frac in (0.9, 0.85, 0.95, 0.8):
        grab = p0 + x_axis * GIZMO_SCALE * frac
        u, v = _project(eye, R_world_cam, client.camera.fov, grab, box)
        page.mouse.move(u, v)
        page.mouse.down()
        for k in range(1, 11):
            page.mouse.move(u - 5 * k, v + 2 * k)
            time.sleep(0.03)
        target = ts.session.hand.target(0.0)
        if target is not None and np.linalg.norm(target[0] - p0) > 0.02:
            grabbed = target[0] - p0
            break
        page.mouse.up()
        time.sleep(0.2)
    assert grabbed is not None, "no drag of the gizmo's translation arrow reached the server"

    def halfway_along_the_drag() -> bool:
        # The TCP follows the target: it has gone half of the dragged offset along it (how fast
        # depends on the spring and on this machine's load, not asserted here).
        tick = ts.session.view.latest
        assert tick is not None
        moved = np.array(tick.tcp_position_world_m) - p0
        return float(moved @ grabbed) > 0.5 * float(grabbed @ grabbed)

    wait_until(halfway_along_the_drag, what="the TCP to follow the dragged target")
    page.mouse.up()
    wait_until(lambda: not ts.session.hand.holding, what="release at drag end")


def test_keys_r_www_r_make_recording_with_three_waypoints(live: tuple[TeachServer, Any]) -> None:
    """Pressing R, W three times, R in the page writes one recording with three waypoints."""
    ts, page = live
    before = set(ts.session.recordings_dir.glob("*.mcap"))
    page.keyboard.press("r")
    wait_until(lambda: ts.session.recording_path is not None, what="recording to start")
    for k in range(3):
        n = len(ts.session.waypoints)
        time.sleep(ts.app.commands.debounce.window_s + 0.15)
        page.keyboard.press("w")
        wait_until(lambda n=n: len(ts.session.waypoints) == n + 1, what=f"waypoint {k + 1}")
    time.sleep(ts.app.commands.debounce.window_s + 0.15)
    page.keyboard.press("r")
    wait_until(lambda: ts.session.recording_path is None, what="recording to stop")
    (new,) = set(ts.session.recordings_dir.glob("*.mcap")) - before
    assert len(load_recording(new).waypoints) == 3


def test_key_g_closes_then_opens_the_gripper(live: tuple[TeachServer, Any]) -> None:
    """G in the page: a waypoint carrying gripper_close and the gripper closed; G again opens."""
    ts, page = live
    for want in ("gripper_close", "gripper_open"):
        n = len(ts.session.waypoints)
        time.sleep(ts.app.commands.debounce.window_s + 0.15)
        page.keyboard.press("g")
        wait_until(lambda n=n: len(ts.session.waypoints) == n + 1, what=f"G ({want})")
        assert ts.session.waypoints[-1].action.kind.value == want
    wait_until(lambda: not ts.session.last_tick().gripper_closed, what="gripper open")


def test_closing_the_page_releases_the_hand(live: tuple[TeachServer, Any]) -> None:
    """The holder's browser goes away while holding the hand: the hand is released, the robot
    halted (zero joint speed) and control is free."""
    ts, page = live
    cid = ts.app.gate.holder
    assert cid is not None
    tick = ts.session.view.latest
    assert tick is not None
    ts.app.drag_hand(cid, np.array(tick.tcp_position_world_m) + DX, None, "start")
    assert ts.session.hand.holding
    page.close()
    wait_until(lambda: not ts.session.hand.holding, what="release on disconnect")
    assert ts.app.gate.holder is None
    wait_until(lambda: ts.session.halted, what="the robot halted")
    tick = tick_after(ts)  # computed after the halt, in the control process
    assert np.allclose(tick.qd_rad_s, 0.0)


@dataclass
class LinkedTab:
    """A tab of the module's browser whose connections pass a TCP proxy that can go silent (a
    pulled cable); ``client_id`` of the page it shows, once one is loaded."""

    page: Any
    proxy: Any
    client_id: int | None = None

    def open(self, ts: TeachServer, token_text: str) -> int:
        """Load the link ``serve`` prints (``/?token=…``) with ``token_text``, through the
        proxy; the new page's client id once its control panel is built."""
        before = set(ts.server.get_clients())
        self.page.goto(control_link(f"http://127.0.0.1:{self.proxy.port}", token_text))
        wait_until(lambda: set(ts.server.get_clients()) - before, 180.0, "the page to connect")
        (cid,) = set(ts.server.get_clients()) - before
        wait_until(lambda: cid in ts.app._panels, what="its control panel")
        self.client_id = cid
        return cid


@pytest.fixture(scope="module")
def linked(chromium: tuple[TeachServer, Any]) -> Any:
    """One tab through a freezable proxy (these tests run after the page of ``live`` closed:
    one page drawing at a time on a machine without a GPU)."""
    from teachapp.bench.silent_loss import FreezableProxy

    ts, browser = chromium
    proxy = FreezableProxy(ts.server.get_port())
    proxy.start()
    tab = LinkedTab(browser.new_page(viewport={"width": 1024, "height": 700}), proxy)
    try:
        yield tab
    finally:
        proxy.thaw()
        tab.page.close()
        proxy.close()


def test_the_link_with_the_token_gives_control_in_one_click(
    chromium: tuple[TeachServer, Any], linked: LinkedTab
) -> None:
    """A link with a wrong token leaves its page watching, with a toast that says so; opening
    the link serve prints holds control without typing, and the page says so."""
    ts, _ = chromium
    wrong_id = linked.open(ts, "not-the-token")
    linked.page.get_by_text("Wrong token").first.wait_for(timeout=180_000)
    assert not ts.app.gate.holds(wrong_id)
    cid = linked.open(ts, TOKEN)
    wait_until(lambda: ts.app.gate.holds(cid), 180.0, "the link's page to take control")
    linked.page.get_by_text("You hold control").first.wait_for(timeout=180_000)


def test_chromium_answers_pings_while_its_page_is_busy(
    chromium: tuple[TeachServer, Any], linked: LinkedTab
) -> None:
    """The link's page through the proxy: with its main thread blocked for 1.5 s its network
    stack still answers every ping (pongs keep coming, no loss, the hand still held); frozen,
    it loses control; back, its page says why."""
    ts, _ = chromium
    client_id = linked.client_id
    if client_id is None or client_id not in ts.server.get_clients():
        client_id = linked.open(ts, TOKEN)
    wait_until(lambda: ts.app.gate.holds(client_id), 180.0, "the link's page to take control")
    watchdog = ts.app.liveness
    period_s, deadline_s = watchdog.period_s, watchdog.deadline_s
    # The property: pongs do not wait for the page's main thread, blocked here for 1.5 s. A
    # 0.5 s deadline (three times shorter than the block) keeps that test sharp and is not
    # tripped by the hundreds of ms a loaded 2-core machine was seen to starve Chromium's
    # network process while its renderer spins and the control process runs real-time; the
    # 60 ms production deadline and its release time are tested through the proxy in
    # test_webapp_liveness.py.
    try:
        watchdog.set_timing(period_s, 0.5)
        ts.session.reset_protective_stop()
        tick = ts.session.view.latest
        assert tick is not None
        p = np.asarray(tick.tcp_position_world_m) + np.array([0.05, 0.0, 0.0])
        assert ts.app.drag_hand(client_id, p, None, "start")
        n_lost, pongs = len(watchdog.losses), watchdog.stats.pongs
        linked.page.evaluate(
            "() => { const t = performance.now(); while (performance.now() - t < 1500) {} }"
        )
        assert watchdog.losses[n_lost:] == []
        assert watchdog.stats.pongs >= pongs + 20
        assert ts.session.hand.holding and ts.app.gate.holds(client_id)
        print(f"\npongs while the page was blocked: {watchdog.stats.pongs - pongs}")
        linked.proxy.freeze()
        wait_until(lambda: not ts.session.hand.holding, what="the hand to be released")
        assert ts.app.gate.holder is None
        linked.proxy.thaw()
        # The server's side first: the page is still the same client and its panel says why.
        panel = ts.app._panels[client_id]
        wait_until(lambda: "Control was released" in panel.role.content, what="the panel's why")
        assert client_id in ts.server.get_clients(), "the page reconnected instead of resuming"
        # Then the page: a software-drawn page starved of CPU may take long to catch up with
        # what was held back (one clean CI run took over 30 s); patience, not a speed claim.
        linked.page.get_by_text("Control was released").first.wait_for(timeout=120_000)
    finally:
        linked.proxy.thaw()
        watchdog.set_timing(period_s, deadline_s)
