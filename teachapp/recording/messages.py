"""CDR layouts of the messages of a recording: records → bytes and bytes → records.

Each ``encode_*`` writes exactly the fields of the ROS 2 type named in its docstring, in
definition order (:mod:`teachapp.recording.msgdefs` holds the definitions that are embedded in
the file; a test decodes our bytes with an independent ROS 2 deserialiser). Times are the
control clock [ns]; the base heading goes into quaternions as a rotation about z.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from teachapp.errors import RecordingError
from teachapp.recording.cdr import CdrLayout, CdrReader, CdrWriter
from teachapp.recording.records import (
    EventLevel,
    EventRecord,
    TickRecord,
    WaypointRecord,
)
from teachapp.recording.topics import FRAME_ARM_BASE, FRAME_BASE, FRAME_WORLD

_ZERO36 = (0.0,) * 36
EVENT_LOGGER_PREFIX = "teachapp."


@dataclass(frozen=True, slots=True)
class Transform:
    """One edge of the frame tree: ``child`` in ``parent``, translation [m], quaternion xyzw."""

    parent: str
    child: str
    translation_m: tuple[float, float, float]
    quat_xyzw: tuple[float, float, float, float]


@dataclass(slots=True)
class Marker:
    """The fields of visualization_msgs/msg/Marker that a recording uses (the rest default)."""

    ns: str
    id: int
    type: int
    frame_id: str
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    color_rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    points_m: list[tuple[float, float, float]] = field(default_factory=list)
    colors_rgba: list[tuple[float, float, float, float]] = field(default_factory=list)
    text: str = ""
    lifetime_ns: int = 0
    action: int = 0


def yaw_quat_xyzw(theta_rad: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by θ [rad] about z."""
    return (0.0, 0.0, math.sin(0.5 * theta_rad), math.cos(0.5 * theta_rad))


def quat_yaw_rad(quat_xyzw: Sequence[float]) -> float:
    """Heading θ ∈ (−π, π] [rad] of a quaternion (x, y, z, w) of a rotation about z."""
    x, y, z, w = quat_xyzw
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


# --- std_msgs/msg/String ------------------------------------------------------------------


def encode_string(text: str) -> bytes:
    """std_msgs/msg/String."""
    w = CdrWriter()
    w.string(text)
    return w.data()


def decode_string(data: bytes) -> str:
    return CdrReader(data).string()


# --- tf2_msgs/msg/TFMessage ---------------------------------------------------------------


def encode_tf(t_ns: int, transforms: Sequence[Transform]) -> bytes:
    """tf2_msgs/msg/TFMessage: geometry_msgs/TransformStamped[] transforms, all stamped t_ns."""
    w = CdrWriter()
    w.uint32(len(transforms))
    for tf in transforms:
        w.header(t_ns, tf.parent)
        w.string(tf.child)
        w.float64s(tf.translation_m)
        w.float64s(tf.quat_xyzw)
    return w.data()


def decode_tf(data: bytes) -> list[tuple[int, Transform]]:
    r = CdrReader(data)
    out: list[tuple[int, Transform]] = []
    for _ in range(r.uint32()):
        t_ns, parent = r.header()
        child = r.string()
        xyz = r.float64s(3)
        quat = r.float64s(4)
        out.append((t_ns, Transform(parent, child, (xyz[0], xyz[1], xyz[2]), quat)))  # type: ignore[arg-type]
    return out


# --- sensor_msgs/msg/JointState -----------------------------------------------------------


def encode_joint_state(t_ns: int, names: Sequence[str], tick: TickRecord) -> bytes:
    """sensor_msgs/msg/JointState: name, position [rad], velocity [rad/s], effort empty."""
    w = CdrWriter()
    w.header(t_ns, "")
    w.string_seq(names)
    w.float64_seq(tick.q_rad.tolist())
    w.float64_seq(tick.qd_rad_s.tolist())
    w.uint32(0)
    return w.data()


# --- nav_msgs/msg/Odometry ----------------------------------------------------------------


def encode_odometry(t_ns: int, tick: TickRecord) -> bytes:
    """nav_msgs/msg/Odometry: base pose in ``world``, twist in ``base``, covariances zero."""
    x, y, theta = (float(v) for v in tick.base_pose_world)
    v, omega = (float(u) for u in tick.base_twist_base)
    w = CdrWriter()
    w.header(t_ns, FRAME_WORLD)
    w.string(FRAME_BASE)
    w.float64s((x, y, 0.0, *yaw_quat_xyzw(theta)))
    w.float64s(_ZERO36)
    w.float64s((v, 0.0, 0.0, 0.0, 0.0, omega))
    w.float64s(_ZERO36)
    return w.data()


# --- geometry_msgs/msg/WrenchStamped ------------------------------------------------------


def encode_wrench_stamped(t_ns: int, frame_id: str, wrench: np.ndarray) -> bytes:
    """geometry_msgs/msg/WrenchStamped: force [N], torque [N·m] (torque about the EE point)."""
    w = CdrWriter()
    w.header(t_ns, frame_id)
    w.float64s(wrench.tolist())
    return w.data()


# --- teachapp_msgs/msg/ControllerState ----------------------------------------------------


def encode_controller_state(t_ns: int, tick: TickRecord) -> bytes:
    """teachapp_msgs/msg/ControllerState (``recording/msg/ControllerState.msg``)."""
    w = CdrWriter()
    w.header(t_ns, FRAME_BASE)
    w.string(tick.mode)
    w.float64s((tick.r_m, tick.beta_rad, tick.f_radial_n, tick.f_mir_n, tick.tau_mir_nm))
    w.bool(tick.elbow_guard_active)
    w.bool(tick.wrist_guard_active)
    w.bool(tick.shoulder_guard_active)
    w.float64s((tick.elbow, tick.wrist, tick.shoulder_m, tick.det_j))
    w.bool(tick.protective_stop)
    w.string(tick.fault)
    w.float64s(tick.qd_cmd_rad_s.tolist())
    w.float64(float(tick.base_pose_world[2]))
    w.float64s(tick.tcp_position_world_m.tolist())
    w.float64s(tick.tcp_quat_world_xyzw.tolist())
    for wrench in (
        tick.wrench_spring_base,
        tick.wrench_elbow_base,
        tick.wrench_wrist_base,
        tick.wrench_shoulder_base,
    ):
        w.float64s(wrench.tolist())
    return w.data()


def decode_controller_mode(data: bytes) -> tuple[int, str]:
    """(t_ns, mode) of a ControllerState without decoding the rest."""
    r = CdrReader(data)
    t_ns, _ = r.header()
    return t_ns, r.string()


# --- teachapp_msgs/msg/Waypoint -----------------------------------------------------------


def encode_waypoint(wp: WaypointRecord) -> bytes:
    """teachapp_msgs/msg/Waypoint (``recording/msg/Waypoint.msg``)."""
    w = CdrWriter()
    w.header(wp.t_ns, FRAME_ARM_BASE)
    w.uint32(wp.index)
    w.string(wp.label)
    w.float64s(np.asarray(wp.q_rad, dtype=float).tolist())
    w.float64s(np.asarray(wp.tcp_position_arm_m, dtype=float).tolist())
    w.float64s(np.asarray(wp.tcp_rotvec_arm_rad, dtype=float).tolist())
    w.float64s(np.asarray(wp.base_pose_world, dtype=float).tolist())
    return w.data()


def decode_waypoint(data: bytes) -> WaypointRecord:
    r = CdrReader(data)
    t_ns, _ = r.header()
    index = r.uint32()
    label = r.string()
    values = r.float64s(6 + 3 + 3 + 3)
    return WaypointRecord(
        index=index,
        label=label,
        t_ns=t_ns,
        q_rad=np.array(values[0:6]),
        tcp_position_arm_m=np.array(values[6:9]),
        tcp_rotvec_arm_rad=np.array(values[9:12]),
        base_pose_world=np.array(values[12:15]),
    )


# --- rcl_interfaces/msg/Log ---------------------------------------------------------------


def encode_log(event: EventRecord) -> bytes:
    """rcl_interfaces/msg/Log: level as rcl's (10…50), name ``teachapp.<kind>``, msg the text."""
    w = CdrWriter()
    w.time(event.t_ns)
    w.uint8(int(event.level))
    w.string(EVENT_LOGGER_PREFIX + event.kind)
    w.string(event.text)
    w.string("")
    w.string("")
    w.uint32(0)
    return w.data()


def decode_log(data: bytes) -> EventRecord:
    r = CdrReader(data)
    t_ns = r.time()
    level_value = r.uint8()
    name = r.string()
    text = r.string()
    kind = name.removeprefix(EVENT_LOGGER_PREFIX)
    try:
        level = EventLevel(level_value)
    except ValueError:
        level = EventLevel.INFO
    return EventRecord(t_ns=t_ns, level=level, kind=kind, text=text)


# --- visualization_msgs/msg/MarkerArray ---------------------------------------------------


def encode_marker_array(t_ns: int, markers: Sequence[Marker]) -> bytes:
    """visualization_msgs/msg/MarkerArray with the Jazzy Marker layout (texture, mesh unused)."""
    w = CdrWriter()
    w.uint32(len(markers))
    for m in markers:
        w.header(t_ns, m.frame_id)
        w.string(m.ns)
        w.int32(m.id)
        w.int32(m.type)
        w.int32(m.action)
        w.float64s((*m.position_m, *m.quat_xyzw))
        w.float64s(m.scale)
        w.float32s(m.color_rgba)
        w.time(m.lifetime_ns)  # builtin_interfaces/Duration has the layout of Time
        w.bool(False)  # frame_locked
        w.uint32(len(m.points_m))
        w.float64s([c for p in m.points_m for c in p])
        w.uint32(len(m.colors_rgba))
        if m.colors_rgba:
            w.float32s([c for rgba in m.colors_rgba for c in rgba])
        w.string("")  # texture_resource
        w.header(0, "")  # texture: sensor_msgs/CompressedImage
        w.string("")
        w.uint32(0)
        w.uint32(0)  # uv_coordinates
        w.string(m.text)
        w.string("")  # mesh_resource
        w.string("")  # mesh_file.filename
        w.uint32(0)  # mesh_file.data
        w.bool(False)  # mesh_use_embedded_materials
    return w.data()


# --- templates: the per-tick messages with their fixed parts encoded once ------------------
#
# The layout of a CDR message depends only on its strings and sequence lengths. For the
# per-tick topics these are fixed (frame names, joint names) or take few values (mode, fault):
# the message is encoded once as a template, and each tick only packs its numbers into it.
# Tests check that every template encodes exactly what the field-by-field encoder does.

_TIME_S = struct.Struct("<iI")
_D3 = struct.Struct("<3?")
_F7 = struct.Struct("<7d")
_F6 = struct.Struct("<6d")
_F5 = struct.Struct("<5d")
_F4 = struct.Struct("<4d")
_F38 = struct.Struct("<38d")
_MAX_STATE_TEMPLATES = 64


def _pack_time(buf: bytearray, offset: int, t_ns: int) -> None:
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    _TIME_S.pack_into(buf, offset, sec, nanosec)


class TfEncoder:
    """tf2_msgs/msg/TFMessage for a fixed list of (parent, child) edges."""

    def __init__(self, edges: Sequence[tuple[str, str]]) -> None:
        w = CdrWriter()
        w.uint32(len(edges))
        self._slots: list[tuple[int, int]] = []
        for parent, child in edges:
            t_off = w.reserve(4, 8)
            w.string(parent)
            w.string(child)
            self._slots.append((t_off, w.reserve(8, 56)))
        self._template = w.data()
        self.edges = tuple(edges)

    def encode(self, t_ns: int, transforms: Sequence[Transform]) -> bytes:
        if len(transforms) != len(self._slots):
            raise ValueError("a TF message template got a different number of transforms")
        buf = bytearray(self._template)
        for (t_off, d_off), tf in zip(self._slots, transforms, strict=True):
            _pack_time(buf, t_off, t_ns)
            _F7.pack_into(buf, d_off, *tf.translation_m, *tf.quat_xyzw)
        return bytes(buf)


class JointStateEncoder:
    """sensor_msgs/msg/JointState of six named joints (position, velocity; effort empty)."""

    def __init__(self, names: Sequence[str]) -> None:
        w = CdrWriter()
        self._t = w.reserve(4, 8)
        w.string("")
        w.string_seq(names)
        w.uint32(6)
        self._q = w.reserve(8, 48)
        w.uint32(6)
        self._qd = w.reserve(8, 48)
        w.uint32(0)
        self._template = w.data()

    def encode(self, t_ns: int, tick: TickRecord) -> bytes:
        buf = bytearray(self._template)
        _pack_time(buf, self._t, t_ns)
        _F6.pack_into(buf, self._q, *tick.q_rad.tolist())
        _F6.pack_into(buf, self._qd, *tick.qd_rad_s.tolist())
        return bytes(buf)


class OdometryEncoder:
    """nav_msgs/msg/Odometry of the base (as :func:`encode_odometry`)."""

    def __init__(self) -> None:
        w = CdrWriter()
        self._t = w.reserve(4, 8)
        w.string(FRAME_WORLD)
        w.string(FRAME_BASE)
        self._pose = w.reserve(8, 56)
        w.reserve(8, 36 * 8)
        self._twist = w.reserve(8, 48)
        w.reserve(8, 36 * 8)
        self._template = w.data()

    def encode(self, t_ns: int, tick: TickRecord) -> bytes:
        x, y, theta = tick.base_pose_world.tolist()
        v, omega = tick.base_twist_base.tolist()
        buf = bytearray(self._template)
        _pack_time(buf, self._t, t_ns)
        _F7.pack_into(buf, self._pose, x, y, 0.0, *yaw_quat_xyzw(theta))
        _F6.pack_into(buf, self._twist, v, 0.0, 0.0, 0.0, 0.0, omega)
        return bytes(buf)


class WrenchStampedEncoder:
    """geometry_msgs/msg/WrenchStamped in one frame."""

    def __init__(self, frame_id: str) -> None:
        w = CdrWriter()
        self._t = w.reserve(4, 8)
        w.string(frame_id)
        self._w = w.reserve(8, 48)
        self._template = w.data()

    def encode(self, t_ns: int, wrench: np.ndarray) -> bytes:
        buf = bytearray(self._template)
        _pack_time(buf, self._t, t_ns)
        _F6.pack_into(buf, self._w, *wrench.tolist())
        return bytes(buf)


class ControllerStateEncoder:
    """teachapp_msgs/msg/ControllerState, one template per (mode, fault) pair."""

    def __init__(self) -> None:
        self._templates: dict[tuple[str, str], tuple[bytes, tuple[int, ...]]] = {}

    def _template(self, mode: str, fault: str) -> tuple[bytes, tuple[int, ...]] | None:
        key = (mode, fault)
        found = self._templates.get(key)
        if found is None:
            if len(self._templates) >= _MAX_STATE_TEMPLATES:
                return None
            w = CdrWriter()
            t = w.reserve(4, 8)
            w.string(FRAME_BASE)
            w.string(mode)
            a = w.reserve(8, 40)
            b = w.reserve(1, 3)
            c = w.reserve(8, 32)
            d = w.reserve(1, 1)
            w.string(fault)
            e = w.reserve(8, 38 * 8)
            found = (w.data(), (t, a, b, c, d, e))
            self._templates[key] = found
        return found

    def encode(self, t_ns: int, tick: TickRecord) -> bytes:
        found = self._template(tick.mode, tick.fault)
        if found is None:
            return encode_controller_state(t_ns, tick)
        template, (t, a, b, c, d, e) = found
        buf = bytearray(template)
        _pack_time(buf, t, t_ns)
        _F5.pack_into(
            buf, a, tick.r_m, tick.beta_rad, tick.f_radial_n, tick.f_mir_n, tick.tau_mir_nm
        )
        _D3.pack_into(
            buf, b, tick.elbow_guard_active, tick.wrist_guard_active, tick.shoulder_guard_active
        )
        _F4.pack_into(buf, c, tick.elbow, tick.wrist, tick.shoulder_m, tick.det_j)
        buf[d] = 1 if tick.protective_stop else 0
        _F38.pack_into(
            buf,
            e,
            *tick.qd_cmd_rad_s.tolist(),
            float(tick.base_pose_world[2]),
            *tick.tcp_position_world_m.tolist(),
            *tick.tcp_quat_world_xyzw.tolist(),
            *tick.wrench_spring_base.tolist(),
            *tick.wrench_elbow_base.tolist(),
            *tick.wrench_wrist_base.tolist(),
            *tick.wrench_shoulder_base.tolist(),
        )
        return bytes(buf)


# --- the packed tick and its one-call encoder ----------------------------------------------
#
# The recorder copies a tick on the control thread as one float vector (every array field, in
# the order of TICK_ARRAYS) and the tuple of its other fields (TICK_SCALARS). The writer thread
# turns them into the six per-tick messages, framed as the MCAP Message records the file holds,
# with one ``Struct.pack`` (CdrLayout): the constant parts (record heads, frame and joint names,
# counts, zero covariances, padding) are byte strings computed once; no TickRecord, Transform,
# numpy array or per-message bytes object is created per tick.

TICK_ARRAYS: tuple[tuple[str, int], ...] = (
    ("q_rad", 6),
    ("qd_rad_s", 6),
    ("qd_cmd_rad_s", 6),
    ("base_pose_world", 3),
    ("base_twist_base", 2),
    ("tcp_position_world_m", 3),
    ("tcp_quat_world_xyzw", 4),
    ("wrench_ext_base", 6),
    ("wrench_feedback_base", 6),
    ("wrench_spring_base", 6),
    ("wrench_elbow_base", 6),
    ("wrench_wrist_base", 6),
    ("wrench_shoulder_base", 6),
)
"""(field, length) of the array fields of a packed tick, in the order of its vector."""
_ARRAY_NAMES = frozenset(name for name, _ in TICK_ARRAYS)
TICK_SCALARS: tuple[str, ...] = tuple(
    name for name in TickRecord.__dataclass_fields__ if name not in _ARRAY_NAMES
)
"""The other fields of a packed tick, in the order of its tuple (``t_ns`` first)."""
TICK_VECTOR_LENGTH = sum(n for _, n in TICK_ARRAYS)
_OFF: dict[str, int] = {}
_pos = 0
for _name, _n in TICK_ARRAYS:
    _OFF[_name] = _pos
    _pos += _n
# Offsets into the packed vector (q, q̇, q̇_cmd, base pose, base twist, TCP, wrenches).
_Q, _QD, _QDC = _OFF["q_rad"], _OFF["qd_rad_s"], _OFF["qd_cmd_rad_s"]
_POSE, _TWIST = _OFF["base_pose_world"], _OFF["base_twist_base"]
_TCP, _WEXT, _WFB = (
    _OFF["tcp_position_world_m"],
    _OFF["wrench_ext_base"],
    _OFF["wrench_feedback_base"],
)
_WSP = _OFF["wrench_spring_base"]
_S = {name: k for k, name in enumerate(TICK_SCALARS)}
_S_MODE, _S_FAULT, _S_R = _S["mode"], _S["fault"], _S["r_m"]
_S_ELBOW, _S_STOP = _S["elbow"], _S["protective_stop"]
_GUARD_FLAGS = ("elbow_guard_active", "wrist_guard_active", "shoulder_guard_active")
if (
    [_S[n] for n in ("r_m", "beta_rad", "f_radial_n", "f_mir_n", "tau_mir_nm")]
    != list(range(_S_R, _S_R + 5))
    or [_S[n] for n in _GUARD_FLAGS] != list(range(_S_R + 5, _S_R + 8))
    or [_S[n] for n in ("elbow", "wrist", "shoulder_m", "det_j")]
    != list(range(_S_ELBOW, _S_ELBOW + 4))
    or _S["t_ns"] != 0
    or _TCP + 3 != _OFF["tcp_quat_world_xyzw"]
    or [_OFF[n] for n in ("wrench_elbow_base", "wrench_wrist_base", "wrench_shoulder_base")]
    != [_WSP + 6, _WSP + 12, _WSP + 18]
):  # the encoders below take these runs of fields as slices
    raise RecordingError("TickRecord field order does not match the packed-tick encoders")


@dataclass(frozen=True, slots=True)
class ArmEdge:
    """One arm joint of the frame tree: ``child`` in ``parent`` = origin · Rot(axis, q)."""

    parent: str
    child: str
    translation_m: tuple[float, float, float]
    quat_xyzw: tuple[float, float, float, float]
    """Rotation of the joint origin."""
    axis: tuple[float, float, float]
    """Unit joint axis in the child frame."""


class TickEncoder:
    """The six per-tick messages of a packed tick in one ``Struct.pack`` (section comment).

    The messages equal :func:`encode_joint_state`, :func:`encode_odometry`,
    :func:`encode_wrench_stamped` and :func:`encode_controller_state` of the same tick byte for
    byte; /tf equals :func:`encode_tf` of :meth:`FrameTree.tick_transforms` but for the rounding
    of the joint quaternions (origin ⊗ Rot(axis, q) as sin(q/2)·u + cos(q/2)·origin with
    u = origin ⊗ axis: within 1e-15 of the other product; identical on the UR models). One
    layout per (mode, fault) pair, at most 64.
    """

    def __init__(
        self,
        joint_names: Sequence[str],
        arm_edges: Sequence[ArmEdge],
        channels: Sequence[int] = (0, 0, 0, 0, 0, 0),
    ) -> None:
        if len(joint_names) != 6 or len(arm_edges) != 6:
            raise RecordingError("a packed tick has six arm joints")
        if len(channels) != 6:
            raise RecordingError("a packed tick has six per-tick topics")
        self._channels = tuple(channels)
        self._records: dict[tuple[str, str], TickRecordsLayout] = {}
        lay = CdrLayout()
        lay.writer.uint32(1 + len(arm_edges))
        lay.slot("time")
        lay.writer.string(FRAME_WORLD)
        lay.writer.string(FRAME_BASE)
        lay.slot("d", 7)
        coefs = []
        for edge in arm_edges:
            lay.slot("time")
            lay.writer.string(edge.parent)
            lay.writer.string(edge.child)
            lay.writer.float64s(edge.translation_m)
            lay.slot("d", 4)
            ax, ay, az, aw = edge.quat_xyzw
            u = _quat_mul_xyzw(edge.quat_xyzw, (*edge.axis, 0.0))
            coefs.append((*u, ax, ay, az, aw))
        self._tf, self._tf_c = lay.compile()
        self._tf_coefs = tuple(coefs)

        lay = CdrLayout()
        lay.slot("time")
        lay.writer.string("")
        lay.writer.string_seq(joint_names)
        lay.writer.uint32(6)
        lay.slot("d", 6)
        lay.writer.uint32(6)
        lay.slot("d", 6)
        lay.writer.uint32(0)
        self._js, self._js_c = lay.compile()

        lay = CdrLayout()
        lay.slot("time")
        lay.writer.string(FRAME_WORLD)
        lay.writer.string(FRAME_BASE)
        lay.slot("d", 7)
        lay.writer.float64s(_ZERO36)
        lay.slot("d", 6)
        lay.writer.float64s(_ZERO36)
        self._odom, self._odom_c = lay.compile()

        lay = CdrLayout()
        lay.slot("time")
        lay.writer.string(FRAME_BASE)
        lay.slot("d", 6)
        self._wrench, self._wrench_c = lay.compile()

    def _state_layout(self, mode: str, fault: str) -> tuple[struct.Struct, tuple[bytes, ...]]:
        lay = CdrLayout()
        lay.slot("time")
        lay.writer.string(FRAME_BASE)
        lay.writer.string(mode)
        lay.slot("d", 5)
        lay.slot("?", 3)
        lay.slot("d", 4)
        lay.slot("?")
        lay.writer.string(fault)
        lay.slot("d", 38)
        return lay.compile()

    def _records_layout(self, mode: str, fault: str) -> TickRecordsLayout | None:
        """The struct of the six MCAP records of a tick in (mode, fault); None past the cap."""
        key = (mode, fault)
        found = self._records.get(key)
        if found is None:
            if len(self._records) >= _MAX_STATE_TEMPLATES:
                return None
            state, state_c = self._state_layout(mode, fault)
            packers = (self._tf, self._js, self._odom, self._wrench, self._wrench, state)
            fmt = ["<"]
            heads: list[bytes] = []
            offsets: list[int] = []
            size = 0
            for channel, packer in zip(self._channels, packers, strict=True):
                heads.append(
                    _RECORD_HEAD.pack(MCAP_OPCODE_MESSAGE, _RECORD_FIXED + packer.size, channel)
                )
                fmt.append(f"{_RECORD_HEAD.size}sIQQ" + packer.format.removeprefix("<"))
                offsets.append(size)
                size += _RECORD_HEAD.size + 20 + packer.size
            found = TickRecordsLayout(
                struct.Struct("".join(fmt)),
                self._channels,
                tuple(heads),
                state_c,
                tuple(offsets),
                tuple(p.size for p in packers),
            )
            self._records[key] = found
        return found

    def encode_records(
        self, t_ns: int, sequence: int, v: Sequence[float], s: Sequence[Any]
    ) -> tuple[bytes, TickRecordsLayout] | None:
        """The six per-tick messages of a packed tick (vector ``v`` as a list, scalars ``s``)
        stamped ``t_ns`` [ns], as six MCAP Message records (opcode, length, the channel ids
        given to the constructor, ``sequence``, log and publish time ``max(t_ns, 0)``) in one
        ``struct.pack``: (the bytes, their layout). None if the (mode, fault) pair is one too
        many for a compiled layout (then encode field by field)."""
        records = self._records_layout(s[_S_MODE], s[_S_FAULT])
        if records is None:
            return None
        t_log = t_ns if t_ns > 0 else 0
        sec, nsec = divmod(t_ns, 1_000_000_000)
        x, y, theta = v[_POSE], v[_POSE + 1], v[_POSE + 2]
        sz, cz = math.sin(0.5 * theta), math.cos(0.5 * theta)
        h = records.heads
        c = self._tf_c
        args: list[object] = [h[0], sequence, t_log, t_log]
        args += (c[0], sec, nsec, c[1], x, y, 0.0, 0.0, 0.0, sz, cz)
        k = 2
        sin, cos = math.sin, math.cos
        for (ux, uy, uz, uw, ax, ay, az, aw), q in zip(self._tf_coefs, v[_Q : _Q + 6], strict=True):
            sh, ch = sin(0.5 * q), cos(0.5 * q)
            args += (
                sec,
                nsec,
                c[k],
                sh * ux + ch * ax,
                sh * uy + ch * ay,
                sh * uz + ch * az,
                sh * uw + ch * aw,
            )
            k += 1
        c = self._js_c
        args += (h[1], sequence, t_log, t_log, c[0], sec, nsec, c[1], *v[_Q : _Q + 6], c[2])
        args += (*v[_QD : _QD + 6], c[3])
        c = self._odom_c
        args += (
            h[2], sequence, t_log, t_log, c[0], sec, nsec, c[1], x, y, 0.0, 0.0, 0.0, sz, cz,
            c[2], v[_TWIST], 0.0, 0.0, 0.0, 0.0, v[_TWIST + 1], c[3],
        )  # fmt: skip
        c = self._wrench_c
        args += (h[3], sequence, t_log, t_log, c[0], sec, nsec, c[1], *v[_WEXT : _WEXT + 6])
        args += (h[4], sequence, t_log, t_log, c[0], sec, nsec, c[1], *v[_WFB : _WFB + 6])
        c = records.state_consts
        args += (
            h[5], sequence, t_log, t_log, c[0], sec, nsec, c[1], *s[_S_R : _S_R + 8], c[2],
            *s[_S_ELBOW : _S_ELBOW + 4], s[_S_STOP], c[3], *v[_QDC : _QDC + 6], theta,
            *v[_TCP : _TCP + 7], *v[_WSP : _WSP + 24],
        )  # fmt: skip
        return records.packer.pack(*args), records

    def encode(self, t_ns: int, v: Sequence[float], s: Sequence[Any]) -> tuple[bytes, ...] | None:
        """(/tf, /joint_states, /odom, /wrench, /teach/feedback_wrench, /teach/state): the
        messages of :meth:`encode_records` without their record headers."""
        found = self.encode_records(t_ns, 0, v, s)
        if found is None:
            return None
        blob, records = found
        return records.payloads(blob)


MCAP_OPCODE_MESSAGE = 0x05
"""Opcode of an MCAP Message record."""
_RECORD_HEAD = struct.Struct("<BQH")  # opcode, record length, channel id
_RECORD_FIXED = 2 + 4 + 8 + 8  # [B] record length of a Message without its data


@dataclass(frozen=True, slots=True)
class TickRecordsLayout:
    """The layout of the six MCAP Message records of one tick (for one (mode, fault))."""

    packer: struct.Struct
    channels: tuple[int, ...]
    """Channel id of each record."""
    heads: tuple[bytes, ...]
    """opcode, record length and channel of each record."""
    state_consts: tuple[bytes, ...]
    offsets: tuple[int, ...]
    """Start of each record in the packed bytes [B]."""
    sizes: tuple[int, ...]
    """Size of each message (the record's data) [B]."""

    def payloads(self, blob: bytes) -> tuple[bytes, ...]:
        """The messages (the records' data) of packed bytes."""
        head = _RECORD_HEAD.size + 20
        return tuple(
            blob[o + head : o + head + n] for o, n in zip(self.offsets, self.sizes, strict=True)
        )


def _quat_mul_xyzw(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """Hamilton product a ⊗ b of quaternions (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


# --- fast decoders of the per-tick messages ------------------------------------------------
#
# A full decode of a recording reads six of these per tick; they walk the CDR with
# ``struct.unpack_from`` instead of one reader call per field. Offsets count from the start of
# the message, the CDR alignment from the end of the 4-byte encapsulation header.

_U32_S = struct.Struct("<I")


def _a4(pos: int) -> int:
    return pos + (-(pos - 4) % 4)


def _a8(pos: int) -> int:
    return pos + (-(pos - 4) % 8)


def _stamp(data: bytes) -> int:
    if len(data) < 12 or data[1] != 0x01:
        raise RecordingError("not a little-endian CDR message")
    sec, nanosec = _TIME_S.unpack_from(data, 4)
    return int(sec) * 1_000_000_000 + int(nanosec)


def _skip_string(data: bytes, pos: int) -> int:
    pos = _a4(pos)
    return pos + 4 + _U32_S.unpack_from(data, pos)[0]


def _read_string(data: bytes, pos: int) -> tuple[str, int]:
    pos = _a4(pos)
    (n,) = _U32_S.unpack_from(data, pos)
    end = pos + 4 + n
    if n == 0:
        return "", end
    if end > len(data):
        raise RecordingError("truncated CDR string")
    try:
        return data[pos + 4 : end - 1].decode("utf-8"), end
    except UnicodeDecodeError as exc:
        raise RecordingError(f"corrupt CDR string: {exc}") from None


def _float64_seq(data: bytes, pos: int) -> tuple[tuple[float, ...], int]:
    pos = _a4(pos)
    (n,) = _U32_S.unpack_from(data, pos)
    pos += 4
    if n == 0:
        return (), pos
    if n > len(data):
        raise RecordingError("corrupt CDR sequence")
    pos = _a8(pos)
    return struct.unpack_from(f"<{n}d", data, pos), pos + 8 * n


def decode_joint_state(data: bytes) -> tuple[int, np.ndarray, np.ndarray]:
    """(t_ns, position [rad], velocity [rad/s]) of a sensor_msgs/msg/JointState."""
    t_ns = _stamp(data)
    pos = _skip_string(data, 12)
    pos = _a4(pos)
    (n_names,) = _U32_S.unpack_from(data, pos)
    if n_names > len(data):
        raise RecordingError("corrupt CDR sequence")
    pos += 4
    for _ in range(n_names):
        pos = _skip_string(data, pos)
    q, pos = _float64_seq(data, pos)
    qd, pos = _float64_seq(data, pos)
    return t_ns, np.array(q), np.array(qd)


def decode_odometry(data: bytes) -> tuple[int, np.ndarray, np.ndarray]:
    """(t_ns, base pose (x, y, θ ∈ (−π, π]), twist (ẋ, θ̇)) of a nav_msgs/msg/Odometry."""
    t_ns = _stamp(data)
    pos = _skip_string(data, _skip_string(data, 12))
    pos = _a8(pos)
    x, y, _, qx, qy, qz, qw = _F7.unpack_from(data, pos)
    v, _, _, _, _, omega = _F6.unpack_from(data, pos + 56 + 288)
    theta = quat_yaw_rad((qx, qy, qz, qw))
    return t_ns, np.array([x, y, theta]), np.array([v, omega])


def decode_wrench_stamped(data: bytes) -> tuple[int, np.ndarray]:
    """(t_ns, wrench (force [N], torque [N·m])) of a geometry_msgs/msg/WrenchStamped."""
    t_ns = _stamp(data)
    pos = _a8(_skip_string(data, 12))
    return t_ns, np.array(_F6.unpack_from(data, pos))


def decode_controller_state_into(data: bytes, tick: TickRecord) -> float:
    """Fill the ControllerState fields of ``tick``; returns the unwrapped base heading [rad]."""
    tick.t_ns = _stamp(data)
    pos = _skip_string(data, 12)
    tick.mode, pos = _read_string(data, pos)
    pos = _a8(pos)
    tick.r_m, tick.beta_rad, tick.f_radial_n, tick.f_mir_n, tick.tau_mir_nm = _F5.unpack_from(
        data, pos
    )
    pos += 40
    flags = _D3.unpack_from(data, pos)
    tick.elbow_guard_active, tick.wrist_guard_active, tick.shoulder_guard_active = flags
    pos = _a8(pos + 3)
    tick.elbow, tick.wrist, tick.shoulder_m, tick.det_j = _F4.unpack_from(data, pos)
    pos += 32
    tick.protective_stop = data[pos] != 0
    tick.fault, pos = _read_string(data, pos + 1)
    values = np.array(_F38.unpack_from(data, _a8(pos)))
    tick.qd_cmd_rad_s = values[0:6]
    tick.tcp_position_world_m = values[7:10]
    tick.tcp_quat_world_xyzw = values[10:14]
    tick.wrench_spring_base = values[14:20]
    tick.wrench_elbow_base = values[20:26]
    tick.wrench_wrist_base = values[26:32]
    tick.wrench_shoulder_base = values[32:38]
    return float(values[6])
