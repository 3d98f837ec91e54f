"""CDR layouts of the messages of a recording: records → bytes and bytes → records.

Each ``encode_*`` writes exactly the fields of the ROS 2 type named in its docstring, in
definition order (:mod:`teachapp.recording.msgdefs` holds the definitions that are embedded in
the file; a test decodes our bytes with an independent ROS 2 deserialiser). Times are the
control clock [ns]; the base heading goes into quaternions as a rotation about z.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from teachapp.errors import RecordingError
from teachapp.geometry.rotation import quat_xyzw_about_z, yaw_of_quat_xyzw
from teachapp.recording.cdr import (
    BOOL3_STRUCT,
    F64X4_STRUCT,
    F64X5_STRUCT,
    F64X6_STRUCT,
    F64X7_STRUCT,
    F64X38_STRUCT,
    TIME_STRUCT,
    CdrReader,
    CdrWriter,
)
from teachapp.recording.records import (
    NO_ACTION,
    ActionKind,
    EventLevel,
    EventRecord,
    TickRecord,
    WaypointAction,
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
    w.float64s((x, y, 0.0, *quat_xyzw_about_z(theta)))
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
    w.bool(tick.gripper_closed)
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
    a = wp.action
    w.string(a.kind.value)
    w.float64(float(a.wait_s))
    w.string(a.output_target)
    w.uint32(int(a.output_index))
    w.bool(bool(a.output_value))
    return w.data()


def decode_waypoint(data: bytes) -> WaypointRecord:
    r = CdrReader(data)
    t_ns, _ = r.header()
    index = r.uint32()
    label = r.string()
    values = r.float64s(6 + 3 + 3 + 3)
    action = NO_ACTION
    if r.remaining() >= 4:  # format version 3: the action follows (a string's length first)
        kind = r.string()
        try:
            action_kind = ActionKind(kind)
        except ValueError:
            raise RecordingError(f"unknown waypoint action {kind!r}") from None
        action = WaypointAction(action_kind, r.float64(), r.string(), r.uint32(), r.bool())
    return WaypointRecord(
        index=index,
        label=label,
        t_ns=t_ns,
        q_rad=np.array(values[0:6]),
        tcp_position_arm_m=np.array(values[6:9]),
        tcp_rotvec_arm_rad=np.array(values[9:12]),
        base_pose_world=np.array(values[12:15]),
        action=action,
    )


# --- teachapp_msgs/msg/WaypointRemoval ----------------------------------------------------


def encode_waypoint_removal(t_ns: int, index: int) -> bytes:
    """teachapp_msgs/msg/WaypointRemoval (``recording/msg/WaypointRemoval.msg``)."""
    w = CdrWriter()
    w.header(t_ns, FRAME_ARM_BASE)
    w.uint32(index)
    return w.data()


def decode_waypoint_removal(data: bytes) -> tuple[int, int]:
    """(stamp [ns], index withdrawn)."""
    r = CdrReader(data)
    t_ns, _ = r.header()
    return t_ns, r.uint32()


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
    sec, nanosec = TIME_STRUCT.unpack_from(data, 4)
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
    x, y, _, qx, qy, qz, qw = F64X7_STRUCT.unpack_from(data, pos)
    v, _, _, _, _, omega = F64X6_STRUCT.unpack_from(data, pos + 56 + 288)
    theta = yaw_of_quat_xyzw((qx, qy, qz, qw))
    return t_ns, np.array([x, y, theta]), np.array([v, omega])


def decode_wrench_stamped(data: bytes) -> tuple[int, np.ndarray]:
    """(t_ns, wrench (force [N], torque [N·m])) of a geometry_msgs/msg/WrenchStamped."""
    t_ns = _stamp(data)
    pos = _a8(_skip_string(data, 12))
    return t_ns, np.array(F64X6_STRUCT.unpack_from(data, pos))


def decode_controller_state_into(data: bytes, tick: TickRecord) -> float:
    """Fill the ControllerState fields of ``tick``; returns the unwrapped base heading [rad]."""
    tick.t_ns = _stamp(data)
    pos = _skip_string(data, 12)
    tick.mode, pos = _read_string(data, pos)
    pos = _a8(pos)
    forces = F64X5_STRUCT.unpack_from(data, pos)
    tick.r_m, tick.beta_rad, tick.f_radial_n, tick.f_mir_n, tick.tau_mir_nm = forces
    pos += 40
    flags = BOOL3_STRUCT.unpack_from(data, pos)
    tick.elbow_guard_active, tick.wrist_guard_active, tick.shoulder_guard_active = flags
    pos = _a8(pos + 3)
    tick.elbow, tick.wrist, tick.shoulder_m, tick.det_j = F64X4_STRUCT.unpack_from(data, pos)
    pos += 32
    tick.protective_stop = data[pos] != 0
    tick.fault, pos = _read_string(data, pos + 1)
    pos = _a8(pos)
    values = np.array(F64X38_STRUCT.unpack_from(data, pos))
    end = pos + F64X38_STRUCT.size
    tick.gripper_closed = len(data) > end and data[end] != 0  # format version 3
    tick.qd_cmd_rad_s = values[0:6]
    tick.tcp_position_world_m = values[7:10]
    tick.tcp_quat_world_xyzw = values[10:14]
    tick.wrench_spring_base = values[14:20]
    tick.wrench_elbow_base = values[20:26]
    tick.wrench_wrist_base = values[26:32]
    tick.wrench_shoulder_base = values[32:38]
    return float(values[6])
