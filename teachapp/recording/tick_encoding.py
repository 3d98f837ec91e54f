"""The per-tick messages, encoded fast: the packed tick and its one-call encoder.

Each control tick becomes six messages (/tf, /joint_states, /odom, /wrench,
/teach/feedback_wrench, /teach/state) whose strings and sequence lengths never change within a
recording. This module holds

- the packed tick (:data:`TICK_ARRAYS`, :data:`TICK_SCALARS`, :func:`pack_tick`,
  :func:`unpack_tick`): the copy the recorder takes on the control thread;
- :class:`TickEncoder`: the six messages of a packed tick as MCAP Message records in one
  ``struct.pack`` (appended to the file by :class:`~teachapp.recording.mcap_append.TickAppender`):
  the recorder's one tick path.

They write exactly the bytes of the field-by-field encoders of
:mod:`teachapp.recording.messages` (tests compare them; /tf within 1e-15, see
:class:`TickEncoder`).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from operator import attrgetter
from typing import Any

import numpy as np

from teachapp.errors import RecordingError
from teachapp.geometry.rotation import quat_xyzw_multiply
from teachapp.recording.cdr import CdrLayout
from teachapp.recording.mcap_append import (
    MCAP_OPCODE_MESSAGE,
    MESSAGE_RECORD_FIXED,
    MESSAGE_RECORD_HEAD,
    TickRecordsLayout,
)
from teachapp.recording.messages import ArmEdge
from teachapp.recording.records import TickRecord
from teachapp.recording.topics import FRAME_BASE, FRAME_WORLD

_ZERO36 = (0.0,) * 36


_MAX_STATE_TEMPLATES = 64  # (mode, fault) layouts kept compiled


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
_S_GRIPPER = _S["gripper_closed"]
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


_ARRAY_FIELDS = tuple(name for name, _ in TICK_ARRAYS)
_ARRAY_SLICES = tuple((name, slice(_OFF[name], _OFF[name] + n)) for name, n in TICK_ARRAYS)
_get_arrays = attrgetter(*_ARRAY_FIELDS)
_get_scalars = attrgetter(*TICK_SCALARS)


def pack_tick(tick: TickRecord) -> tuple[np.ndarray, tuple[Any, ...]] | None:
    """The tick as (all arrays in one new vector, the scalar fields): the cheapest copy that
    owns its data (≈ 2 µs). None if an array has an unexpected shape (the recorder reports
    such a tick as a bad record)."""
    try:
        flat = np.concatenate(_get_arrays(tick))
    except (ValueError, TypeError):
        return None
    if flat.shape != (TICK_VECTOR_LENGTH,):
        return None
    return flat, _get_scalars(tick)


def unpack_tick(flat: np.ndarray, scalars: tuple[Any, ...]) -> TickRecord:
    """The TickRecord of :func:`pack_tick`'s result."""
    tick = TickRecord(0)
    values = flat.astype(float, copy=False)
    for name, part in _ARRAY_SLICES:
        setattr(tick, name, values[part])
    for name, value in zip(TICK_SCALARS, scalars, strict=True):
        setattr(tick, name, value)
    return tick


class TickEncoder:
    """The six per-tick messages of a packed tick in one ``Struct.pack`` (section comment).

    The messages equal :func:`encode_joint_state`, :func:`encode_odometry`,
    :func:`encode_wrench_stamped` and :func:`encode_controller_state` of the same tick byte for
    byte; /tf equals :func:`encode_tf` of :meth:`FrameTree.tick_transforms` but for the rounding
    of the joint quaternions (origin ⊗ Rot(axis, q) as sin(q/2)·u + cos(q/2)·origin with
    u = origin ⊗ axis: within 1e-15 of the other product; identical on the UR models). One
    layout per (mode, fault) pair (the first 64 kept compiled).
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
            u = quat_xyzw_multiply(edge.quat_xyzw, (*edge.axis, 0.0))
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
        lay.slot("?")
        return lay.compile()

    def _records_layout(self, mode: str, fault: str) -> TickRecordsLayout:
        """The struct of the six MCAP records of a tick in (mode, fault); compiled once and
        kept for the first :data:`_MAX_STATE_TEMPLATES` pairs, compiled per tick past them."""
        key = (mode, fault)
        found = self._records.get(key)
        if found is None:
            state, state_c = self._state_layout(mode, fault)
            packers = (self._tf, self._js, self._odom, self._wrench, self._wrench, state)
            fmt = ["<"]
            heads: list[bytes] = []
            offsets: list[int] = []
            size = 0
            for channel, packer in zip(self._channels, packers, strict=True):
                length = MESSAGE_RECORD_FIXED + packer.size
                heads.append(MESSAGE_RECORD_HEAD.pack(MCAP_OPCODE_MESSAGE, length, channel))
                fmt.append(f"{MESSAGE_RECORD_HEAD.size}sIQQ" + packer.format.removeprefix("<"))
                offsets.append(size)
                size += MESSAGE_RECORD_HEAD.size + 20 + packer.size
            found = TickRecordsLayout(
                struct.Struct("".join(fmt)),
                self._channels,
                tuple(heads),
                state_c,
                tuple(offsets),
                tuple(p.size for p in packers),
            )
            if len(self._records) < _MAX_STATE_TEMPLATES:
                self._records[key] = found
        return found

    def encode_records(
        self, t_ns: int, sequence: int, v: Sequence[float], s: Sequence[Any]
    ) -> tuple[bytes, TickRecordsLayout]:
        """The six per-tick messages of a packed tick (vector ``v`` as a list, scalars ``s``)
        stamped ``t_ns`` [ns], as six MCAP Message records (opcode, length, the channel ids
        given to the constructor, ``sequence``, log and publish time ``max(t_ns, 0)``) in one
        ``struct.pack``: (the bytes, their layout)."""
        records = self._records_layout(s[_S_MODE], s[_S_FAULT])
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
            *v[_TCP : _TCP + 7], *v[_WSP : _WSP + 24], s[_S_GRIPPER],
        )  # fmt: skip
        return records.packer.pack(*args), records

    def encode(self, t_ns: int, v: Sequence[float], s: Sequence[Any]) -> tuple[bytes, ...]:
        """(/tf, /joint_states, /odom, /wrench, /teach/feedback_wrench, /teach/state): the
        messages of :meth:`encode_records` without their record headers."""
        blob, records = self.encode_records(t_ns, 0, v, s)
        return records.payloads(blob)
