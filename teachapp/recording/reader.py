"""Reading a recording back into the records the control loop wrote.

:func:`load_recording` decodes every tick, waypoint and event of a teachapp MCAP file:
``TickRecord`` fields come from ``/joint_states`` (q, q̇), ``/odom`` (x, y, ẋ, θ̇), ``/wrench``,
``/teach/feedback_wrench`` and ``/teach/state`` (everything else, including the unwrapped
heading θ); the six messages of one tick share their MCAP sequence number.

Empty, non-MCAP, foreign (MCAP without teachapp's topics), corrupt and truncated files raise
:class:`~teachapp.errors.RecordingError` with a message that says what is wrong (a truncated file
or a ``.part`` left by a crash: run ``teachapp recover FILE``, or pass ``allow_truncated=True``).
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.records import Channel, Message, Metadata, Schema

from teachapp.errors import RecordingError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording import messages as msg
from teachapp.recording.metadata import META_PARAMS, META_ROBOT, META_SESSION
from teachapp.recording.records import EventRecord, TickRecord, WaypointRecord
from teachapp.recording.scan import RawMessage, ScanEnd, open_recording, scan
from teachapp.recording.standing import WaypointRemoval, recorded_removals, standing_waypoints
from teachapp.recording.topics import (
    TOPIC_EVENTS,
    TOPIC_FEEDBACK_WRENCH,
    TOPIC_JOINT_STATES,
    TOPIC_ODOM,
    TOPIC_ROBOT_DESCRIPTION,
    TOPIC_STATE,
    TOPIC_WAYPOINT_REMOVALS,
    TOPIC_WAYPOINTS,
    TOPIC_WRENCH,
)

_DECODED_TOPICS = frozenset(
    (
        TOPIC_ROBOT_DESCRIPTION,
        TOPIC_JOINT_STATES,
        TOPIC_ODOM,
        TOPIC_WRENCH,
        TOPIC_FEEDBACK_WRENCH,
        TOPIC_STATE,
        TOPIC_WAYPOINTS,
        TOPIC_WAYPOINT_REMOVALS,
        TOPIC_EVENTS,
    )
)


@dataclass
class LoadedRecording:
    """A whole recording, decoded."""

    path: Path
    ticks: list[TickRecord]
    """Every recorded tick, in time order, every field as written."""
    waypoints: list[WaypointRecord]
    events: list[EventRecord]
    metadata: dict[str, dict[str, str]]
    """MCAP metadata records: name → key → value (``teachapp.session``, ``teachapp.robot``, …)."""
    urdf: str
    """The URDF of ``/robot_description`` ('' if absent)."""
    complete: bool = True
    """False for a truncated file read with ``allow_truncated=True``."""
    topic_counts: dict[str, int] = field(default_factory=dict)
    removals: list[WaypointRemoval] = field(default_factory=list)
    """The waypoints withdrawn, in time order, whatever the format version
    (:func:`teachapp.recording.standing.recorded_removals`)."""

    def standing_waypoints(self) -> list[WaypointRecord]:
        """The waypoints marked and not withdrawn
        (:func:`teachapp.recording.standing.standing_waypoints`)."""
        return standing_waypoints(self.waypoints, self.removals)

    def description(self) -> RobotDescription:
        """The robot description the recording was made with."""
        text = self.metadata.get(META_ROBOT, {}).get("description")
        if not text:
            raise RecordingError(f"{self.path}: no robot description in the metadata")
        try:
            return RobotDescription.model_validate_json(text)
        except ValueError as exc:
            raise RecordingError(
                f"{self.path}: invalid robot description in the metadata: {exc}"
            ) from None

    def params_dict(self) -> dict[str, object]:
        """The controller parameters as written (JSON → dict)."""
        try:
            value = json.loads(self.metadata.get(META_PARAMS, {}).get("params", "{}"))
        except json.JSONDecodeError:
            return {}
        return value if isinstance(value, dict) else {}

    @property
    def start_t_ns(self) -> int:
        times = [t.t_ns for t in self.ticks[:1]] + [e.t_ns for e in self.events[:1]]
        return min(times) if times else 0

    @property
    def end_t_ns(self) -> int:
        times = [t.t_ns for t in self.ticks[-1:]] + [e.t_ns for e in self.events[-1:]]
        return max(times) if times else 0


class _TickAssembler:
    """Collects the messages of each tick (keyed by sequence, or time if unsequenced)."""

    def __init__(self) -> None:
        self.ticks: dict[tuple[int, int], TickRecord] = {}
        self.theta: dict[tuple[int, int], float] = {}

    def get(self, message: Message | RawMessage) -> tuple[tuple[int, int], TickRecord]:
        key = (
            (message.sequence, message.log_time) if message.sequence == 0 else (message.sequence, 0)
        )
        tick = self.ticks.get(key)
        if tick is None:
            tick = TickRecord(t_ns=message.log_time)
            self.ticks[key] = tick
        return key, tick

    def add(self, topic: str, message: Message | RawMessage) -> None:
        key, tick = self.get(message)
        data = message.data
        if topic == TOPIC_JOINT_STATES:
            tick.t_ns, tick.q_rad, tick.qd_rad_s = msg.decode_joint_state(data)
        elif topic == TOPIC_ODOM:
            tick.t_ns, tick.base_pose_world, tick.base_twist_base = msg.decode_odometry(data)
        elif topic == TOPIC_WRENCH:
            tick.t_ns, tick.wrench_ext_base = msg.decode_wrench_stamped(data)
        elif topic == TOPIC_FEEDBACK_WRENCH:
            tick.t_ns, tick.wrench_feedback_base = msg.decode_wrench_stamped(data)
        elif topic == TOPIC_STATE:
            self.theta[key] = msg.decode_controller_state_into(data, tick)

    def result(self) -> list[TickRecord]:
        out: list[TickRecord] = []
        for key, tick in self.ticks.items():
            theta = self.theta.get(key)
            if theta is not None:  # the unwrapped heading of /teach/state wins over /odom's
                pose = np.array(tick.base_pose_world, dtype=float)
                pose[2] = theta
                tick.base_pose_world = pose
            out.append(tick)
        out.sort(key=lambda t: t.t_ns)
        return out


def load_recording(path: Path, *, allow_truncated: bool = False) -> LoadedRecording:
    """Decode a recording (see the module docstring); raises :class:`RecordingError`."""
    path = Path(path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    metadata: dict[str, dict[str, str]] = {}
    assembler = _TickAssembler()
    waypoints: list[WaypointRecord] = []
    events: list[EventRecord] = []
    removal_messages: list[WaypointRemoval] = []
    urdf = ""
    counts: dict[str, int] = {}
    end = ScanEnd(complete=False)
    with open_recording(path) as stream:
        try:
            for record in scan(stream, path, end):
                if isinstance(record, Message | RawMessage):
                    channel = channels.get(record.channel_id)
                    if channel is None:
                        raise RecordingError(
                            f"{path}: corrupt MCAP (a message on an unknown channel)"
                        )
                    topic = channel.topic
                    counts[topic] = counts.get(topic, 0) + 1
                    if topic not in _DECODED_TOPICS:
                        continue
                    if topic == TOPIC_WAYPOINTS:
                        waypoints.append(msg.decode_waypoint(record.data))
                    elif topic == TOPIC_EVENTS:
                        events.append(msg.decode_log(record.data))
                    elif topic == TOPIC_WAYPOINT_REMOVALS:
                        removal_messages.append(
                            WaypointRemoval(*msg.decode_waypoint_removal(record.data))
                        )
                    elif topic == TOPIC_ROBOT_DESCRIPTION:
                        urdf = urdf or msg.decode_string(record.data)
                    else:
                        assembler.add(topic, record)
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Metadata):
                    metadata[record.name] = dict(record.metadata)
        except RecordingError as exc:
            raise RecordingError(f"{path}: corrupt recording: {exc}") from None
        except (ValueError, IndexError, KeyError, TypeError, struct.error) as exc:
            raise RecordingError(
                f"{path}: corrupt recording ({type(exc).__name__}: {exc})"
            ) from None
    topics = {c.topic for c in channels.values()}
    if META_SESSION not in metadata and TOPIC_STATE not in topics:
        if not end.complete and not channels:
            raise RecordingError(
                f"{path}: truncated or corrupt MCAP before any data ({end.reason})"
            )
        listed = ", ".join(sorted(topics)) or "none"
        raise RecordingError(
            f"{path} is an MCAP file but not a teachapp recording (no {TOPIC_STATE} topic, "
            f"no {META_SESSION} metadata; its topics: {listed})"
        )
    if not end.complete and not allow_truncated:
        raise RecordingError(
            f"{path} is truncated or unfinished ({end.reason}); "
            f"run `teachapp recover {path}` to make a finished copy"
        )
    waypoints.sort(key=lambda w: (w.t_ns, w.index))
    events.sort(key=lambda e: e.t_ns)
    return LoadedRecording(
        path=path,
        ticks=assembler.result(),
        waypoints=waypoints,
        events=events,
        metadata=metadata,
        urdf=urdf,
        complete=end.complete,
        topic_counts=counts,
        removals=recorded_removals(metadata, removal_messages, events),
    )
