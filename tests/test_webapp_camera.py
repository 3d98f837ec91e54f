"""The first view: the camera frames the robot, its circles and the arrows' room.

The oracle projects through a camera built only from the returned eye, look-at point and field
of view (the textbook look-at construction), not from the framing code's own basis.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import viser
from hypothesis import given, settings
from hypothesis import strategies as st

from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription, T_world_base
from teachapp.recording.records import TickRecord
from teachapp.robot.sim import start_pose_behind
from teachapp.webapp.camera import PANEL_PX, VIEWPORT_PX, box_corners, frame_box
from teachapp.webapp.robot_model import view_urdf
from teachapp.webapp.scene import RobotScene

DESC = RobotDescription()


def pixels(position: np.ndarray, look_at: np.ndarray, fov_rad: float, p: np.ndarray) -> np.ndarray:
    """Pixels (u right, v down) of world points ``p`` (N, 3) on a VIEWPORT_PX page for a
    pinhole camera at ``position`` looking at ``look_at`` with +z up (gluLookAt)."""
    forward = (look_at - position) / np.linalg.norm(look_at - position)
    side = np.cross(forward, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    up = np.cross(side, forward)
    rel = np.asarray(p) - position
    depth = rel @ forward
    assert np.all(depth > 0), "a point behind the camera"
    w, h = VIEWPORT_PX
    f_px = (h / 2) / math.tan(fov_rad / 2)
    return np.stack((w / 2 + f_px * (rel @ side) / depth, h / 2 - f_px * (rel @ up) / depth), 1)


boxes = st.tuples(
    st.floats(-3, 3),
    st.floats(-3, 3),
    st.floats(0, 1),
    st.floats(0.05, 3),
    st.floats(0.05, 3),
    st.floats(0.05, 2),
)


@settings(max_examples=60, deadline=None)
@given(box=boxes)
def test_the_box_fills_the_page_left_of_the_panel(box: tuple[float, ...]) -> None:
    """Every corner of the framed box is on the page left of the control panel, and the box is
    as large as the margin allows: it reaches 85 % of the free width or height (to 1 %)."""
    x, y, z, dx, dy, dz = box
    lo, hi = np.array([x, y, z]), np.array([x + dx, y + dy, z + dz])
    pose = frame_box(lo, hi)
    uv = pixels(pose.position, pose.look_at, pose.fov_rad, box_corners(lo, hi))
    w, h = VIEWPORT_PX
    free = w - PANEL_PX
    assert np.all(uv[:, 0] >= 0) and np.all(uv[:, 0] <= free)
    assert np.all(uv[:, 1] >= 0) and np.all(uv[:, 1] <= h)
    # Tight: the box touches the margin on one side (of the free part's centre).
    reach_u = float(np.max(np.abs(uv[:, 0] - free / 2))) / (free / 2)
    reach_v = float(np.max(np.abs(uv[:, 1] - h / 2))) / (h / 2)
    assert max(reach_u, reach_v) == pytest.approx(0.85, abs=0.01)


def test_the_scene_extent_holds_the_robot_the_circles_and_the_tool() -> None:
    """The box the first view frames holds the robot's meshes, the outer circle r_o around
    the arm base at the tool's height, and the tool's point (independent kinematics), for a
    base turned and moved on the floor."""
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        r_o = 0.8
        scene = RobotScene(server, DESC, view_urdf(DESC), r_inner_m=0.48, r_outer_m=r_o)
        q = start_pose_behind(DESC)
        base = np.array([1.5, -0.7, 0.6])  # x [m], y [m], θ [rad]
        T_wb = T_world_base(base)
        tcp_w = (T_wb @ np.append(ArmKinematics(DESC).update(q).p_ee_base_m, 1.0))[:3]
        tick = TickRecord(t_ns=0, q_rad=q, base_pose_world=base, tcp_position_world_m=tcp_w)
        lo, hi = scene.extent_world(tick)
        ap_w = (T_wb @ np.append(DESC.mount.anchor_base_m, 1.0))[:3]
        angles = np.linspace(0, 2 * math.pi, 37)
        ring = ap_w + r_o * np.stack((np.cos(angles), np.sin(angles), 0 * angles), 1)
        ring[:, 2] = tcp_w[2]
        urdf = view_urdf(DESC)
        urdf.update_cfg(q)
        mesh_lo, mesh_hi = (np.asarray(v) for v in urdf.scene.bounds)
        mesh_w = box_corners(mesh_lo, mesh_hi) @ T_wb[:3, :3].T + T_wb[:3, 3]
        for p in (*ring, tcp_w, *mesh_w):
            assert np.all(p >= lo - 1e-9) and np.all(p <= hi + 1e-9), p
        assert hi[2] >= tcp_w[2] + 0.2  # room above the tool for the arrows
    finally:
        server.stop()
