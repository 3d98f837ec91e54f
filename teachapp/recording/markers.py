"""The 3D overlay of a recording (``/teach/markers``, visualization_msgs/msg/MarkerArray).

- ``zones``: the circles r_i and r_o about the arm base (base frame, at the arm base height),
  coloured by the mode the controller is in;
- ``forces``: the operator force and the feedback force as arrows from the EE
  (base frame, 1 cm per N);
- ``waypoints``: each marked waypoint as a small frame (x red, y green, z blue) and its label
  (world frame); a withdrawn waypoint's frame and label are DELETE markers (same ns and id) in
  every array after its withdrawal, so that a viewer that kept them drops them, also after a
  seek past the withdrawal.

Written at a low rate (10 Hz by default): the overlay is for looking, the numbers are in the
other topics.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from teachapp.kinematics.mobile_manipulator import RobotDescription, T_world_base
from teachapp.recording.messages import Marker
from teachapp.recording.records import TickRecord, WaypointRecord
from teachapp.recording.topics import FRAME_BASE, FRAME_WORLD

ARROW = 0
SPHERE = 2
LINE_STRIP = 4
LINE_LIST = 5
TEXT_VIEW_FACING = 9
ADD = 0  # visualization_msgs/msg/Marker actions
DELETE = 2

CIRCLE_SEGMENTS = 64
FORCE_SCALE_M_PER_N = 0.01  # [m/N] arrow length per newton
WAYPOINT_AXIS_M = 0.08  # [m] length of the axes drawn at a waypoint
_MODE_RGBA = {
    "ur": (0.2, 0.8, 0.2, 0.9),
    "pull": (0.95, 0.6, 0.1, 0.9),
    "push": (0.2, 0.5, 0.95, 0.9),
}
_GREY = (0.6, 0.6, 0.6, 0.6)


class MarkerBuilder:
    """Builds the marker array of one instant from the latest tick and the waypoints so far."""

    def __init__(self, desc: RobotDescription, r_inner_m: float, r_outer_m: float) -> None:
        self.desc = desc
        self.anchor_base_m = np.array(desc.mount.anchor_base_m, dtype=float)
        yaw = desc.mount.mount_yaw_rad
        c, s = math.cos(yaw), math.sin(yaw)
        self.T_base_arm = np.array(
            [
                [c, -s, 0.0, self.anchor_base_m[0]],
                [s, c, 0.0, self.anchor_base_m[1]],
                [0.0, 0.0, 1.0, self.anchor_base_m[2]],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
        self.circles = [self._circle(r) for r in (r_inner_m, r_outer_m)]
        self._standing: list[tuple[int, Marker, Marker]] = []
        """(WaypointRecord.index, frame, label) of each waypoint not withdrawn, in marked order."""
        self._deleted: list[Marker] = []
        """DELETE markers of the withdrawn waypoints' frames and labels."""
        self._next_id = 0

    def _circle(self, radius_m: float) -> list[tuple[float, float, float]]:
        ax, ay, az = (float(v) for v in self.anchor_base_m)
        return [
            (
                ax + radius_m * math.cos(2 * math.pi * i / CIRCLE_SEGMENTS),
                ay + radius_m * math.sin(2 * math.pi * i / CIRCLE_SEGMENTS),
                az,
            )
            for i in range(CIRCLE_SEGMENTS + 1)
        ]

    def add_waypoint(self, wp: WaypointRecord) -> None:
        """Draw a waypoint: its TCP frame in the world frame and its label."""
        T_world_arm = T_world_base(wp.base_pose_world) @ self.T_base_arm
        p_world = T_world_arm[:3, :3] @ np.asarray(wp.tcp_position_arm_m) + T_world_arm[:3, 3]
        R_world_tcp = T_world_arm[:3, :3] @ pin.exp3(np.asarray(wp.tcp_rotvec_arm_rad, dtype=float))
        points: list[tuple[float, float, float]] = []
        colors: list[tuple[float, float, float, float]] = []
        for axis, rgba in zip(range(3), ((1, 0, 0, 1), (0, 1, 0, 1), (0, 0, 1, 1)), strict=True):
            tip = p_world + WAYPOINT_AXIS_M * R_world_tcp[:, axis]
            points += [tuple(p_world.tolist()), tuple(tip.tolist())]
            colors += [rgba, rgba]
        n = self._next_id
        self._next_id += 1
        frame = Marker(
            ns="waypoints",
            id=n,
            type=LINE_LIST,
            frame_id=FRAME_WORLD,
            scale=(0.01, 0.0, 0.0),
            points_m=points,
            colors_rgba=colors,
        )
        label_pos = (float(p_world[0]), float(p_world[1]), float(p_world[2]) + 0.06)
        label = Marker(
            ns="waypoint_labels",
            id=n,
            type=TEXT_VIEW_FACING,
            frame_id=FRAME_WORLD,
            position_m=label_pos,
            scale=(0.0, 0.0, 0.05),
            text=f"{wp.index}: {wp.label}" if wp.label else str(wp.index),
        )
        self._standing.append((wp.index, frame, label))

    def remove_waypoint(self, index: int) -> None:
        """Withdraw waypoint ``index``: the latest standing one with that index, the rule of
        :func:`teachapp.recording.standing.standing_waypoints`. Its frame and label become
        DELETE markers; an index that does not stand changes nothing."""
        for k in range(len(self._standing) - 1, -1, -1):
            if self._standing[k][0] == index:
                _, *drawn = self._standing.pop(k)
                self._deleted += [
                    Marker(ns=m.ns, id=m.id, type=m.type, frame_id=m.frame_id, action=DELETE)
                    for m in drawn
                ]
                return

    @property
    def waypoint_markers(self) -> list[Marker]:
        """The standing waypoints' frames and labels, then the withdrawn ones' DELETE markers."""
        return [m for _, frame, label in self._standing for m in (frame, label)] + self._deleted

    def build(self, tick: TickRecord) -> list[Marker]:
        """Markers of this instant: zones (coloured by mode), force arrows, waypoint frames."""
        rgba = _MODE_RGBA.get(tick.mode, _GREY)
        inner_rgba = rgba if tick.mode == "push" else _GREY
        outer_rgba = rgba if tick.mode in ("pull", "ur") else _GREY
        markers = [
            Marker(
                ns="zones",
                id=0,
                type=LINE_STRIP,
                frame_id=FRAME_BASE,
                scale=(0.01, 0.0, 0.0),
                color_rgba=inner_rgba,
                points_m=self.circles[0],
            ),
            Marker(
                ns="zones",
                id=1,
                type=LINE_STRIP,
                frame_id=FRAME_BASE,
                scale=(0.01, 0.0, 0.0),
                color_rgba=outer_rgba,
                points_m=self.circles[1],
            ),
        ]
        # EE in Σ_B: the TCP world position brought back through the base pose.
        T_wb = T_world_base(tick.base_pose_world)
        p_ee_base = T_wb[:3, :3].T @ (np.asarray(tick.tcp_position_world_m) - T_wb[:3, 3])
        start = tuple(p_ee_base.tolist())
        for k, (wrench, color) in enumerate(
            (
                (tick.wrench_ext_base, (1.0, 0.2, 0.2, 1.0)),
                (tick.wrench_feedback_base, (0.6, 0.2, 1.0, 1.0)),
            )
        ):
            tip = tuple((p_ee_base + FORCE_SCALE_M_PER_N * np.asarray(wrench[:3])).tolist())
            markers.append(
                Marker(
                    ns="forces",
                    id=k,
                    type=ARROW,
                    frame_id=FRAME_BASE,
                    scale=(0.015, 0.03, 0.04),
                    color_rgba=color,
                    points_m=[start, tip],
                )
            )
        return markers + self.waypoint_markers
