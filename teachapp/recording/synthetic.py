"""Synthetic demonstration data for tests and benchmarks (not physics: every field varies).

:func:`synthetic_tick` fills every field of a :class:`TickRecord` with a smooth, distinct value
at tick ``i``, so a round trip that mixes up fields, ticks or units shows.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from teachapp.recording.records import EventLevel, EventRecord, TickRecord, WaypointRecord

MODES = ("ur", "pull", "push")


def synthetic_tick(i: int, *, period_ns: int = 2_000_000, t0_ns: int = 0) -> TickRecord:
    """Tick ``i`` of a synthetic demonstration at 1 / period (500 Hz by default)."""
    s = i * period_ns * 1e-9  # [s]
    k = np.arange(6, dtype=float)
    q = 0.5 * np.sin(0.3 * s + k) + np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
    qd = 0.15 * np.cos(0.3 * s + k)
    theta = 0.05 * s
    quat = np.array([0.0, math.sin(0.25 * s), 0.0, math.cos(0.25 * s)])
    mode = MODES[(i // 500) % 3]
    return TickRecord(
        t_ns=t0_ns + i * period_ns,
        q_rad=q,
        qd_rad_s=qd,
        qd_cmd_rad_s=1.01 * qd,
        base_pose_world=np.array([0.1 * s, 0.02 * s, theta]),
        base_twist_base=np.array([0.1, 0.05]),
        tcp_position_world_m=np.array([0.8 + 0.1 * math.sin(s), 0.1 * math.cos(s), 1.0]),
        tcp_quat_world_xyzw=quat,
        wrench_ext_base=np.array([10 * math.sin(s), 2.0, -1.0, 0.1, 0.2, 0.3]),
        wrench_feedback_base=np.array([-3.0, 0.5 * math.cos(s), 0.0, 0.0, 0.01, 0.0]),
        wrench_spring_base=np.array([-2.0, 0.4, 0.0, 0.0, 0.0, 0.0]),
        wrench_elbow_base=np.array([-1.0, 0.1, 0.2, 0.0, 0.0, 0.0]),
        wrench_wrist_base=np.array([0.0, 0.0, 0.1, 0.01, 0.02, 0.03]),
        wrench_shoulder_base=np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.001 * i]),
        mode=mode,
        r_m=0.6 + 0.1 * math.sin(s),
        beta_rad=math.atan2(math.sin(s), math.cos(s)),
        f_radial_n=5.0 * math.cos(s),
        f_mir_n=4.0 * math.cos(s),
        tau_mir_nm=0.3 * math.sin(s),
        elbow_guard_active=(i % 7) == 0,
        wrist_guard_active=(i % 11) == 0,
        shoulder_guard_active=(i % 13) == 0,
        elbow=abs(math.sin(q[2])),
        wrist=abs(math.sin(q[4])),
        shoulder_m=0.3 + 0.01 * math.sin(s),
        det_j=0.01 * math.cos(s),
        protective_stop=(i % 997) == 5,
        fault="" if i % 501 else "stale_sensor",
    )


def synthetic_waypoint(index: int, t_ns: int) -> WaypointRecord:
    """A waypoint with distinct values."""
    k = np.arange(6, dtype=float)
    return WaypointRecord(
        index=index,
        label=f"wp {index}",
        t_ns=t_ns,
        q_rad=np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0]) + 0.1 * index + 0.01 * k,
        tcp_position_arm_m=np.array([0.5 + 0.01 * index, 0.2, 0.3]),
        tcp_rotvec_arm_rad=np.array([0.0, math.pi / 2, 0.01 * index]),
        base_pose_world=np.array([0.5 * index, 0.1 * index, 0.05 * index]),
    )


def synthetic_event(t_ns: int, n: int) -> EventRecord:
    return EventRecord(t_ns, EventLevel.INFO, "mode", f"synthetic event {n}")


def format_1_copy(source: Path, target: Path) -> Path:
    """A copy of ``source`` as a format-1 recording (before a withdrawn waypoint's index was a
    field): every record but the ``/teach/waypoint_removals`` channel and its messages, and
    ``format_version`` ``1``. What is left of a withdrawal is the ``waypoint_removed`` event's
    text, as in the files that version wrote. For tests of the old-file reader path."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType
    from mcap.writer import Writer as McapWriter

    from teachapp.recording.metadata import META_SESSION
    from teachapp.recording.topics import PROFILE, TOPIC_WAYPOINT_REMOVALS

    with open(source, "rb") as src, open(target, "xb") as dst:
        reader = make_reader(src)
        summary = reader.get_summary()
        assert summary is not None, f"{source} is not a finished recording"
        writer = McapWriter(dst, compression=CompressionType.ZSTD)
        writer.start(profile=PROFILE, library="teachapp format 1 (synthetic)")
        for record in reader.iter_metadata():
            values = dict(record.metadata)
            if record.name == META_SESSION:
                values["format_version"] = "1"
            writer.add_metadata(record.name, values)
        schema_ids = {
            sid: writer.register_schema(s.name, s.encoding, s.data)
            for sid, s in summary.schemas.items()
            if s.name != "teachapp_msgs/msg/WaypointRemoval"
        }
        channel_ids = {
            cid: writer.register_channel(
                c.topic, c.message_encoding, schema_ids[c.schema_id], dict(c.metadata)
            )
            for cid, c in summary.channels.items()
            if c.topic != TOPIC_WAYPOINT_REMOVALS
        }
        for _, channel, message in reader.iter_messages(log_time_order=True):
            if channel.id in channel_ids:
                writer.add_message(
                    channel_ids[channel.id],
                    log_time=message.log_time,
                    data=message.data,
                    publish_time=message.publish_time,
                    sequence=message.sequence,
                )
        writer.finish()
    return Path(target)
