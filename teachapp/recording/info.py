"""What is in a recording, read fast: the summary, the index and the sparse topics only.

:func:`recording_info` never decodes the per-tick topics of a finished file: topic counts and
times come from the MCAP statistics, the metadata through the metadata index, and only the
chunks that hold waypoints or events are opened (the chunk index lists which channels a chunk
holds). A ``.part`` or truncated file has no summary: it is scanned once, completely.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

from teachapp.errors import RecordingError
from teachapp.recording import messages as msg
from teachapp.recording.index import iter_indexed_messages
from teachapp.recording.metadata import META_SESSION, META_SUMMARY
from teachapp.recording.records import EventRecord, WaypointRecord
from teachapp.recording.scan import check_magic, open_recording
from teachapp.recording.standing import WaypointRemoval, recorded_removals, standing_waypoints
from teachapp.recording.topics import (
    TOPIC_EVENTS,
    TOPIC_STATE,
    TOPIC_WAYPOINT_REMOVALS,
    TOPIC_WAYPOINTS,
)


@dataclass
class TopicInfo:
    topic: str
    type: str
    count: int
    rate_hz: float


@dataclass
class RecordingInfo:
    """The overview ``teachapp info`` prints."""

    path: str
    size_bytes: int
    complete: bool
    start_t_ns: int
    end_t_ns: int
    duration_s: float
    message_count: int
    topics: list[TopicInfo]
    modes_visited: list[str]
    mode_time_s: dict[str, float]
    waypoints: list[WaypointRecord]
    """Every waypoint in the file, withdrawn ones too."""
    events: list[EventRecord]
    metadata: dict[str, dict[str, str]]
    notes: list[str] = field(default_factory=list)
    removals: list[WaypointRemoval] = field(default_factory=list)
    """The waypoints withdrawn, in time order (read as :mod:`teachapp.recording.standing` says)."""

    def standing_waypoints(self) -> list[WaypointRecord]:
        """The waypoints marked and not withdrawn (what export and execute use)."""
        return standing_waypoints(self.waypoints, self.removals)

    def to_json_dict(self) -> dict[str, Any]:
        out = asdict(self)
        standing = {id(w) for w in self.standing_waypoints()}
        out["waypoints"] = [
            {
                "index": w.index,
                "label": w.label,
                "standing": id(w) in standing,
                "t_ns": w.t_ns,
                "time_s": (w.t_ns - self.start_t_ns) / 1e9,
                "q_rad": [float(v) for v in w.q_rad],
                "tcp_position_arm_m": [float(v) for v in w.tcp_position_arm_m],
                "tcp_rotvec_arm_rad": [float(v) for v in w.tcp_rotvec_arm_rad],
                "base_pose_world": [float(v) for v in w.base_pose_world],
            }
            for w in self.waypoints
        ]
        out["events"] = [
            {
                "t_ns": e.t_ns,
                "time_s": (e.t_ns - self.start_t_ns) / 1e9,
                "level": e.level.name,
                "kind": e.kind,
                "text": e.text,
            }
            for e in self.events
        ]
        return out


def _is_teachapp(metadata: dict[str, dict[str, str]], topics: set[str], path: Path) -> None:
    if META_SESSION not in metadata and TOPIC_STATE not in topics:
        raise RecordingError(
            f"{path} is an MCAP file but not a teachapp recording "
            f"(topics: {', '.join(sorted(topics)) or 'none'})"
        )


def _modes_from_summary(metadata: dict[str, dict[str, str]]) -> tuple[list[str], dict[str, float]]:
    summary = metadata.get(META_SUMMARY, {})
    try:
        modes = json.loads(summary.get("modes_visited", "[]"))
        times = json.loads(summary.get("mode_time_s", "{}"))
    except json.JSONDecodeError:
        return [], {}
    return [str(m) for m in modes], {str(k): float(v) for k, v in times.items()}


def recording_info(path: Path) -> RecordingInfo:
    """The overview of a recording (see the module docstring)."""
    path = Path(path)
    with open_recording(path) as stream:
        check_magic(stream, path)
        size = path.stat().st_size
        try:
            reader = make_reader(stream)
            summary = reader.get_summary()
        except Exception:
            summary = None
        if summary is None or summary.statistics is None:
            return _info_by_scan(path, size)
        try:
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            topics = {c.topic for c in summary.channels.values()}
            _is_teachapp(metadata, topics, path)
            waypoints: list[WaypointRecord] = []
            events: list[EventRecord] = []
            removal_messages: list[WaypointRemoval] = []
            by_topic = {c.topic: c.id for c in summary.channels.values()}
            sparse_topics = (TOPIC_WAYPOINTS, TOPIC_EVENTS, TOPIC_WAYPOINT_REMOVALS)
            sparse = [by_topic[t] for t in sparse_topics if t in by_topic]
            for cid, _, _, data in iter_indexed_messages(stream, summary, sparse):
                if cid == by_topic.get(TOPIC_WAYPOINTS):
                    waypoints.append(msg.decode_waypoint(data))
                elif cid == by_topic.get(TOPIC_WAYPOINT_REMOVALS):
                    removal_messages.append(WaypointRemoval(*msg.decode_waypoint_removal(data)))
                else:
                    events.append(msg.decode_log(data))
            modes, mode_time = _modes_from_summary(metadata)
            if not modes:  # a file without the summary record: the first state's mode at least
                for _, _, message in reader.iter_messages(topics=[TOPIC_STATE]):
                    modes = [msg.decode_controller_mode(message.data)[1]]
                    break
        except RecordingError as exc:
            raise RecordingError(f"{path}: {exc}") from None
        except Exception as exc:
            raise RecordingError(
                f"{path}: corrupt recording ({type(exc).__name__}: {exc})"
            ) from None
    stats = summary.statistics
    start, end = stats.message_start_time, stats.message_end_time
    duration = max(end - start, 0) / 1e9
    infos = []
    for channel in summary.channels.values():
        schema = summary.schemas.get(channel.schema_id)
        count = stats.channel_message_counts.get(channel.id, 0)
        infos.append(
            TopicInfo(
                channel.topic,
                schema.name if schema else "",
                count,
                count / duration if duration > 0 else 0.0,
            )
        )
    return RecordingInfo(
        path=str(path),
        size_bytes=size,
        complete=True,
        start_t_ns=start,
        end_t_ns=end,
        duration_s=duration,
        message_count=stats.message_count,
        topics=infos,
        modes_visited=modes,
        mode_time_s=mode_time,
        waypoints=waypoints,
        events=events,
        metadata=metadata,
        removals=recorded_removals(metadata, removal_messages, events),
    )


def _info_by_scan(path: Path, size: int) -> RecordingInfo:
    from teachapp.recording.reader import load_recording

    rec = load_recording(path, allow_truncated=True)
    modes: dict[str, float] = {}
    for prev, tick in zip(rec.ticks, rec.ticks[1:], strict=False):
        modes[prev.mode] = modes.get(prev.mode, 0.0) + (tick.t_ns - prev.t_ns) / 1e9
    if rec.ticks:
        modes.setdefault(rec.ticks[-1].mode, 0.0)
    start, end = rec.start_t_ns, rec.end_t_ns
    duration = max(end - start, 0) / 1e9
    from teachapp.recording.topics import TOPIC_BY_NAME

    topics = [
        TopicInfo(
            t,
            TOPIC_BY_NAME[t].type_name if t in TOPIC_BY_NAME else "",
            n,
            n / duration if duration > 0 else 0.0,
        )
        for t, n in rec.topic_counts.items()
    ]
    return RecordingInfo(
        path=str(path),
        size_bytes=size,
        complete=rec.complete,
        start_t_ns=start,
        end_t_ns=end,
        duration_s=duration,
        message_count=sum(rec.topic_counts.values()),
        topics=topics,
        modes_visited=list(modes),
        mode_time_s=modes,
        waypoints=rec.waypoints,
        events=rec.events,
        metadata=rec.metadata,
        notes=[] if rec.complete else [f"unfinished file: run `teachapp recover {path}`"],
        removals=rec.removals,
    )
