"""The 3D scene of the teaching page: robot, base, zone circles, arrows, trail, waypoints.

Scene tree (viser conventions: +Z up, ``wxyz`` quaternions, metres)::

    /floor                      grid on z = 0 (Σ_W)
    /trail                      the base's path on the floor
    /base                       Σ_B in Σ_W (moved to the base pose each frame)
      /base/robot               the robot URDF (root link ``base`` = Σ_B: the MiR-like base
                                with its yellow front marker, the pedestal, the UR arm)
      /base/anchor              anchor point AP (arm base O_M)
      /base/zones               circles r_i, r_o around O_M, at the TCP height, coloured by mode
    /forces/<kind>              force and torque arrows in Σ_W, to scale (see ``ARROWS``)
    /waypoints/wp_<k>           a frame and a label per marked waypoint
    /part                       the simulated part (a box hanging below its grasp point;
                                at the TCP while the gripper holds it), where it is
    /part_stand                 a stand from the floor up to where the part lay first

:meth:`RobotScene.update` draws one :class:`TickRecord`; the live page, the replay page and the
``.viser`` export all use it. Callers wrap it in ``server.atomic()``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
import viser
from numpy.typing import NDArray

from teachapp.geometry.rotation import (
    matrix_about_z,
    quat_wxyz_about_z,
    quat_wxyz_from_matrix,
    quat_wxyz_multiply,
    quat_xyzw_about_axis,
    xyzw_to_wxyz,
)
from teachapp.kinematics.mobile_manipulator import RobotDescription, T_base_arm, T_world_base
from teachapp.recording.records import TickRecord, WaypointRecord
from teachapp.webapp.camera import box_corners

Array = NDArray[np.float64]
RGB = tuple[int, int, int]

MODE_COLOURS: dict[str, RGB] = {
    "ur": (40, 170, 80),  # green: arm alone
    "pull": (30, 110, 230),  # blue: base follows a pull
    "push": (150, 70, 210),  # violet: base follows a push
}
MODE_LABELS: dict[str, str] = {"ur": "UR-Mode", "pull": "Pull-Mode", "push": "Push-Mode"}

FORCE_SCALE_M_PER_N = 0.01  # [m/N]: 10 N is a 10 cm arrow
TORQUE_SCALE_M_PER_NM = 0.1  # [m/(N·m)]: 1 N·m is a 10 cm arrow
MIN_ARROW_M = 0.01  # [m]: shorter arrows are hidden


@dataclass(frozen=True, slots=True)
class ArrowKind:
    """One arrow of the legend: what it shows, its colour and whether it is a torque."""

    key: str
    label: str
    colour: RGB
    torque: bool = False


ARROWS: tuple[ArrowKind, ...] = (
    ArrowKind("operator_force", "operator force f_ext", (220, 30, 30)),
    ArrowKind("operator_torque", "operator torque τ_ext", (140, 0, 0), torque=True),
    ArrowKind("spring", "virtual spring F_s (Eq. 10)", (230, 50, 160)),
    ArrowKind("elbow", "elbow pull-back f̃_q3 (Eq. 11)", (245, 140, 20)),
    ArrowKind("wrist_force", "wrist feedback force (Eq. 15)", (0, 190, 210)),
    ArrowKind("wrist_torque", "wrist feedback torque (Eq. 20)", (0, 110, 120), torque=True),
    ArrowKind("base_force", "force on the base F_mir (Eq. 7)", (225, 195, 0)),
    ArrowKind("base_torque", "torque on the base τ_mir (Eq. 7)", (130, 120, 0), torque=True),
)

BASE_HEIGHT_M = 0.35  # [m]
ZONE_LINE_M = 0.02  # [m] width of the zone circles (world units: thick from any distance)
ZONE_IDLE_RGB: RGB = (85, 85, 85)  # a circle whose mode is not on: dark grey on the light floor
ARROW_ROOM_M = 0.2  # [m] room around the TCP the first view keeps for the arrows (20 N)
TRAIL_POINTS = 400
PART_SIZE_M = (
    0.08  # [m] edge of the box drawn for the part (its grasp point: the top face's centre)
)
PART_RGB: RGB = (235, 120, 20)
PART_STAND_RGB: RGB = (150, 150, 150)
PART_STAND_SIZE_M = 0.2  # [m] edge of the stand's top
TRAIL_MIN_STEP_M = 0.01  # [m]: a new trail point every centimetre of travel


def circle_segments(radius_m: float, n: int = 96) -> Array:
    """A closed circle of radius ``radius_m`` in the xy plane as (n, 2, 3) line segments."""
    a = np.linspace(0.0, 2 * math.pi, n + 1)
    pts = np.stack((radius_m * np.cos(a), radius_m * np.sin(a), np.zeros_like(a)), axis=1)
    return np.stack((pts[:-1], pts[1:]), axis=1)


def _segment_colours(colour: RGB, n: int) -> NDArray[np.uint8]:
    """Per-vertex colours (n, 2, 3) of n line segments of one colour."""
    return np.tile(np.array(colour, dtype=np.uint8), (n, 2, 1))


def waypoint_pose_world(desc: RobotDescription, wp: WaypointRecord) -> tuple[Array, Array]:
    """TCP position [m] and orientation (w, x, y, z) in Σ_W of a waypoint.

    p_W = T_WB · T_BM · p_M from the waypoint's TCP pose in Σ_M (rotation vector) and base pose.
    """
    T_wb = T_world_base(np.asarray(wp.base_pose_world, dtype=float))
    T_bm = T_base_arm(desc.mount)
    R_wm = T_wb[:3, :3] @ T_bm.rotation
    p_w = T_wb[:3, :3] @ (T_bm.rotation @ np.asarray(wp.tcp_position_arm_m) + T_bm.translation)
    p_w = p_w + T_wb[:3, 3]
    R_w_tcp = R_wm @ pin.exp3(np.asarray(wp.tcp_rotvec_arm_rad, dtype=float))
    return p_w, np.array(quat_wxyz_from_matrix(R_w_tcp))


def arrow_vectors_world(tick: TickRecord) -> dict[str, tuple[Array, Array]]:
    """(start, end) in Σ_W [m] of every arrow of :data:`ARROWS` for one tick.

    Wrenches of a tick are in Σ_B; they are rotated by the base yaw. Forces start at the TCP;
    the base force F_mir acts along x_B and the base torque τ_mir about z, both at the base centre.
    """
    x, y, theta = (float(v) for v in tick.base_pose_world)
    R = matrix_about_z(theta)
    tcp = np.asarray(tick.tcp_position_world_m, dtype=float)
    base = np.array([x, y, BASE_HEIGHT_M + 0.05])
    fs, ts = FORCE_SCALE_M_PER_N, TORQUE_SCALE_M_PER_NM
    out: dict[str, tuple[Array, Array]] = {
        "operator_force": (tcp, tcp + fs * R @ tick.wrench_ext_base[:3]),
        "operator_torque": (tcp, tcp + ts * R @ tick.wrench_ext_base[3:]),
        "spring": (tcp, tcp + fs * R @ tick.wrench_spring_base[:3]),
        "elbow": (tcp, tcp + fs * R @ tick.wrench_elbow_base[:3]),
        "wrist_force": (tcp, tcp + fs * R @ tick.wrench_wrist_base[:3]),
        "wrist_torque": (tcp, tcp + ts * R @ tick.wrench_wrist_base[3:]),
        "base_force": (base, base + fs * R @ np.array([tick.f_mir_n, 0.0, 0.0])),
        "base_torque": (base, base + np.array([0.0, 0.0, ts * tick.tau_mir_nm])),
    }
    return out


class UrdfPoser:
    """Moves the joint frames of a :class:`viser.extras.ViserUrdf` from q, without yourdfpy.

    ``ViserUrdf.update_cfg`` recomputes yourdfpy's whole scene graph (≈ 2 ms a call here, all of
    it holding the GIL that the 500 Hz control thread needs). A revolute joint's frame in its
    parent is its URDF origin times a rotation by q about its axis: with the origin quaternion
    q_o and the axis a, wxyz = q_o ⊗ (cos q/2, a sin q/2); the position is the constant origin.
    Fixed joints never move. Falls back to ``update_cfg`` if viser's internals differ.
    """

    def __init__(self, urdf_view: Any, joint_names: tuple[str, ...]) -> None:
        self.view = urdf_view
        self._moving: list[tuple[int, Any, Array, Array]] = []  # (q index, frame, q_o, axis)
        self._fast = False
        joints = getattr(urdf_view, "_joint_map_values", None)
        frames = getattr(urdf_view, "_joint_frames", None)
        if joints is None or frames is None or len(joints) != len(frames):
            return
        index = {name: i for i, name in enumerate(joint_names)}
        for joint, frame in zip(joints, frames, strict=True):
            origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
            q_o = np.array(quat_wxyz_from_matrix(origin[:3, :3]))
            frame.position = origin[:3, 3]
            frame.wxyz = q_o
            if joint.type in ("revolute", "continuous"):
                if joint.name not in index:
                    return
                axis = np.asarray(joint.axis if joint.axis is not None else (1, 0, 0), float)
                self._moving.append((index[joint.name], frame, q_o, axis / np.linalg.norm(axis)))
            elif joint.type != "fixed":
                return
        self._fast = True
        self._last_q: Array | None = None

    def update(self, q_rad: Array) -> None:
        q = np.asarray(q_rad, dtype=float)
        if not self._fast:
            self.view.update_cfg(q)
            return
        if self._last_q is not None and np.array_equal(q, self._last_q):
            return
        self._last_q = q.copy()
        for i, frame, q_o, axis in self._moving:
            rot = xyzw_to_wxyz(quat_xyzw_about_axis(axis, float(q[i])))
            frame.wxyz = np.array(quat_wxyz_multiply(q_o, rot))


class RobotScene:
    """Everything 3D on the page, drawn from ticks; one instance per server."""

    def __init__(
        self,
        server: viser.ViserServer,
        desc: RobotDescription,
        urdf: Any,
        *,
        r_inner_m: float,
        r_outer_m: float,
        shadows: bool = False,
    ) -> None:
        """``shadows``: the default lights cast shadows on every page. Off by default: a browser
        without a GPU then draws a frame about twice as fast (``docs/benchmarks.md``, *Browser
        app*); a page can turn them on for itself (:class:`~teachapp.webapp.app.TeachApp`)."""
        from viser.extras import ViserUrdf

        self.server = server
        self.desc = desc
        self._urdf_model = urdf
        scene = server.scene
        scene.set_up_direction("+z")
        scene.configure_default_lights(enabled=True, cast_shadow=shadows)
        scene.add_grid("/floor", width=20.0, height=20.0, cell_size=0.25, section_size=1.0)
        self.base = scene.add_frame("/base", show_axes=False)
        self.urdf = ViserUrdf(server, urdf, root_node_name="/base/robot")
        self.poser = UrdfPoser(self.urdf, tuple(desc.arm.joint_names))
        ap = np.array(desc.mount.anchor_base_m, dtype=float)
        self.anchor_base_m = ap
        scene.add_icosphere("/base/anchor", radius=0.03, color=(255, 200, 0), position=ap)
        self.zones = scene.add_frame("/base/zones", show_axes=False, position=(ap[0], ap[1], ap[2]))
        self._r_inner_m = r_inner_m
        self._r_outer_m = r_outer_m
        self.circle_inner = scene.add_line_segments(
            "/base/zones/r_inner", circle_segments(r_inner_m), ZONE_IDLE_RGB, thickness=ZONE_LINE_M
        )
        self.circle_outer = scene.add_line_segments(
            "/base/zones/r_outer", circle_segments(r_outer_m), ZONE_IDLE_RGB, thickness=ZONE_LINE_M
        )
        self.badge = scene.add_label(
            "/base/zones/badge", "UR-Mode", position=(0.0, 0.0, 0.25), anchor="bottom-center"
        )
        self.arrows: dict[str, viser.ArrowsHandle] = {}
        z = np.zeros((1, 2, 3))
        for kind in ARROWS:
            self.arrows[kind.key] = scene.add_arrows(
                f"/forces/{kind.key}",
                z,
                kind.colour,
                shaft_radius=0.008 if not kind.torque else 0.006,
                head_radius=0.02,
                head_length=0.04,
                visible=False,
            )
        self._trail = np.zeros((0, 3))
        self.trail = scene.add_line_segments(
            "/trail", np.zeros((1, 2, 3)), (90, 90, 90), thickness=0.01, visible=False
        )
        self.waypoint_nodes: dict[int, tuple[viser.FrameHandle, viser.LabelHandle]] = {}
        self.part: viser.BoxHandle | None = None
        """The part's box (made at the first :meth:`set_part` with a position)."""
        self.part_stand: viser.BoxHandle | None = None
        self._part_grasp_world_m: tuple[float, float, float] | None = None
        self._mode = ""
        self._base_pose = (math.nan, math.nan, math.nan)
        self._zones_z = math.nan
        self._arrow_points: dict[str, NDArray[np.float32]] = {}

    def set_radii(self, r_inner_m: float, r_outer_m: float) -> None:
        """Redraw the zone circles after a parameter change."""
        if (r_inner_m, r_outer_m) == (self._r_inner_m, self._r_outer_m):
            return
        self._r_inner_m, self._r_outer_m = r_inner_m, r_outer_m
        self.circle_inner.points = circle_segments(r_inner_m).astype(np.float32)
        self.circle_outer.points = circle_segments(r_outer_m).astype(np.float32)

    def extent_world(self, tick: TickRecord) -> tuple[Array, Array]:
        """The box (lo, hi) in Σ_W [m] the first view frames: the robot's meshes at the tick's
        joints, the outer zone circle (r_o about O_M at the TCP height) and
        :data:`ARROW_ROOM_M` around the TCP for the arrows.

        The meshes' box comes from the URDF scene (computed once per call, ≈ 10 ms); a URDF
        without one counts as its anchor point."""
        ap = self.anchor_base_m
        try:
            self._urdf_model.update_cfg(np.asarray(tick.q_rad, dtype=float))
            lo_b, hi_b = (np.asarray(v, dtype=float) for v in self._urdf_model.scene.bounds)
        except Exception:  # no meshes to measure: the circles and arrows still frame it
            lo_b, hi_b = ap.copy(), ap.copy()
        x, y, theta = (float(v) for v in tick.base_pose_world)
        R, t = matrix_about_z(theta), np.array([x, y, 0.0])
        tcp = np.asarray(tick.tcp_position_world_m, dtype=float)
        r_o = self._r_outer_m
        ring_b = np.array(
            [[ap[0] + dx, ap[1] + dy, tcp[2]] for dx in (-r_o, r_o) for dy in (-r_o, r_o)]
        )
        points = [
            (box_corners(lo_b, hi_b) @ R.T) + t,
            ring_b @ R.T + t,
            box_corners(tcp - ARROW_ROOM_M, tcp + ARROW_ROOM_M),
        ]
        allp = np.vstack(points)
        return allp.min(axis=0), allp.max(axis=0)

    def update(self, tick: TickRecord, *, trail: bool = True) -> None:
        """Draw one tick: robot joints, base pose, zones, arrows, trail."""
        x, y, theta = (float(v) for v in tick.base_pose_world)
        if (x, y, theta) != self._base_pose:
            self._base_pose = (x, y, theta)
            self.base.position = (x, y, 0.0)
            self.base.wxyz = np.array(quat_wxyz_about_z(theta))
        self.poser.update(tick.q_rad)
        # Zone circles at the TCP height (in Σ_B), coloured by mode.
        z_tcp_base = float(tick.tcp_position_world_m[2])
        ap = self.anchor_base_m
        if abs(z_tcp_base - self._zones_z) > 1e-4:
            self._zones_z = z_tcp_base
            self.zones.position = (ap[0], ap[1], z_tcp_base)
        if tick.mode != self._mode:
            self._mode = tick.mode
            colour = MODE_COLOURS.get(tick.mode, ZONE_IDLE_RGB)
            outer = colour if tick.mode in ("pull", "ur") else ZONE_IDLE_RGB
            inner = colour if tick.mode in ("push", "ur") else ZONE_IDLE_RGB
            self.circle_outer.colors = _segment_colours(outer, len(self.circle_outer.points))
            self.circle_inner.colors = _segment_colours(inner, len(self.circle_inner.points))
            self.badge.text = MODE_LABELS.get(tick.mode, tick.mode)
        for key, (start, end) in arrow_vectors_world(tick).items():
            handle = self.arrows[key]
            if float(np.linalg.norm(end - start)) < MIN_ARROW_M:
                if handle.visible:
                    handle.visible = False
                continue
            points = np.stack((start, end))[None].astype(np.float32)
            last = self._arrow_points.get(key)
            if last is None or not np.allclose(last, points, atol=1e-4):
                self._arrow_points[key] = points
                handle.points = points
            if not handle.visible:
                handle.visible = True
        if trail:
            self._extend_trail(x, y)

    def set_part(self, grasp_world_m: tuple[float, float, float] | None) -> None:
        """Draw the part whose grasp point is at ``grasp_world_m`` in Σ_W [m] (the simulator's
        :class:`~teachapp.robot.sim.SimPart`: at the TCP while held, else where it was put
        down); None hides it. The box of :data:`PART_SIZE_M` hangs below the grasp point, axis
        aligned (the simulator keeps the part's position only). The first position shown gets
        a stand from the floor up to the box: the table the part lies on at the start."""
        if grasp_world_m is None:
            self._part_grasp_world_m = None
            if self.part is not None and self.part.visible:
                self.part.visible = False
            return
        p = tuple(float(v) for v in grasp_world_m)
        if p == self._part_grasp_world_m:
            return
        self._part_grasp_world_m = (p[0], p[1], p[2])
        half = 0.5 * PART_SIZE_M
        centre = np.array([p[0], p[1], p[2] - half])
        if self.part is None:
            scene = self.server.scene
            self.part = scene.add_box("/part", PART_RGB, (PART_SIZE_M,) * 3, position=centre)
            height = p[2] - PART_SIZE_M
            if height > 0.0:
                self.part_stand = scene.add_box(
                    "/part_stand",
                    PART_STAND_RGB,
                    (PART_STAND_SIZE_M, PART_STAND_SIZE_M, height),
                    position=(p[0], p[1], 0.5 * height),
                )
            return
        self.part.position = centre
        if not self.part.visible:
            self.part.visible = True

    def _extend_trail(self, x: float, y: float) -> None:
        p = np.array([x, y, 0.005])
        if len(self._trail) and float(np.linalg.norm(self._trail[-1] - p)) < TRAIL_MIN_STEP_M:
            return
        self._trail = np.vstack((self._trail, p))[-TRAIL_POINTS:]
        if len(self._trail) >= 2:
            self.trail.points = np.stack((self._trail[:-1], self._trail[1:]), axis=1)
            self.trail.visible = True

    def set_path(self, points_world_m: Array) -> None:
        """Draw a whole base path (N, 3) [m] on the floor instead of the live trail."""
        pts = np.asarray(points_world_m, dtype=float).reshape(-1, 3)
        if len(pts) < 2:
            return
        self.trail.points = np.stack((pts[:-1], pts[1:]), axis=1).astype(np.float32)
        self.trail.visible = True

    def clear_trail(self) -> None:
        self._trail = np.zeros((0, 3))
        self.trail.visible = False

    def add_waypoint(self, wp: WaypointRecord) -> None:
        """A frame and a label ``#k`` at the waypoint's TCP pose."""
        position, wxyz = waypoint_pose_world(self.desc, wp)
        name = f"/waypoints/wp_{wp.index}"
        frame = self.server.scene.add_frame(
            name, axes_length=0.08, axes_radius=0.006, wxyz=wxyz, position=position
        )
        text = f"#{wp.index + 1}" + (f" {wp.label}" if wp.label else "")
        if wp.action.describe():
            text += f" [{wp.action.describe()}]"
        label = self.server.scene.add_label(f"{name}/label", text, position=(0.0, 0.0, 0.06))
        self.waypoint_nodes[wp.index] = (frame, label)

    def remove_waypoint(self, index: int) -> None:
        nodes = self.waypoint_nodes.pop(index, None)
        if nodes is not None:
            nodes[0].remove()

    def clear_waypoints(self) -> None:
        for index in list(self.waypoint_nodes):
            self.remove_waypoint(index)
