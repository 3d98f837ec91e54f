"""The demonstration recorder: a :class:`~teachapp.recording.records.TickSink` writing MCAP.

Data flow::

    control thread                         writer thread (this module)
    ──────────────                         ───────────────────────────
    log_tick(tick) ─ snapshot ─┐
    log_event(event) ──────────┼─► deque ─► CDR encode ─► mcap Writer ─► NAME.mcap.part
    log_waypoint(wp) ──────────┘  (bounded)               flush ≤ 0.5 s        │
                                                                close() ─► NAME.mcap

- The control thread only copies the tick and appends it to a bounded deque: no lock, no I/O,
  no encoding. A full queue drops the tick and counts it; the writer thread then logs a
  ``queue_full`` event. Events and waypoints have a reserve beyond the tick capacity.
- The writer thread closes a chunk and flushes (and fsyncs) the file at least every
  ``flush_period_s`` (0.5 s): a killed process loses at most that plus the queue
  (:func:`teachapp.recording.recover.recover` turns the ``.part`` into a finished file).
- ``rate_hz`` records ticks at a lower rate than the control loop; events and waypoints are
  always kept.
- Nothing is ever overwritten: :meth:`DemoRecorder.create` refuses a path whose ``.mcap`` or
  ``.mcap.part`` exists (use :func:`teachapp.recording.paths.safe_recording_path` for a fresh
  name); if the final name was taken while recording, :meth:`close` picks ``NAME-1.mcap`` ….

The file layout (topics, types, metadata) is described in ``docs/recording-format.md``.
"""

from __future__ import annotations

import atexit
import json
import math
import os
import struct
import threading
import time
import weakref
from collections import deque
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from pydantic import BaseModel

from teachapp import __version__
from teachapp.control.params import zone_radii_m
from teachapp.errors import InvalidInputError, RecordingError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording import messages as msg
from teachapp.recording.frames import FrameTree, robot_urdf_for
from teachapp.recording.markers import MarkerBuilder
from teachapp.recording.mcap_append import TickAppender
from teachapp.recording.metadata import (
    META_PARAMS,
    META_ROBOT,
    META_SESSION,
    META_SUMMARY,
    META_USER,
    session_metadata,
)
from teachapp.recording.msgdefs import full_definition
from teachapp.recording.paths import (
    SUFFIX,
    finish_part,
    is_taken,
    lock_exclusive,
    part_path_of,
)
from teachapp.recording.records import EventLevel, EventRecord, TickRecord, WaypointRecord
from teachapp.recording.tick_encoding import (
    TICK_ARRAYS,
    TICK_SCALARS,
    ControllerStateEncoder,
    JointStateEncoder,
    OdometryEncoder,
    TfEncoder,
    TickEncoder,
    WrenchStampedEncoder,
    pack_tick,
    snapshot_tick,
    unpack_tick,
)
from teachapp.recording.topics import (
    FRAME_BASE,
    MESSAGE_ENCODING,
    PROFILE,
    SCHEMA_ENCODING,
    TICK_TOPICS,
    TOPIC_EVENTS,
    TOPIC_FEEDBACK_WRENCH,
    TOPIC_JOINT_STATES,
    TOPIC_MARKERS,
    TOPIC_ODOM,
    TOPIC_ROBOT_DESCRIPTION,
    TOPIC_STATE,
    TOPIC_TF,
    TOPIC_TF_STATIC,
    TOPIC_WAYPOINTS,
    TOPIC_WRENCH,
    TOPICS,
    qos_profiles_yaml,
)

__all__ = [
    "DEFAULT_CHUNK_BYTES",
    "DEFAULT_FLUSH_PERIOD_S",
    "DEFAULT_MARKER_RATE_HZ",
    "DEFAULT_QUEUE_TICKS",
    "EVENT_RESERVE",
    "MAX_T_NS",
    "META_PARAMS",
    "META_ROBOT",
    "META_SESSION",
    "META_SUMMARY",
    "META_USER",
    "MIN_T_NS",
    "DemoRecorder",
    "finish_part",
    "pack_tick",
    "register_topics",
    "session_metadata",
]  # META_*, session_metadata, pack_tick, finish_part: re-exported from their modules

DEFAULT_QUEUE_TICKS = 5000  # ticks the queue holds (10 s at 500 Hz) before it drops
EVENT_RESERVE = 1000  # further events/waypoints accepted when the tick capacity is full
DEFAULT_FLUSH_PERIOD_S = 0.5  # [s] chunk close + flush period of the writer thread
DEFAULT_CHUNK_BYTES = 512 * 1024  # [B] a chunk also closes when it reaches this size
DEFAULT_MARKER_RATE_HZ = 10.0  # [Hz] rate of /teach/markers
_POLL_S = 0.01  # [s] how often an idle writer thread looks at the queue
_MODE_INDEX = TICK_SCALARS.index("mode")
_TICK_TOPICS = TICK_TOPICS  # the order of TickEncoder.encode and of _write_tick
MAX_T_NS = (2**31 - 1) * 1_000_000_000  # [ns] builtin_interfaces/Time has an int32 second
MIN_T_NS = -(2**31) * 1_000_000_000


def _check_time(t_ns: int) -> int:
    t = int(t_ns)
    if not MIN_T_NS <= t <= MAX_T_NS:
        raise ValueError(f"time {t} ns is outside the range of a ROS time stamp (int32 seconds)")
    return t


_KIND_TICK = 0
_KIND_EVENT = 1
_KIND_WAYPOINT = 2
_KIND_PACKED_TICK = 3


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


class DemoRecorder:
    """Records a demonstration to ``NAME.mcap`` (see the module docstring); a :class:`TickSink`.

    Example::

        path = safe_recording_path(Path("recordings"), "pick shelf 3")
        with DemoRecorder.create(path, description=desc, params=params, task="pick") as rec:
            loop.add_sink(rec)
            ...
        # rec.path is the finished NAME.mcap
    """

    def __init__(
        self,
        final_path: Path,
        stream: IO[bytes],
        *,
        description: RobotDescription,
        params: BaseModel | None,
        metadata: dict[str, dict[str, str]],
        urdf: str,
        rate_hz: float | None,
        queue_ticks: int,
        flush_period_s: float,
        chunk_bytes: int,
        marker_rate_hz: float,
        fsync: bool,
        blocking: bool | None = None,
    ) -> None:
        self._final_path = final_path
        self._part_path = part_path_of(final_path)
        self._stream = stream
        self._fsync = fsync
        self._blocking = blocking
        self._clock0: tuple[int, float] | None = None
        """(first control time [ns], wall time [s]) of log_tick: is the producer real time?"""
        self._queue: deque[tuple[int, Any]] = deque()
        self._queue_ticks = queue_ticks
        self._queue_events = queue_ticks + EVENT_RESERVE
        self._period_ns = None if rate_hz is None else round(1e9 / rate_hz)
        self._next_keep_ns: int | None = None
        self._marker_period_ns = 0 if marker_rate_hz <= 0 else round(1e9 / marker_rate_hz)
        self._flush_period_s = flush_period_s
        self._description = description
        self._joint_names = list(description.arm.joint_names)
        self._urdf = urdf
        self._frames = FrameTree(urdf, self._joint_names)
        edges = [
            (tf.parent, tf.child) for tf in self._frames.tick_transforms(np.zeros(3), np.zeros(6))
        ]
        self._enc_tf = TfEncoder(edges)
        self._enc_joints = JointStateEncoder(self._joint_names)
        self._enc_odom = OdometryEncoder()
        self._enc_wrench = WrenchStampedEncoder(FRAME_BASE)
        self._enc_state = ControllerStateEncoder()
        self._markers = MarkerBuilder(description, *zone_radii_m(params))
        # Counters (written by one thread each; read by the other only for reporting).
        self.dropped_ticks = 0
        """Ticks dropped because the queue was full (each drop is reported by an event)."""
        self._dropped_reported = 0
        self.dropped_events = 0
        """Events and waypoints dropped beyond the event reserve (reported at close)."""
        self.ticks_written = 0
        self.bad_records = 0
        """Records skipped because they cannot be encoded (each kind of problem is an event)."""
        self._bad_reasons: set[str] = set()
        self.events_written = 0
        self.waypoints_written = 0
        self._seq = 0
        self._latched_written = False
        self._first_t_ns: int | None = None
        self._last_t_ns = 0
        self._last_marker_ns: int | None = None
        self._mode_time_ns: dict[str, int] = {}
        self._last_mode: tuple[str, int] | None = None
        self._error: BaseException | None = None
        self._closed = False
        self._result: Path | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()

        self._writer = McapWriter(stream, chunk_size=chunk_bytes, compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library=f"teachapp/{__version__}")
        self._channels = register_topics(self._writer)
        self._appender = TickAppender(self._writer)
        self._tick_channels = tuple(self._channels[topic] for topic in _TICK_TOPICS)
        self._enc_tick = TickEncoder(self._joint_names, self._frames.arm_edges, self._tick_channels)
        for name, data in metadata.items():
            self._writer.add_metadata(name, data)
        self._writer.flush()
        self._sync()
        self._last_flush = time.monotonic()
        self._unflushed = False
        self._sync_wanted = threading.Event()
        self._sync_stop = False
        self._sync_thread = threading.Thread(
            target=self._sync_loop, name=f"recorder-fsync:{final_path.name}", daemon=True
        )
        self._sync_thread.start()
        self._thread = threading.Thread(
            target=self._run, name=f"recorder:{final_path.name}", daemon=True
        )
        self._thread.start()
        _LIVE.add(self)

    # ------------------------------------------------------------------ creation

    @classmethod
    def create(
        cls,
        path: Path,
        *,
        description: RobotDescription,
        params: BaseModel | None,
        task: str = "",
        note: str = "",
        metadata: Mapping[str, str] | None = None,
        rate_hz: float | None = None,
        queue_ticks: int = DEFAULT_QUEUE_TICKS,
        flush_period_s: float = DEFAULT_FLUSH_PERIOD_S,
        chunk_bytes: int = DEFAULT_CHUNK_BYTES,
        marker_rate_hz: float = DEFAULT_MARKER_RATE_HZ,
        fsync: bool = True,
        blocking: bool | None = None,
    ) -> DemoRecorder:
        """Start recording to ``path`` (``.mcap`` appended if missing), written as ``path.part``.

        ``rate_hz``: record ticks at most this often [Hz] (None: every tick). ``metadata``:
        extra key → value strings stored in the ``teachapp.user`` metadata record.
        ``blocking``: what a full queue does. False: drop (a real-time control thread never
        waits). True: wait for room (a producer that is not real time: a headless simulation,
        a test). None (default): drop, unless the control clock runs more than twice as fast
        as the wall clock — then nobody waits in real time and the producer is made to wait.
        Raises :class:`RecordingError` if ``path`` or ``path.part`` exists (nothing is ever
        overwritten) or cannot be written.
        """
        path = Path(path)
        if not path.name.endswith(SUFFIX):
            path = path.with_name(path.name + SUFFIX)
        if rate_hz is not None and not (math.isfinite(rate_hz) and rate_hz > 0):
            raise InvalidInputError(
                f"rate_hz must be a positive number of Hz or None, not {rate_hz}"
            )
        if not (math.isfinite(flush_period_s) and 0 < flush_period_s <= 1.0):
            raise InvalidInputError(f"flush_period_s must be in (0, 1] s, not {flush_period_s}")
        if queue_ticks < 1:
            raise InvalidInputError(f"queue_ticks must be at least 1, not {queue_ticks}")
        if is_taken(path):
            raise RecordingError(
                f"{path} or {part_path_of(path).name} exists; a recording never overwrites a file "
                "(choose another name, or use safe_recording_path for a unique one)"
            )
        urdf, urdf_source = robot_urdf_for(description)
        meta = session_metadata(
            description=description,
            params=params,
            task=task,
            note=note,
            rate_hz=rate_hz,
            urdf_source=urdf_source,
        )
        if metadata:
            meta[META_USER] = {str(k): str(v) for k, v in metadata.items()}
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            stream = open(part_path_of(path), "xb")
        except FileExistsError:
            raise RecordingError(
                f"{part_path_of(path)} exists; a recording never overwrites a file"
            ) from None
        except OSError as exc:
            raise RecordingError(
                f"cannot create the recording {part_path_of(path)}: {exc.strerror}"
            ) from None
        lock_exclusive(stream.fileno())
        try:
            return cls(
                path,
                stream,
                description=description,
                params=params,
                metadata=meta,
                urdf=urdf,
                rate_hz=rate_hz,
                queue_ticks=queue_ticks,
                flush_period_s=flush_period_s,
                chunk_bytes=chunk_bytes,
                marker_rate_hz=marker_rate_hz,
                fsync=fsync,
                blocking=blocking,
            )
        except BaseException:
            stream.close()
            raise

    # ------------------------------------------------------------------ TickSink (control thread)

    def log_tick(self, tick: TickRecord) -> None:
        """Queue a tick (a copy of it); never blocks. Skipped ticks (``rate_hz``) cost ~nothing."""
        if self._closed:
            return
        if self._clock0 is None:
            self._clock0 = (int(tick.t_ns), time.monotonic())
        period = self._period_ns
        if period is not None:
            t = tick.t_ns
            nxt = self._next_keep_ns
            if nxt is not None and t < nxt:
                return
            self._next_keep_ns = t + period if nxt is None or t - nxt >= period else nxt + period
        if len(self._queue) >= self._queue_ticks and not self._wait_for_room(
            self._queue_ticks, tick.t_ns
        ):
            self.dropped_ticks += 1
            return
        packed = pack_tick(tick)
        if packed is None:
            self._queue.append((_KIND_TICK, snapshot_tick(tick)))
        else:
            self._queue.append((_KIND_PACKED_TICK, packed))

    def faster_than_real_time(self, t_ns: int) -> bool:
        """Since the first tick, the control clock has run more than twice as fast as the wall
        clock (a headless simulation; a real-time loop runs at 1×, catching up included)."""
        clock0 = self._clock0
        if clock0 is None:
            return False
        wall_s = time.monotonic() - clock0[1]
        return (int(t_ns) - clock0[0]) * 1e-9 > 2.0 * wall_s

    def _wait_for_room(self, capacity: int, t_ns: int) -> bool:
        """Wait until the queue has room if blocking (see :meth:`create`); False: drop."""
        blocking = self._blocking
        if blocking is None:
            blocking = self.faster_than_real_time(t_ns)
        if not blocking:
            return False
        while len(self._queue) >= capacity:
            if not self._thread.is_alive():
                return False
            time.sleep(_POLL_S / 10)
        return True

    def log_event(self, event: EventRecord) -> None:
        """Queue an event; never blocks (always kept, within the event reserve)."""
        if self._closed:
            return
        if len(self._queue) >= self._queue_events and not self._wait_for_room(
            self._queue_events, event.t_ns
        ):
            self.dropped_events += 1
            return
        self._queue.append((_KIND_EVENT, event))

    def log_waypoint(self, waypoint: WaypointRecord) -> None:
        """Queue a waypoint; never blocks (always kept, within the event reserve)."""
        if self._closed:
            return
        if len(self._queue) >= self._queue_events and not self._wait_for_room(
            self._queue_events, waypoint.t_ns
        ):
            self.dropped_events += 1
            return
        self._queue.append((_KIND_WAYPOINT, waypoint))

    # ------------------------------------------------------------------ state

    @property
    def path(self) -> Path:
        """The finished file after :meth:`close`, else the name it will get."""
        return self._result or self._final_path

    @property
    def part_path(self) -> Path:
        return self._part_path

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def error(self) -> BaseException | None:
        """The error that stopped the writer thread (disk full, …), or None."""
        return self._error

    @property
    def queue_length(self) -> int:
        return len(self._queue)

    # ------------------------------------------------------------------ writer thread

    def _run(self) -> None:
        try:
            while True:
                stopping = self._stop.is_set()
                wrote = self._drain()
                if self._unflushed and time.monotonic() - self._last_flush >= self._flush_period_s:
                    self._flush()
                if stopping and not self._queue:
                    break
                if not wrote:
                    self._stop.wait(_POLL_S)
        except BaseException as exc:
            self._error = exc

    def _drain(self) -> int:
        n = 0
        queue = self._queue
        while queue:
            kind, item = queue.popleft()
            try:
                if kind == _KIND_PACKED_TICK:
                    self._write_packed_tick(*item)
                elif kind == _KIND_TICK:
                    self._write_tick(item)
                elif kind == _KIND_EVENT:
                    self._write_event(item)
                else:
                    self._write_waypoint(item)
            except (ValueError, TypeError, AttributeError, OverflowError, struct.error) as exc:
                self._report_bad_record(item, exc)
            n += 1
            if n % 256 == 0 and time.monotonic() - self._last_flush >= self._flush_period_s:
                self._flush()
        return n

    def _report_bad_record(self, item: object, exc: BaseException) -> None:
        """A record that cannot be encoded is skipped and reported once per kind of problem."""
        self.bad_records += 1
        reason = f"{type(item).__name__}: {exc}"
        if reason in self._bad_reasons:
            return
        self._bad_reasons.add(reason)
        t_ns = self._last_t_ns
        self._write_event(
            EventRecord(
                t_ns, EventLevel.ERROR, "recording", f"record skipped, cannot be encoded: {reason}"
            )
        )

    def _flush(self) -> None:
        """Close the open chunk and hand it to the OS (it survives a kill from here on); the
        fsync (for a power loss) runs on its own thread so a slow disk never delays a flush."""
        self._writer.flush()
        if self._fsync:
            self._sync_wanted.set()
        self._last_flush = time.monotonic()
        self._unflushed = False

    def _sync(self) -> None:
        if self._fsync:
            os.fsync(self._stream.fileno())

    def _sync_loop(self) -> None:
        while True:
            self._sync_wanted.wait()
            self._sync_wanted.clear()
            if self._sync_stop:
                return
            try:
                os.fsync(self._stream.fileno())
            except (OSError, ValueError):  # the data is written; only durability is at stake
                pass

    def _stop_sync_thread(self) -> None:
        self._sync_stop = True
        self._sync_wanted.set()
        self._sync_thread.join()

    def _add(self, topic: str, t_ns: int, data: bytes, sequence: int = 0) -> None:
        log_time = t_ns if t_ns > 0 else 0
        self._writer.add_message(
            self._channels[topic],
            log_time=log_time,
            data=data,
            publish_time=log_time,
            sequence=sequence,
        )
        self._unflushed = True

    def _start(self, t_ns: int) -> None:
        """The latched topics and the start event, stamped with the first time seen."""
        self._latched_written = True
        self._first_t_ns = t_ns
        self._add(TOPIC_ROBOT_DESCRIPTION, t_ns, msg.encode_string(self._urdf))
        self._add(TOPIC_TF_STATIC, t_ns, msg.encode_tf(t_ns, self._frames.static))
        self._write_event(
            EventRecord(
                t_ns, EventLevel.INFO, "recording", f"recording started: {self._final_path.name}"
            )
        )

    def _before_tick(self, t: int) -> None:
        """The latched topics before the first tick; the report of ticks dropped so far."""
        if not self._latched_written:
            self._start(t)
        if self.dropped_ticks > self._dropped_reported:
            lost = self.dropped_ticks - self._dropped_reported
            self._dropped_reported += lost
            self._write_event(
                EventRecord(
                    t,
                    EventLevel.WARN,
                    "queue_full",
                    f"recording queue full: {lost} ticks dropped (the writer fell behind)",
                )
            )

    def _write_packed_tick(self, flat: np.ndarray, scalars: tuple[Any, ...]) -> None:
        """A tick as :func:`pack_tick` copied it: the per-tick messages in one pack each
        (:class:`~teachapp.recording.tick_encoding.TickEncoder`), no TickRecord on the way."""
        t = _check_time(scalars[0])
        encoded = self._enc_tick.encode_records(t, self._seq + 1, flat.tolist(), scalars)
        if encoded is None:  # more (mode, fault) pairs than compiled layouts
            self._write_tick(unpack_tick(flat, scalars))
            return
        self._before_tick(t)
        self._seq += 1
        blob, layout = encoded
        self._appender.add_records(t if t > 0 else 0, self._seq, blob, layout)
        self._unflushed = True
        self._after_tick(t, scalars[_MODE_INDEX], flat, scalars)

    def _write_tick(self, tick: TickRecord) -> None:
        t = _check_time(tick.t_ns)
        for name, n in TICK_ARRAYS:
            if getattr(tick, name).shape != (n,):
                raise ValueError(f"{name} has shape {getattr(tick, name).shape}, expected ({n},)")
        self._before_tick(t)
        transforms = self._frames.tick_transforms(tick.base_pose_world, tick.q_rad)
        payloads = (
            (TOPIC_TF, self._enc_tf.encode(t, transforms)),
            (TOPIC_JOINT_STATES, self._enc_joints.encode(t, tick)),
            (TOPIC_ODOM, self._enc_odom.encode(t, tick)),
            (TOPIC_WRENCH, self._enc_wrench.encode(t, tick.wrench_ext_base)),
            (TOPIC_FEEDBACK_WRENCH, self._enc_wrench.encode(t, tick.wrench_feedback_base)),
            (TOPIC_STATE, self._enc_state.encode(t, tick)),
        )  # all encoded before any is written: a tick is written whole or not at all
        self._seq += 1
        seq = self._seq
        add = self._add
        for topic, data in payloads:
            add(topic, t, data, seq)
        self._after_tick(t, tick.mode, tick)

    def _after_tick(
        self, t: int, mode: str, tick: TickRecord | np.ndarray, scalars: tuple[Any, ...] = ()
    ) -> None:
        """The markers when due (``tick`` a TickRecord, or a packed vector and ``scalars``),
        the counters and the time per mode."""
        if self._marker_period_ns and (
            self._last_marker_ns is None or t - self._last_marker_ns >= self._marker_period_ns
        ):
            self._last_marker_ns = t
            record = tick if isinstance(tick, TickRecord) else unpack_tick(tick, scalars)
            self._add(TOPIC_MARKERS, t, msg.encode_marker_array(t, self._markers.build(record)))
        self.ticks_written += 1
        if self._last_mode is not None:
            prev_mode, t_prev = self._last_mode
            self._mode_time_ns[prev_mode] = self._mode_time_ns.get(prev_mode, 0) + max(
                t - t_prev, 0
            )
        self._mode_time_ns.setdefault(mode, 0)
        self._last_mode = (mode, t)
        self._last_t_ns = max(self._last_t_ns, t)

    def _write_event(self, event: EventRecord) -> None:
        _check_time(event.t_ns)
        if not self._latched_written:
            self._start(int(event.t_ns))
        self._add(TOPIC_EVENTS, int(event.t_ns), msg.encode_log(event))
        self.events_written += 1
        self._last_t_ns = max(self._last_t_ns, int(event.t_ns))

    def _write_waypoint(self, wp: WaypointRecord) -> None:
        _check_time(wp.t_ns)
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
        if not self._latched_written:
            self._start(int(wp.t_ns))
        self._add(TOPIC_WAYPOINTS, int(wp.t_ns), msg.encode_waypoint(wp))
        self._markers.add_waypoint(wp)
        self.waypoints_written += 1
        self._last_t_ns = max(self._last_t_ns, int(wp.t_ns))

    # ------------------------------------------------------------------ closing

    def summary_metadata(self) -> dict[str, str]:
        """The ``teachapp.summary`` record written at a clean close."""
        first = self._first_t_ns or 0
        return {
            "clean_close": "true",
            "ticks": str(self.ticks_written),
            "events": str(self.events_written),
            "waypoints": str(self.waypoints_written),
            "dropped_ticks": str(self.dropped_ticks),
            "dropped_events": str(self.dropped_events),
            "first_t_ns": str(first),
            "last_t_ns": str(self._last_t_ns),
            "modes_visited": json.dumps(list(self._mode_time_ns)),
            "mode_time_s": json.dumps({m: t / 1e9 for m, t in self._mode_time_ns.items()}),
        }

    def close(self) -> Path:
        """Write what is queued, finish the file and rename it to ``NAME.mcap``; returns that path.

        Idempotent. If the writer thread failed (disk full, …), the ``.part`` is kept for
        :func:`~teachapp.recording.recover.recover` and :class:`RecordingError` is raised.
        """
        with self._lock:
            if self._result is not None:
                return self._result
            self._closed = True
            self._stop.set()
            self._thread.join()
            self._stop_sync_thread()
            _LIVE.discard(self)
            if self._error is not None:
                self._stream.close()
                raise RecordingError(
                    f"recording to {self._part_path} failed: {self._error}; "
                    f"the file was kept: run `teachapp recover {self._part_path}`"
                )
            try:
                if self.dropped_ticks > self._dropped_reported:
                    lost = self.dropped_ticks - self._dropped_reported
                    self._dropped_reported += lost
                    self._write_event(
                        EventRecord(
                            self._last_t_ns,
                            EventLevel.WARN,
                            "queue_full",
                            f"recording queue full: {lost} ticks dropped",
                        )
                    )
                if self.dropped_events:
                    self._write_event(
                        EventRecord(
                            self._last_t_ns,
                            EventLevel.ERROR,
                            "queue_full",
                            f"recording queue full: {self.dropped_events} events or waypoints "
                            "dropped",
                        )
                    )
                self._write_event(
                    EventRecord(
                        self._last_t_ns,
                        EventLevel.INFO,
                        "recording",
                        f"recording stopped: {self.ticks_written} ticks, "
                        f"{self.waypoints_written} waypoints",
                    )
                )
                self._writer.add_metadata(META_SUMMARY, self.summary_metadata())
                self._writer.finish()
                self._stream.flush()
                self._sync()
            except OSError as exc:
                raise RecordingError(
                    f"cannot finish the recording {self._part_path}: {exc.strerror}; "
                    f"run `teachapp recover {self._part_path}`"
                ) from None
            finally:
                self._stream.close()
            self._result = finish_part(self._part_path, self._final_path)
            return self._result

    def __enter__(self) -> DemoRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


_LIVE: weakref.WeakSet[DemoRecorder] = weakref.WeakSet()
"""Recorders not closed yet: closed at interpreter exit, so a normal exit finishes the file."""


@atexit.register
def _close_live_recorders() -> None:
    for recorder in list(_LIVE):
        try:
            recorder.close()
        except Exception:
            pass
