"""The MCAP side of a recording (writer thread): records in, MCAP messages and chunks out.

:class:`McapSink` owns the mcap ``Writer`` over the open ``.part`` stream: the schemas and
channels (:func:`register_topics`), the latched topics and the start event before the first
record, the per-tick messages in one pack (:class:`~teachapp.recording.tick_encoding.TickEncoder`,
appended by :class:`~teachapp.recording.mcap_append.TickAppender`), the markers at their rate,
events and waypoints, the ``queue_full`` and bad-record reports, and the closing events and
summary. It never touches the file system itself: an ``OSError`` of the stream (a full disk)
goes to the caller. A record that cannot be encoded is skipped and reported once per kind of
problem (an ``ERROR`` event); the rest goes on.
"""

from __future__ import annotations

import struct
from typing import IO, Any

import numpy as np
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from pydantic import BaseModel

from teachapp import __version__
from teachapp.control.params import zone_radii_m
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording import messages as msg
from teachapp.recording.frames import FrameTree
from teachapp.recording.markers import MarkerBuilder
from teachapp.recording.mcap_append import TickAppender
from teachapp.recording.metadata import META_SUMMARY
from teachapp.recording.msgdefs import full_definition
from teachapp.recording.record_queue import (
    KIND_BAD_TICK,
    KIND_EVENT,
    KIND_TICK,
    KIND_WAYPOINT,
    QueueItem,
)
from teachapp.recording.records import EventLevel, EventRecord, WaypointRecord
from teachapp.recording.stats import RecordingStats
from teachapp.recording.tick_encoding import TICK_SCALARS, TickEncoder, unpack_tick
from teachapp.recording.topics import (
    MESSAGE_ENCODING,
    PROFILE,
    SCHEMA_ENCODING,
    TICK_TOPICS,
    TOPIC_EVENTS,
    TOPIC_MARKERS,
    TOPIC_ROBOT_DESCRIPTION,
    TOPIC_TF_STATIC,
    TOPIC_WAYPOINT_REMOVALS,
    TOPIC_WAYPOINTS,
    TOPICS,
    qos_profiles_yaml,
)

MAX_T_NS = (2**31 - 1) * 1_000_000_000  # [ns] builtin_interfaces/Time has an int32 second
MIN_T_NS = -(2**31) * 1_000_000_000
_MODE_INDEX = TICK_SCALARS.index("mode")
_ENCODING_ERRORS = (ValueError, TypeError, AttributeError, OverflowError, struct.error)
"""What a record that cannot be encoded raises (an OSError is the disk's, not the record's)."""


def check_time(t_ns: int) -> int:
    """``t_ns`` as an int; ValueError outside the range of a ROS time stamp (int32 seconds)."""
    t = int(t_ns)
    if not MIN_T_NS <= t <= MAX_T_NS:
        raise ValueError(f"time {t} ns is outside the range of a ROS time stamp (int32 seconds)")
    return t


def register_topics(writer: McapWriter) -> dict[str, int]:
    """Register the schema and channel of every topic (:data:`TOPICS`); topic → channel id.

    Each schema holds the full concatenated ``ros2msg`` definition; each channel carries its
    ``offered_qos_profiles``.
    """
    channels: dict[str, int] = {}
    for topic in TOPICS:
        schema_id = writer.register_schema(
            topic.type_name, SCHEMA_ENCODING, full_definition(topic.type_name).encode()
        )
        channels[topic.name] = writer.register_channel(
            topic.name,
            MESSAGE_ENCODING,
            schema_id,
            {"offered_qos_profiles": qos_profiles_yaml(topic.latched)},
        )
    return channels


class McapSink:
    """Writes the records of a recording into an MCAP stream (module docstring).

    ``name`` is the recording's file name (for the start event); ``stats`` is updated here.
    """

    def __init__(
        self,
        stream: IO[bytes],
        *,
        name: str,
        description: RobotDescription,
        params: BaseModel | None,
        metadata: dict[str, dict[str, str]],
        urdf: str,
        chunk_bytes: int,
        marker_rate_hz: float,
        stats: RecordingStats,
    ) -> None:
        self._name = name
        self._urdf = urdf
        self.stats = stats
        joint_names = list(description.arm.joint_names)
        self._frames = FrameTree(urdf, joint_names)
        self._markers = MarkerBuilder(description, *zone_radii_m(params))
        self._marker_period_ns = 0 if marker_rate_hz <= 0 else round(1e9 / marker_rate_hz)
        self._last_marker_ns: int | None = None
        self._seq = 0
        self._started = False
        self._dropped_reported = 0
        self._bad_reasons: set[str] = set()
        self.dirty = False
        """Messages were added since the last :meth:`flush`."""

        self._writer = McapWriter(stream, chunk_size=chunk_bytes, compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library=f"teachapp/{__version__}")
        self._channels = register_topics(self._writer)
        self._appender = TickAppender(self._writer)
        tick_channels = tuple(self._channels[topic] for topic in TICK_TOPICS)
        self._enc_tick = TickEncoder(joint_names, self._frames.arm_edges, tick_channels)
        for key, data in metadata.items():
            self._writer.add_metadata(key, data)
        self._writer.flush()

    # --- records ------------------------------------------------------------------------------
    def write(self, item: QueueItem, dropped_ticks: int) -> None:
        """Write one queued record; ``dropped_ticks``: the queue's count so far (reported
        before the next tick). A record that cannot be encoded is reported, not raised."""
        kind, record = item
        try:
            if kind == KIND_TICK:
                flat, scalars = record
                self._write_tick(flat, scalars, dropped_ticks)
            elif kind == KIND_EVENT:
                self._write_event(record)
            elif kind == KIND_WAYPOINT:
                self._write_waypoint(record)
            elif kind == KIND_BAD_TICK:
                raise ValueError(record[1])
        except _ENCODING_ERRORS as exc:
            what = "TickRecord" if kind in (KIND_TICK, KIND_BAD_TICK) else type(record).__name__
            self._report_bad_record(f"{what}: {exc}")

    def _report_bad_record(self, reason: str) -> None:
        self.stats.bad_records += 1
        if reason in self._bad_reasons:
            return
        self._bad_reasons.add(reason)
        text = f"record skipped, cannot be encoded: {reason}"
        self._write_event(EventRecord(self.stats.last_t_ns, EventLevel.ERROR, "recording", text))

    def report_dropped(self, dropped_ticks: int, t_ns: int, why: str = "") -> None:
        """A ``queue_full`` event for the ticks dropped since the last report, if any."""
        lost = dropped_ticks - self._dropped_reported
        if lost <= 0:
            return
        self._dropped_reported = dropped_ticks
        text = f"recording queue full: {lost} ticks dropped{why}"
        self._write_event(EventRecord(t_ns, EventLevel.WARN, "queue_full", text))

    def _add(self, topic: str, t_ns: int, data: bytes, sequence: int = 0) -> None:
        log_time = t_ns if t_ns > 0 else 0
        self._writer.add_message(
            self._channels[topic], log_time=log_time, data=data, publish_time=log_time,
            sequence=sequence,
        )  # fmt: skip
        self.dirty = True

    def _start(self, t_ns: int) -> None:
        """The latched topics and the start event, stamped with the first time seen."""
        self._started = True
        self.stats.started(t_ns)
        self._add(TOPIC_ROBOT_DESCRIPTION, t_ns, msg.encode_string(self._urdf))
        self._add(TOPIC_TF_STATIC, t_ns, msg.encode_tf(t_ns, self._frames.static))
        text = f"recording started: {self._name}"
        self._write_event(EventRecord(t_ns, EventLevel.INFO, "recording", text))

    def _write_tick(self, flat: np.ndarray, scalars: tuple[Any, ...], dropped_ticks: int) -> None:
        """The six per-tick messages in one pack; the markers when due; the counters."""
        t = check_time(scalars[0])
        blob, layout = self._enc_tick.encode_records(t, self._seq + 1, flat.tolist(), scalars)
        if not self._started:
            self._start(t)
        self.report_dropped(dropped_ticks, t, " (the writer fell behind)")
        self._seq += 1
        self._appender.add_records(t if t > 0 else 0, self._seq, blob, layout)
        self.dirty = True
        if self._marker_period_ns and (
            self._last_marker_ns is None or t - self._last_marker_ns >= self._marker_period_ns
        ):
            self._last_marker_ns = t
            markers = self._markers.build(unpack_tick(flat, scalars))
            self._add(TOPIC_MARKERS, t, msg.encode_marker_array(t, markers))
        self.stats.count_tick(t, scalars[_MODE_INDEX])

    def _write_event(self, event: EventRecord) -> None:
        t = check_time(event.t_ns)
        if not self._started:
            self._start(t)
        self._add(TOPIC_EVENTS, t, msg.encode_log(event))
        if event.removed_waypoint_index is not None:  # as data: docs/recording-format.md
            removal = msg.encode_waypoint_removal(t, event.removed_waypoint_index)
            self._add(TOPIC_WAYPOINT_REMOVALS, t, removal)
            self._markers.remove_waypoint(event.removed_waypoint_index)
        self.stats.count_event(t)

    def _write_waypoint(self, wp: WaypointRecord) -> None:
        t = check_time(wp.t_ns)
        for name, n in (
            ("q_rad", 6),
            ("tcp_position_arm_m", 3),
            ("tcp_rotvec_arm_rad", 3),
            ("base_pose_world", 3),
        ):
            if np.shape(getattr(wp, name)) != (n,):
                raise ValueError(
                    f"waypoint {name} has shape {np.shape(getattr(wp, name))}, expected ({n},)"
                )
        if not self._started:
            self._start(t)
        self._add(TOPIC_WAYPOINTS, t, msg.encode_waypoint(wp))
        self._markers.add_waypoint(wp)
        self.stats.count_waypoint(t)

    # --- chunks and the end -------------------------------------------------------------------
    def flush(self) -> None:
        """Close the open chunk and write it (and everything buffered) to the stream."""
        self._writer.flush()
        self.dirty = False

    def finish(self, *, dropped_ticks: int, dropped_events: int) -> None:
        """The closing events (drops, ``recording stopped``), the summary, the MCAP footer."""
        t = self.stats.last_t_ns
        self.report_dropped(dropped_ticks, t)
        if dropped_events:
            text = f"recording queue full: {dropped_events} events or waypoints dropped"
            self._write_event(EventRecord(t, EventLevel.ERROR, "queue_full", text))
        stats = self.stats
        text = (
            f"recording stopped: {stats.ticks_written} ticks, {stats.waypoints_written} waypoints"
        )
        self._write_event(EventRecord(t, EventLevel.INFO, "recording", text))
        summary = stats.summary_metadata(dropped_ticks=dropped_ticks, dropped_events=dropped_events)
        self._writer.add_metadata(META_SUMMARY, summary)
        self._writer.finish()
