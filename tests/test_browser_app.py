"""The teaching page in a real browser: headless Chromium driven by playwright.

One server and one browser page for the module. Chromium comes from Debian
(``apt-get install chromium``; ``make test`` installs it when run as root). Without it these
tests skip locally and FAIL when ``CI=true``, so CI cannot silently lose them.
"""

from __future__ import annotations

import io
import os
import time
from collections.abc import Callable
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


def wait_until(cond: Callable[[], bool], timeout_s: float = 10.0, what: str = "") -> None:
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
    take.click(timeout=180_000)
    wait_until(lambda: ts.app.gate.holder is not None, what="the page to take control")
    yield ts, page


def open_page(ts: TeachServer, browser: Any, url: str) -> tuple[Any, int]:
    """A new page at ``url`` and its client id, once its control panel is built."""
    before = set(ts.server.get_clients())
    page = browser.new_page(viewport={"width": 1024, "height": 700})
    page.goto(url)
    page.get_by_role("button", name="Take control").wait_for(timeout=180_000)
    wait_until(lambda: set(ts.server.get_clients()) - before, what="the new page to connect")
    (cid,) = set(ts.server.get_clients()) - before
    wait_until(lambda: cid in ts.app._panels, what="its control panel")
    return page, cid


def test_the_link_with_the_token_gives_control_in_one_click(
    live: tuple[TeachServer, Any], chromium: tuple[TeachServer, Any]
) -> None:
    """Opening the link serve prints (``/?token=…``) holds control without typing, and the
    page says so; a link with a wrong token leaves its page watching. (The page that held
    control gets it back afterwards, for the tests below.)"""
    ts, browser = chromium
    first = ts.app.gate.holder
    assert first is not None
    wrong, wrong_id = open_page(ts, browser, control_link(ts.url, "not-the-token"))
    try:
        wait_until(lambda: "Wrong token" in wrong.content(), what="the wrong link's toast")
        assert not ts.app.gate.holds(wrong_id)
    finally:
        wrong.close()
    page, cid = open_page(ts, browser, ts.control_url)
    try:
        wait_until(lambda: ts.app.gate.holds(cid), what="the link's page to take control")
        page.get_by_text("You hold control").first.wait_for(timeout=10_000)
    finally:
        page.close()
        wait_until(lambda: not ts.app.gate.holds(cid), what="the link's page to let go")
        assert ts.app.take_control(first, TOKEN)  # (the watchdog may have released it meanwhile)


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
    time.sleep(0.5)
    tick = ts.session.view.latest
    assert tick is not None
    moved = np.array(tick.tcp_position_world_m) - p0
    assert float(moved @ grabbed) > 0.5 * float(grabbed @ grabbed)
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
    wait_until(lambda: not ts.session.hand.holding, timeout_s=5.0, what="release on disconnect")
    assert ts.app.gate.holder is None
    wait_until(lambda: ts.session.halted, what="the robot halted")
    tick = tick_after(ts)  # computed after the halt, in the control process
    assert np.allclose(tick.qd_rad_s, 0.0)
