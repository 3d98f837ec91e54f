"""The fast per-tick path of the recorder writes what the plain encoders and mcap write.

- :class:`TickEncoder` (one ``struct.pack`` per message) against the field-by-field CDR
  encoders of :mod:`teachapp.recording.messages` and against mcap_ros2's own CDR decoder;
- :class:`TickAppender` (a tick's messages into mcap's open chunk at once) against mcap's
  ``Writer.add_message``, byte for byte, chunk boundaries included;
- a whole recording: every per-tick message equals the plain encoding of its tick;
- the TCP quaternion of the control loop's tick record against pinocchio's.
"""

from __future__ import annotations

import io
import math
import random
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.records import Schema
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_ros2.decoder import DecoderFactory

from teachapp.control.params import ControllerParams
from teachapp.geometry.rotation import quat_xyzw_multiply
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording import messages as msg
from teachapp.recording.frames import FrameTree, robot_urdf_for
from teachapp.recording.mcap_append import TickAppender
from teachapp.recording.msgdefs import full_definition
from teachapp.recording.records import TickRecord
from teachapp.recording.synthetic import synthetic_tick
from teachapp.recording.tick_encoding import TickEncoder, pack_tick
from teachapp.recording.topics import (
    FRAME_BASE,
    TOPIC_FEEDBACK_WRENCH,
    TOPIC_JOINT_STATES,
    TOPIC_ODOM,
    TOPIC_STATE,
    TOPIC_TF,
    TOPIC_WRENCH,
)
from teachapp.recording.writer import DemoRecorder

DESC = RobotDescription.named("chimera-ur10")
NAMES = list(DESC.arm.joint_names)
FRAMES = FrameTree(robot_urdf_for(DESC)[0], NAMES)

_TYPE_IDS = [
    "sensor_msgs/msg/JointState",
    "nav_msgs/msg/Odometry",
    "geometry_msgs/msg/WrenchStamped",
    "teachapp_msgs/msg/ControllerState",
    "tf2_msgs/msg/TFMessage",
]
finite = st.floats(-1e6, 1e6, allow_nan=False, width=64)
any_float = st.one_of(st.floats(width=64), finite)


def _vec(n: int, elements: st.SearchStrategy[float]) -> st.SearchStrategy[np.ndarray]:
    return st.lists(elements, min_size=n, max_size=n).map(np.array)


@st.composite
def ticks(draw: st.DrawFn, elements: st.SearchStrategy[float] = any_float) -> TickRecord:
    """Any tick: every float (NaN and ±inf included), any mode and fault text."""
    kwargs: dict[str, object] = {"t_ns": draw(st.integers(-(2**31) * 10**9, (2**31 - 1) * 10**9))}
    default = TickRecord(0)
    for f in fields(TickRecord):
        value = getattr(default, f.name)
        if f.name == "t_ns":
            continue
        if isinstance(value, np.ndarray):
            kwargs[f.name] = draw(_vec(value.shape[0], elements))
        elif isinstance(value, bool):
            kwargs[f.name] = draw(st.booleans())
        elif isinstance(value, float):
            kwargs[f.name] = draw(elements)
        elif isinstance(value, str):
            kwargs[f.name] = draw(st.sampled_from(["ur", "pull", "push", "", "ü-mode"]))
    return TickRecord(**kwargs)  # type: ignore[arg-type]


def _plain(t_ns: int, tick: TickRecord) -> tuple[bytes, ...]:
    """The six per-tick messages by the field-by-field encoders (the reference)."""
    return (
        msg.encode_tf(t_ns, FRAMES.tick_transforms(tick.base_pose_world, tick.q_rad)),
        msg.encode_joint_state(t_ns, NAMES, tick),
        msg.encode_odometry(t_ns, tick),
        msg.encode_wrench_stamped(t_ns, FRAME_BASE, tick.wrench_ext_base),
        msg.encode_wrench_stamped(t_ns, FRAME_BASE, tick.wrench_feedback_base),
        msg.encode_controller_state(t_ns, tick),
    )


def _fast(encoder: TickEncoder, tick: TickRecord) -> tuple[bytes, ...]:
    packed = pack_tick(tick)
    assert packed is not None
    return encoder.encode(int(tick.t_ns), packed[0].tolist(), packed[1])


def _same_float(a: float, b: float, tol: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= tol


def _assert_tf_close(got: bytes, want: bytes, tol: float) -> None:
    """Same frames, stamps and translations; quaternions within ``tol``."""
    assert len(got) == len(want)
    for (t_a, a), (t_b, b) in zip(msg.decode_tf(got), msg.decode_tf(want), strict=True):
        assert (t_a, a.parent, a.child) == (t_b, b.parent, b.child)
        for x, y in zip(
            (*a.translation_m, *a.quat_xyzw), (*b.translation_m, *b.quat_xyzw), strict=True
        ):
            assert _same_float(x, y, tol), (a, b)


@settings(max_examples=120, deadline=None)
@given(tick=ticks())
def test_tick_encoder_writes_the_bytes_of_the_field_by_field_encoders(tick: TickRecord) -> None:
    """/joint_states, /odom, /wrench, /teach/feedback_wrench and /teach/state are byte for byte
    the plain encoders' for any tick (NaN, ±inf, any mode); /tf has the same layout, frames,
    stamps and translations, and quaternions within 1e-15 (a different rounding order)."""
    encoder = TickEncoder(NAMES, FRAMES.arm_edges)
    if np.isinf([*tick.q_rad, tick.base_pose_world[2]]).any():
        # sin(±inf), also beside a NaN: both refuse the tick (the recorder skips and reports it)
        with pytest.raises(ValueError):
            _plain(int(tick.t_ns), tick)
        with pytest.raises(ValueError):
            _fast(encoder, tick)
        return
    got, want = _fast(encoder, tick), _plain(int(tick.t_ns), tick)
    assert got[1:] == want[1:]
    _assert_tf_close(got[0], want[0], 1e-15)


def test_tick_encoder_writes_every_mode_and_fault_past_the_compiled_layouts() -> None:
    """Each (mode, fault) pair gets a layout with the right strings, also past the 64 kept
    compiled: /teach/state is the plain encoding of the tick for 80 different faults."""
    encoder = TickEncoder(NAMES, FRAMES.arm_edges)
    tick = synthetic_tick(3)
    for k in range(80):
        tick.fault = f"fault {k}"
        assert _fast(encoder, tick)[5] == msg.encode_controller_state(int(tick.t_ns), tick)


@settings(max_examples=40, deadline=None)
@given(tick=ticks(finite))
def test_mcap_ros2_decodes_the_fast_messages_to_the_tick(tick: TickRecord) -> None:
    """mcap_ros2's decoder (its own CDR reader and msg parser) reads every fast-encoded message
    back to the tick's values: stamps, joint names, q, q̇, base pose and twist, wrenches, mode,
    flags and the 38 numbers of ControllerState; /tf joint rotations are origin · Rot(z, q)."""
    encoder = TickEncoder(NAMES, FRAMES.arm_edges)
    tf, js, odom, wrench, feedback, state = _fast(encoder, tick)
    factory = DecoderFactory()

    def decode(type_name: str, data: bytes):  # type: ignore[no-untyped-def]
        schema = Schema(
            id=_TYPE_IDS.index(type_name) + 1,
            name=type_name,
            encoding="ros2msg",
            data=full_definition(type_name).encode(),
        )
        dec = factory.decoder_for("cdr", schema)
        assert dec is not None
        return dec(data)

    sec, nsec = divmod(int(tick.t_ns), 10**9)
    m = decode("sensor_msgs/msg/JointState", js)
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (sec, nsec)
    assert list(m.name) == NAMES and list(m.effort) == []
    assert list(m.position) == tick.q_rad.tolist() and list(m.velocity) == tick.qd_rad_s.tolist()
    m = decode("nav_msgs/msg/Odometry", odom)
    x, y, th = tick.base_pose_world.tolist()
    p, q = m.pose.pose.position, m.pose.pose.orientation
    assert (p.x, p.y, p.z, q.x, q.y) == (x, y, 0.0, 0.0, 0.0)
    assert (q.z, q.w) == (math.sin(0.5 * th), math.cos(0.5 * th))
    assert (m.twist.twist.linear.x, m.twist.twist.angular.z) == tuple(tick.base_twist_base)
    for data, want in ((wrench, tick.wrench_ext_base), (feedback, tick.wrench_feedback_base)):
        m = decode("geometry_msgs/msg/WrenchStamped", data)
        f, t = m.wrench.force, m.wrench.torque
        assert [f.x, f.y, f.z, t.x, t.y, t.z] == want.tolist()
        assert m.header.frame_id == FRAME_BASE
    m = decode("teachapp_msgs/msg/ControllerState", state)
    assert (m.mode, m.fault, m.protective_stop) == (tick.mode, tick.fault, tick.protective_stop)
    flags = (m.elbow_guard_active, m.wrist_guard_active, m.shoulder_guard_active)
    assert flags == (tick.elbow_guard_active, tick.wrist_guard_active, tick.shoulder_guard_active)
    scalars = (m.r, m.beta, m.f_radial, m.f_mir, m.tau_mir, m.elbow, m.wrist, m.shoulder, m.det_j)
    assert scalars == (
        tick.r_m,
        tick.beta_rad,
        tick.f_radial_n,
        tick.f_mir_n,
        tick.tau_mir_nm,
        tick.elbow,
        tick.wrist,
        tick.shoulder_m,
        tick.det_j,
    )
    pose = m.tcp_pose
    assert [pose.position.x, pose.position.y, pose.position.z] == tick.tcp_position_world_m.tolist()
    o = pose.orientation
    assert [o.x, o.y, o.z, o.w] == tick.tcp_quat_world_xyzw.tolist()
    assert list(m.qd_cmd) == tick.qd_cmd_rad_s.tolist() and m.base_theta == th
    for w, want in (
        (m.spring_wrench, tick.wrench_spring_base),
        (m.elbow_wrench, tick.wrench_elbow_base),
        (m.wrist_wrench, tick.wrench_wrist_base),
        (m.shoulder_wrench, tick.wrench_shoulder_base),
    ):
        f, t = w.force, w.torque
        assert [f.x, f.y, f.z, t.x, t.y, t.z] == want.tolist()
    m = decode("tf2_msgs/msg/TFMessage", tf)
    assert len(m.transforms) == 7
    for edge, tr, q_rad in zip(FRAMES.arm_edges, m.transforms[1:], tick.q_rad, strict=True):
        r = tr.transform.rotation
        want = quat_xyzw_multiply(
            edge.quat_xyzw,
            (*(a * math.sin(0.5 * q_rad) for a in edge.axis), math.cos(0.5 * q_rad)),
        )
        assert np.allclose([r.x, r.y, r.z, r.w], want, atol=1e-15, rtol=0.0)
        assert (tr.header.frame_id, tr.child_frame_id) == (edge.parent, edge.child)


def _mcap_file(fast: bool, seed: int, chunk_bytes: int) -> bytes:
    out = io.BytesIO()
    writer = McapWriter(out, chunk_size=chunk_bytes, compression=CompressionType.ZSTD)
    writer.start("ros2", "test")
    schema = writer.register_schema("x", "ros2msg", b"")
    channels = [writer.register_channel(f"/t{i}", "cdr", schema) for i in range(6)]
    appender = TickAppender(writer)
    assert appender.fast
    appender.fast = fast
    rnd = random.Random(seed)
    for k in range(1500):
        batch = [(rnd.choice(channels), rnd.randbytes(rnd.randint(0, 700))) for _ in range(6)]
        t_ns = max(0, k * 2_000_000 - rnd.randint(0, 5_000_000))  # not always increasing
        appender.add(t_ns, k, batch[: rnd.randint(1, 6)])
        if rnd.random() < 0.01:
            writer.add_message(channels[0], log_time=t_ns, data=b"e", publish_time=t_ns)
        if k % 300 == 299:
            writer.flush()
    writer.finish()
    return out.getvalue()


def test_tick_appender_writes_the_file_add_message_writes() -> None:
    """Messages added a tick at a time through the appender give the very file mcap's own
    add_message gives (chunks, message indexes, statistics, summary), also when a tick's
    messages would cross the chunk size and with unordered times."""
    for seed, chunk_bytes in ((1, 16_000), (2, 3_000), (3, 512 * 1024)):
        fast = _mcap_file(True, seed, chunk_bytes)
        assert fast == _mcap_file(False, seed, chunk_bytes)
        reader = make_reader(io.BytesIO(fast))
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == sum(1 for _ in reader.iter_messages())


def _tick_file(fast: bool, chunk_bytes: int) -> bytes:
    out = io.BytesIO()
    writer = McapWriter(out, chunk_size=chunk_bytes, compression=CompressionType.ZSTD)
    writer.start("ros2", "test")
    schema = writer.register_schema("x", "ros2msg", b"")
    channels = [writer.register_channel(f"/t{i}", "cdr", schema) for i in range(6)]
    encoder = TickEncoder(NAMES, FRAMES.arm_edges, channels)
    appender = TickAppender(writer)
    assert appender.fast
    for k in range(700):
        tick = synthetic_tick(k)
        tick.fault = ("", "stale_sensor")[(k // 50) % 2]  # two record layouts
        packed = pack_tick(tick)
        assert packed is not None
        blob, layout = encoder.encode_records(int(tick.t_ns), k, packed[0].tolist(), packed[1])
        assert layout.payloads(blob)[1:] == _plain(int(tick.t_ns), tick)[1:]
        if fast:
            appender.add_records(int(tick.t_ns), k, blob, layout)
        else:
            for channel, data in zip(channels, layout.payloads(blob), strict=True):
                writer.add_message(
                    channel, log_time=tick.t_ns, data=data, publish_time=tick.t_ns, sequence=k
                )
    writer.finish()
    return out.getvalue()


def test_tick_records_give_the_file_of_add_message() -> None:
    """A tick's six messages packed as ready-made MCAP records and appended at once give the
    very file that mcap's add_message gives for the same messages, for chunk sizes that make
    ticks straddle chunk boundaries and for the recorder's 512 KiB."""
    for chunk_bytes in (5_000, 37_000, 512 * 1024):
        assert _tick_file(True, chunk_bytes) == _tick_file(False, chunk_bytes)


def test_every_recorded_tick_message_is_the_plain_encoding_of_its_tick(tmp_path: Path) -> None:
    """In a recording made by the recorder (fast path), each per-tick message of each tick
    equals the field-by-field encoding of that tick (/tf: within 1e-15)."""
    ticks_in = [synthetic_tick(i) for i in range(600)]
    for i, tick in enumerate(ticks_in):
        tick.mode = ("ur", "pull", "push")[(i // 100) % 3]
    with DemoRecorder.create(
        tmp_path / "x.mcap", description=DESC, params=ControllerParams(), fsync=False
    ) as rec:
        for tick in ticks_in:
            rec.log_tick(tick)
    topics = (
        TOPIC_TF,
        TOPIC_JOINT_STATES,
        TOPIC_ODOM,
        TOPIC_WRENCH,
        TOPIC_FEEDBACK_WRENCH,
        TOPIC_STATE,
    )
    got: dict[int, dict[str, bytes]] = {}
    with open(rec.path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=list(topics)):
            got.setdefault(message.log_time, {})[channel.topic] = message.data
    assert len(got) == len(ticks_in)
    for tick in ticks_in:
        want = _plain(tick.t_ns, tick)
        have = got[tick.t_ns]
        _assert_tf_close(have[TOPIC_TF], want[0], 1e-15)
        assert tuple(have[t] for t in topics[1:]) == want[1:]
