"""The gizmo as the browser drives it: viser's own messages over a real websocket.

One ``teachapp serve`` for the module (port 0, loopback, simulated robot under the controller).
A websocket client speaking viser's protocol takes control (token text, button click) and
sends the gizmo's drag messages, so the callback viser runs (and its reading of viser's
``wxyz`` order) is what is tested. The oracle is the physics of the spring hand: turning the
gizmo about an axis twists the tool about that axis (an operator torque along it, sign
included); moving it pulls the tool along the move (an operator force along it).
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pinocchio as pin
import pytest
from viser import _messages
from webapp_helpers import module_server, tick_after, wait_until

from teachapp.bench.silent_loss import FreezableProxy, ViserPeer
from teachapp.webapp.serve import TeachServer

TOKEN = "gizmo-token-5"
TURN_RAD = 0.3  # [rad] a turn of the gizmo
MOVE_M = 0.05  # [m] a move of the gizmo


# These tests are about the gizmo, not liveness: a peer starved of CPU on a loaded machine must
# not lose the hand to the 60 ms liveness watchdog mid-drag (as the browser page tests do).
ts = module_server(TOKEN, liveness_deadline_s=2.0)


class Browser:
    """A websocket client that sends what viser's page sends."""

    def __init__(self, ts: TeachServer) -> None:
        """Connects; the toasts the server sends it are kept in ``peer.kept``."""
        self.ts = ts
        self.loop_owner = FreezableProxy(ts.server.get_port())  # only its event loop is used
        self.loop_owner.start()
        before = set(ts.server.get_clients())
        self.peer = ViserPeer(
            self.loop_owner.loop, ts.server.get_port(), keep=frozenset({"NotificationShowMessage"})
        )
        self.peer.connect()
        wait_until(lambda: set(ts.server.get_clients()) - before, "the client to connect")
        (self.client_id,) = set(ts.server.get_clients()) - before
        wait_until(lambda: self.client_id in ts.app._panels, "the client's control panel")

    def take_control(self) -> None:
        panel = self.ts.app._panels[self.client_id]
        assert panel.token is not None
        self.peer.send(_messages.GuiUpdateMessage(panel.token._impl.uuid, {"value": TOKEN}))
        self.peer.send(_messages.GuiUpdateMessage(panel.take._impl.uuid, {"value": True}))
        wait_until(lambda: self.ts.app.gate.holds(self.client_id), "control to be taken")

    def drag(self, position_m: np.ndarray, wxyz: tuple[float, ...], phase: str) -> None:
        """One step of a gizmo drag, as viser's page sends it (start, update, end)."""
        if phase == "start":
            self.peer.send(_messages.TransformControlsDragStartMessage("/hand"))
        position = tuple(float(v) for v in position_m)
        wxyz4 = (float(wxyz[0]), float(wxyz[1]), float(wxyz[2]), float(wxyz[3]))
        self.peer.send(_messages.TransformControlsUpdateMessage("/hand", wxyz4, position))
        if phase == "end":
            self.peer.send(_messages.TransformControlsDragEndMessage("/hand"))

    def close(self) -> None:
        self.peer.close()
        self.loop_owner.close()


@pytest.fixture()
def browser(ts: TeachServer) -> Iterator[Browser]:
    ts.session.release_hand()
    ts.session.reset_protective_stop()
    b = Browser(ts)
    b.take_control()
    yield b
    b.close()
    ts.app.release_control(b.client_id)
    ts.session.release_hand()


def tcp_pose_world(ts: TeachServer) -> tuple[np.ndarray, np.ndarray]:
    """The TCP's position [m] and rotation matrix in Σ_W once the robot is at rest (hand
    released; the previous test's drag may still be dying out)."""
    t_end = time.monotonic() + 10.0
    tick = tick_after(ts, 5)
    while float(np.max(np.abs(tick.qd_rad_s))) > 1e-4 and time.monotonic() < t_end:
        tick = tick_after(ts, 5)
    x, y, z, w = (float(v) for v in tick.tcp_quat_world_xyzw)
    return np.array(tick.tcp_position_world_m), pin.Quaternion(w, x, y, z).toRotationMatrix()


def wxyz_of(R: np.ndarray) -> tuple[float, float, float, float]:
    """viser's (w, x, y, z) of a rotation matrix (pinocchio's quaternion, reordered)."""
    q = pin.Quaternion(R)
    return (q.w, q.x, q.y, q.z)


def wait_for_the_target(ts: TeachServer, position_world_m: np.ndarray, R_world: np.ndarray) -> None:
    """Until the hand holds at the dragged pose: viser runs the drag's start and its update as
    two callbacks, and on a loaded machine the update may come well after the start."""

    def at_target() -> bool:
        target = ts.session.hand.target(time.monotonic())
        if target is None or target[1] is None:
            return False
        p, R = target
        return bool(np.allclose(p, position_world_m, atol=1e-9) and np.allclose(R, R_world))

    wait_until(at_target, "the hand to hold at the dragged pose")


def operator_wrench_world(ts: TeachServer) -> tuple[np.ndarray, np.ndarray]:
    """(force [N], torque [N·m]) the operator applies, in Σ_W, a few ticks from now."""
    tick = tick_after(ts, 5)
    theta = float(tick.base_pose_world[2])
    R_wb = pin.rpy.rpyToMatrix(0.0, 0.0, theta)
    w = np.asarray(tick.wrench_ext_base, dtype=float)
    return R_wb @ w[:3], R_wb @ w[3:]


@pytest.mark.parametrize("axis", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0)])
def test_turning_the_gizmo_twists_the_tool_about_that_axis(
    ts: TeachServer, browser: Browser, axis: tuple[float, float, float]
) -> None:
    """A drag that turns the gizmo by +0.3 rad about a world axis (without moving it) is an
    operator torque along that axis, positive, nearly without a component across it, and
    nearly no force; letting go releases the hand."""
    a = np.array(axis)
    p0, R0 = tcp_pose_world(ts)
    turned = wxyz_of(pin.exp3(TURN_RAD * a) @ R0)  # turned about a, in Σ_W
    browser.drag(p0, turned, "start")
    wait_for_the_target(ts, p0, pin.exp3(TURN_RAD * a) @ R0)
    force, torque = operator_wrench_world(ts)
    browser.drag(p0, turned, "end")
    along = float(torque @ a)
    across = float(np.linalg.norm(torque - along * a))
    assert along > 0.5, f"torque {torque} N·m is not about +{a}"
    assert across < 0.1 * along
    assert float(np.linalg.norm(force)) < 1.0  # [N] the hand did not move
    wait_until(lambda: not ts.session.hand.holding, "the drag's end to release the hand")


def test_moving_the_gizmo_pulls_the_tool_along(ts: TeachServer, browser: Browser) -> None:
    """A drag that moves the gizmo 5 cm (without turning it) is an operator force along the
    move, and hardly any torque."""
    p0, R0 = tcp_pose_world(ts)
    move = np.array([0.0, MOVE_M, 0.0])
    browser.drag(p0 + move, wxyz_of(R0), "start")
    wait_for_the_target(ts, p0 + move, R0)
    force, torque = operator_wrench_world(ts)
    browser.drag(p0 + move, wxyz_of(R0), "end")
    along = float(force @ move) / MOVE_M
    assert along > 1.0, f"force {force} N is not along the move"
    assert float(np.linalg.norm(force - along * move / MOVE_M)) < 0.2 * along
    assert float(np.linalg.norm(torque)) < 0.05 * along  # [N·m] vs [N]: a lever under 5 cm


def test_a_watchers_drag_does_nothing(ts: TeachServer, browser: Browser) -> None:
    """Another page's gizmo drag, without control, neither grabs the hand nor moves it; that
    page is told it is watching."""
    other = Browser(ts)
    try:
        p0, R0 = tcp_pose_world(ts)
        other.drag(p0 + np.array([0.1, 0.0, 0.0]), wxyz_of(R0), "start")
        wait_until(
            lambda: any("Watching" in str(m) for m in other.peer.kept), "the watcher's toast"
        )
        force, _ = operator_wrench_world(ts)
        assert not ts.session.hand.holding
        assert float(np.linalg.norm(force)) < 0.5  # [N] the sensor's noise, no spring
    finally:
        other.close()
