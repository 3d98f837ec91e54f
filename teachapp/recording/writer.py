"""The demonstration recorder: a :class:`~teachapp.recording.records.TickSink` writing MCAP.

Data flow and who does what::

    control thread            │ writer thread (DemoRecorder._run)        │ helper thread
    ──────────────            │ ─────────────────────────────────        │ ─────────────
    log_tick/event/waypoint   │                                          │
      └▶ RecordQueue ─────────┼─▶ McapSink: encode, append to the chunk  │
         decimate, copy,      │   every ≤ 0.5 s: close the chunk, write ─┼─▶ fsync
         queue or drop        │   it, check the file is still there      │
         (record_queue.py)    │   (mcap_sink.py, part_file.py)           │ (part_file.py)
                              │ close(): summary, NAME.mcap.part → NAME.mcap

- **Control thread** (:class:`~teachapp.recording.record_queue.RecordQueue`): a tick costs a
  copy and a ``deque.append``; no lock, no I/O, no encoding. It never waits for the writer
  unless the producer asked to be paced (``blocking=True``: not real time) or runs more than
  twice as fast as the wall clock (``blocking=None``); a full queue otherwise drops the tick,
  counts it and the file gets a ``queue_full`` event (see that module for the policy).
- **Writer thread**: :class:`~teachapp.recording.mcap_sink.McapSink` turns the records into
  MCAP (one tick path: the packed tick, six messages in one pack); at least every
  ``flush_period_s`` (0.5 s) the chunk is closed and handed to the OS, so a killed process
  loses at most that plus the queue (:func:`teachapp.recording.recover.recover` turns the
  ``.part`` into a finished file).
- **Statistics** (:class:`~teachapp.recording.stats.RecordingStats`): what was written, the time
  per mode; the ``teachapp.summary`` record at close.
- **Storage failure** (a full disk, an I/O error, the folder removed): the writer thread stops,
  the queue stops taking records, the ``.part`` keeps what was written (re-made from the open
  file if its folder vanished, :class:`~teachapp.recording.part_file.PartFile`), and
  ``on_failure`` (if given) is called once with a
  :class:`~teachapp.recording.part_file.StorageFailure`; :meth:`DemoRecorder.close` then raises
  :class:`RecordingError` naming ``teachapp recover``. Nothing reaches the control thread.
- Nothing is ever overwritten: :meth:`DemoRecorder.create` refuses a path whose ``.mcap`` or
  ``.mcap.part`` exists (use :func:`teachapp.recording.paths.safe_recording_path` for a fresh
  name); if the final name was taken while recording, :meth:`close` picks ``NAME-1.mcap`` ….
- A recorder not closed when the interpreter exits normally is closed then (each registers
  its own exit handler while open): the file is finished.

The file layout (topics, types, metadata) is described in ``docs/recording-format.md``.
"""

from __future__ import annotations

import atexit
import contextlib
import math
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from types import TracebackType

from pydantic import BaseModel

from teachapp.errors import InvalidInputError, RecordingError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.frames import robot_urdf_for
from teachapp.recording.mcap_sink import MAX_T_NS, MIN_T_NS, McapSink, register_topics
from teachapp.recording.metadata import (
    META_PARAMS,
    META_ROBOT,
    META_SESSION,
    META_SUMMARY,
    META_USER,
    session_metadata,
)
from teachapp.recording.part_file import PartFile, PartVanished, StorageFailure
from teachapp.recording.paths import SUFFIX, finish_part, is_taken, part_path_of
from teachapp.recording.record_queue import DEFAULT_QUEUE_TICKS, EVENT_RESERVE, RecordQueue
from teachapp.recording.records import EventRecord, TickRecord, WaypointRecord
from teachapp.recording.stats import RecordingStats
from teachapp.recording.tick_encoding import pack_tick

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
]  # all but the DEFAULT_*_S/BYTES/HZ and DemoRecorder: re-exported from their modules

DEFAULT_FLUSH_PERIOD_S = 0.5  # [s] chunk close + flush period of the writer thread
DEFAULT_CHUNK_BYTES = 512 * 1024  # [B] a chunk also closes when it reaches this size
DEFAULT_MARKER_RATE_HZ = 10.0  # [Hz] rate of /teach/markers
_POLL_S = 0.01  # [s] how often an idle writer thread looks at the queue

FailureHandler = Callable[[StorageFailure], None]


class DemoRecorder:
    """Records a demonstration to ``NAME.mcap`` (see the module docstring); a :class:`TickSink`.

    Example::

        path = safe_recording_path(Path("recordings"), "pick shelf 3")
        with DemoRecorder.create(path, description=desc, params=params, task="pick") as rec:
            loop.add_sink(rec)
            ...
        # rec.path is the finished NAME.mcap
    """

    log_tick: Callable[[TickRecord], None]
    """Queue a copy of the tick, or drop it (:class:`RecordQueue`); a tick skipped by
    ``rate_hz`` costs ~nothing. Control thread."""
    log_event: Callable[[EventRecord], None]
    """Queue an event (kept within the event reserve). Control thread."""
    log_waypoint: Callable[[WaypointRecord], None]
    """Queue a waypoint (kept within the event reserve). Control thread."""

    def __init__(
        self,
        part: PartFile,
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
        blocking: bool | None = None,
        on_failure: FailureHandler | None = None,
    ) -> None:
        self._part = part
        self._flush_period_s = flush_period_s
        self._on_failure = on_failure
        self._failure: StorageFailure | None = None
        self._error: BaseException | None = None
        self._result: Path | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self.stats = RecordingStats()
        """What was written so far (writer thread; read for reporting)."""
        self._queue = RecordQueue(
            queue_ticks=queue_ticks, rate_hz=rate_hz, blocking=blocking,
            writer_alive=self._writer_alive,
        )  # fmt: skip
        # The TickSink calls are the queue's own (no call in between on the control thread).
        self.log_tick = self._queue.log_tick
        self.log_event = self._queue.log_event
        self.log_waypoint = self._queue.log_waypoint
        self._sink = McapSink(
            part.stream, name=part.final_path.name, description=description, params=params,
            metadata=metadata, urdf=urdf, chunk_bytes=chunk_bytes,
            marker_rate_hz=marker_rate_hz, stats=self.stats,
        )  # fmt: skip
        part.request_sync()
        self._last_flush = time.monotonic()
        self._last_check = self._last_flush
        self._thread = threading.Thread(
            target=self._run, name=f"recorder:{part.final_path.name}", daemon=True
        )
        self._thread.start()
        atexit.register(self._close_at_exit)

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
        on_failure: FailureHandler | None = None,
    ) -> DemoRecorder:
        """Start recording to ``path`` (``.mcap`` appended if missing), written as ``path.part``.

        ``rate_hz``: record ticks at most this often [Hz] (None: every tick). ``metadata``:
        extra key → value strings stored in the ``teachapp.user`` metadata record.
        ``blocking``: what a full queue does (:mod:`teachapp.recording.record_queue`). False:
        drop and count (a real-time control thread never waits). True: the producer waits for
        room (one that is not real time: a headless simulation, a test). None (default): drop,
        unless the control clock runs more than twice as fast as the wall clock.
        ``on_failure(failure)``: called once, on the writer thread, if the storage fails.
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
        part = PartFile.create(path, fsync=fsync)
        try:
            return cls(
                part,
                description=description,
                params=params,
                metadata=meta,
                urdf=urdf,
                rate_hz=rate_hz,
                queue_ticks=queue_ticks,
                flush_period_s=flush_period_s,
                chunk_bytes=chunk_bytes,
                marker_rate_hz=marker_rate_hz,
                blocking=blocking,
                on_failure=on_failure,
            )
        except OSError as exc:
            part.abandon()
            raise RecordingError(
                f"cannot write the recording {part.part_path}: {exc.strerror or exc}"
            ) from None
        except BaseException:
            part.abandon()
            raise

    # ------------------------------------------------------------------ TickSink (control thread)

    def faster_than_real_time(self, t_ns: int) -> bool:
        """The producer's control clock runs more than twice as fast as the wall clock."""
        return self._queue.faster_than_real_time(t_ns)

    # ------------------------------------------------------------------ state

    @property
    def path(self) -> Path:
        """The finished file after :meth:`close`, else the name it will get."""
        return self._result or self._part.final_path

    @property
    def part_path(self) -> Path:
        return self._part.part_path

    @property
    def closed(self) -> bool:
        """No record is taken any more (closing, closed, or the storage failed)."""
        return self._queue.closed

    @property
    def error(self) -> BaseException | None:
        """The error that stopped the writer thread (disk full, …), or None."""
        return self._error

    @property
    def failure(self) -> StorageFailure | None:
        """What stopped the recording if its storage failed, or None."""
        return self._failure

    @property
    def queue_length(self) -> int:
        return len(self._queue)

    @property
    def dropped_ticks(self) -> int:
        """Ticks dropped because the queue was full (each drop is reported by an event)."""
        return self._queue.dropped_ticks

    @property
    def dropped_events(self) -> int:
        """Events and waypoints dropped beyond the event reserve (reported at close)."""
        return self._queue.dropped_events

    @property
    def ticks_written(self) -> int:
        return self.stats.ticks_written

    @property
    def events_written(self) -> int:
        return self.stats.events_written

    @property
    def waypoints_written(self) -> int:
        return self.stats.waypoints_written

    @property
    def bad_records(self) -> int:
        """Records skipped because they cannot be encoded (each kind of problem is an event)."""
        return self.stats.bad_records

    def summary_metadata(self) -> dict[str, str]:
        """The ``teachapp.summary`` record written at a clean close."""
        return self.stats.summary_metadata(
            dropped_ticks=self.dropped_ticks, dropped_events=self.dropped_events
        )

    # ------------------------------------------------------------------ writer thread

    def _writer_alive(self) -> bool:
        return self._error is None and self._thread.is_alive()

    def _run(self) -> None:
        try:
            while True:
                stopping = self._stop.is_set()
                wrote = self._drain()
                now = time.monotonic()
                if self._sink.dirty and now - self._last_flush >= self._flush_period_s:
                    self._flush()
                elif now - self._last_check >= self._flush_period_s:
                    self._last_check = now
                    self._part.check_still_there()
                if stopping and not len(self._queue):
                    break
                if not wrote:
                    self._stop.wait(_POLL_S)
        except BaseException as exc:
            self._fail(exc)

    def _drain(self) -> int:
        n = 0
        queue, sink = self._queue, self._sink
        while (item := queue.take()) is not None:
            sink.write(item, queue.dropped_ticks)
            n += 1
            if n % 256 == 0 and time.monotonic() - self._last_flush >= self._flush_period_s:
                self._flush()
        return n

    def _flush(self) -> None:
        """Close the open chunk and hand it to the OS (it survives a kill from here on); ask
        for an fsync (a power loss); check that the file is still where it belongs."""
        self._sink.flush()
        self._part.request_sync()
        self._last_flush = self._last_check = time.monotonic()
        self._part.check_still_there()

    def _fail(self, exc: BaseException) -> None:
        """The storage failed: take nothing more, keep the ``.part``, tell ``on_failure``."""
        self._error = exc
        self._queue.closed = True
        kept = self._part.rescue() if isinstance(exc, PartVanished) else True
        self._part.abandon()
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        self._failure = StorageFailure(self._part.part_path, reason or repr(exc), kept)
        if self._on_failure is not None:
            with contextlib.suppress(Exception):
                self._on_failure(self._failure)

    # ------------------------------------------------------------------ closing

    def close(self) -> Path:
        """Write what is queued, finish the file and rename it to ``NAME.mcap``; returns that path.

        Idempotent. If the storage failed (disk full, folder gone, …), the ``.part`` is kept for
        :func:`~teachapp.recording.recover.recover` and :class:`RecordingError` is raised.
        """
        with self._lock:
            if self._result is not None:
                return self._result
            self._queue.closed = True
            self._stop.set()
            self._thread.join()
            atexit.unregister(self._close_at_exit)
            part = self._part
            if self._failure is not None:
                kept = (
                    f"the file was kept: run `teachapp recover {part.part_path}`"
                    if self._failure.kept
                    else "the recording could not be kept"
                )
                raise RecordingError(
                    f"recording to {part.part_path} failed: {self._failure.reason}; {kept}"
                )
            try:
                self._sink.finish(
                    dropped_ticks=self.dropped_ticks, dropped_events=self.dropped_events
                )
                part.finish_writing()
            except OSError as exc:
                part.abandon()
                raise RecordingError(
                    f"cannot finish the recording {part.part_path}: {exc.strerror or exc}; "
                    f"run `teachapp recover {part.part_path}`"
                ) from None
            self._result = part.publish()
            return self._result

    def _close_at_exit(self) -> None:
        with contextlib.suppress(Exception):
            self.close()

    def __enter__(self) -> DemoRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
