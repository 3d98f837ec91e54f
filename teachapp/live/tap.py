"""The live tap: the session's ticks, events and waypoints as recording-identical samples,
handed to every live transport (Foxglove, ROS 2 over Zenoh, …).

Data flow (all in the ``teachapp serve`` process, never in the control process)::

    receiver thread (ControlProcess)      │ tap thread (LiveTap._run)            │ transports
    ─────────────────────────────────     │ ─────────────────────────            │ ──────────
    on_tick / on_event / on_waypoint      │                                      │
      └▶ LiveTap.log_* : deque.append ────┼─▶ LiveEncoder: the recording's own   │
         (bounded; full → drop, count)    │   encoders, once per record ─────────┼─▶ publish(sample)
                                          │   latched samples kept ──────────────┼─▶ (at advertise)

A transport's ``publish`` must not block: a congested transport drops (its own policy), so one
slow sink delays neither the other sinks nor, through the bounded queue, the receiver thread.

The contract (stable: other sinks build on it):

- :class:`LiveChannel`: one topic as the recording declares it (name, ROS 2 type, the
  ``ros2msg`` schema text exactly as the MCAP schema record holds it, latched or not).
- :class:`LiveSample`: one message on a channel: its time [ns] and its CDR bytes (encapsulation
  header + message), byte for byte what a recording holds for the same record.
- :class:`LiveTransport`: ``advertise(channels)``, ``publish(sample)``, ``close()``.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import struct
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from teachapp.recording.msgdefs import full_definition
from teachapp.recording.records import EventRecord, TickRecord, WaypointRecord
from teachapp.recording.topics import TOPICS

_log = logging.getLogger(__name__)

DEFAULT_QUEUE_RECORDS = 256
"""Records the tap holds for its thread (≈ 5 s of forwarded ticks at 50 Hz) before it drops."""
_POLL_S = 0.05  # [s] how long an idle tap thread sleeps between looks at the queue


@dataclass(frozen=True, slots=True)
class LiveChannel:
    """One live topic, declared as the recording declares it."""

    topic: str
    """ROS 2 topic name with its leading slash, e.g. ``"/joint_states"``."""
    schema_name: str
    """ROS 2 type, e.g. ``"sensor_msgs/msg/JointState"``."""
    schema_text: str
    """The ``ros2msg`` definition (the type's text, then each nested type after a line of
    ``=``), exactly as the MCAP schema record of a recording holds it."""
    latched: bool = False
    """Transient local: a late subscriber gets the last sample (``/robot_description``,
    ``/tf_static``)."""

    @property
    def package(self) -> str:
        """``"sensor_msgs"`` of ``"sensor_msgs/msg/JointState"``."""
        return self.schema_name.split("/", 1)[0]

    @property
    def type_short(self) -> str:
        """``"JointState"`` of ``"sensor_msgs/msg/JointState"``."""
        return self.schema_name.rsplit("/", 1)[-1]


@dataclass(frozen=True, slots=True)
class LiveSample:
    """One message on a live channel."""

    channel: LiveChannel
    t_ns: int
    """Message time (the control clock, as the recording's log time) [ns]."""
    cdr: bytes
    """CDR encapsulation header + message: what the MCAP file holds for the same message."""


class LiveTransport(Protocol):
    """A live sink of samples (a Foxglove server, a Zenoh session, a test probe).

    Called on the tap's thread; :meth:`publish` must return quickly (a congested transport
    drops the sample rather than waiting).
    """

    def advertise(self, channels: Sequence[LiveChannel]) -> None:
        """Declare the channels (once, before any sample)."""
        ...

    def publish(self, sample: LiveSample) -> None:
        """Send one sample, or drop it; never blocks the caller."""
        ...

    def close(self) -> None:
        """Withdraw everything advertised and release the transport; idempotent."""
        ...


LIVE_CHANNELS: tuple[LiveChannel, ...] = tuple(
    LiveChannel(t.name, t.type_name, full_definition(t.type_name), t.latched) for t in TOPICS
)
"""Every topic of a recording (:data:`teachapp.recording.topics.TOPICS`), in its order."""
CHANNEL_BY_TOPIC: dict[str, LiveChannel] = {c.topic: c for c in LIVE_CHANNELS}


class SampleEncoder(Protocol):
    """Records → samples (:class:`teachapp.live.encoder.LiveEncoder`); called on one thread."""

    def tick(self, tick: TickRecord) -> list[LiveSample]: ...

    def event(self, event: EventRecord) -> list[LiveSample]: ...

    def waypoint(self, waypoint: WaypointRecord) -> list[LiveSample]: ...


_TICK, _EVENT, _WAYPOINT = 0, 1, 2


class LiveTap:
    """Queues the session's records, encodes each once on its own thread, fans the samples out.

    ``log_tick``/``log_event``/``log_waypoint`` are a :class:`~teachapp.recording.records.TickSink`
    for the session's receiver thread: an ``append`` to a bounded deque (full: the oldest record
    is dropped and counted in :attr:`dropped`). Transports added with :meth:`add_transport` are
    advertised :data:`LIVE_CHANNELS` and given the latched samples seen so far, then every new
    sample. :meth:`close` stops the thread and closes the transports.
    """

    def __init__(
        self,
        encoder: SampleEncoder,
        *,
        queue_records: int = DEFAULT_QUEUE_RECORDS,
        channels: Sequence[LiveChannel] = LIVE_CHANNELS,
    ) -> None:
        if queue_records < 1:
            raise ValueError("queue_records must be at least 1")
        self._encoder = encoder
        self.channels = tuple(channels)
        self._queue: collections.deque[tuple[int, object, float]] = collections.deque(
            maxlen=queue_records
        )
        """(kind, record, perf_counter() when queued) of the records not yet encoded."""
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._lock = threading.Lock()  # transports and latched samples
        self._transports: list[LiveTransport] = []
        self._latched: dict[str, LiveSample] = {}
        self.dropped = 0
        """Records dropped because the queue was full (the tap thread fell behind)."""
        self.published = 0
        """Samples handed to the transports (counted once per sample, not per transport)."""
        self.bad_records = 0
        """Records the encoder refused (a time outside the ROS range, a bad shape)."""
        self.lag_s: collections.deque[float] = collections.deque(maxlen=4096)
        """For the last records: queued → encoded and handed to every transport [s]."""
        self._thread: threading.Thread | None = None
        self._closed = False

    # --- TickSink (the session's receiver thread) -----------------------------------------
    def _put(self, kind: int, record: object) -> None:
        if self._closed:
            return
        if len(self._queue) == self._queue.maxlen:
            self.dropped += 1
        self._queue.append((kind, record, time.perf_counter()))
        self._wake.set()

    def log_tick(self, tick: TickRecord) -> None:
        self._put(_TICK, tick)

    def log_event(self, event: EventRecord) -> None:
        self._put(_EVENT, event)

    def log_waypoint(self, waypoint: WaypointRecord) -> None:
        self._put(_WAYPOINT, waypoint)

    # --- transports ------------------------------------------------------------------------
    def add_transport(self, transport: LiveTransport) -> None:
        """Advertise the channels on ``transport``, give it the latched samples so far, and
        every sample from now on (any thread)."""
        with self._lock:
            transport.advertise(self.channels)
            for sample in self._latched.values():
                transport.publish(sample)
            self._transports.append(transport)

    @property
    def transports(self) -> tuple[LiveTransport, ...]:
        with self._lock:
            return tuple(self._transports)

    # --- the tap thread --------------------------------------------------------------------
    def start(self) -> None:
        """Start the tap thread (idempotent)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="teachapp-live-tap", daemon=True)
            self._thread.start()

    def drain(self) -> int:
        """Encode and publish everything queued (on the caller's thread); the records done.
        The tap thread calls it; a test without the thread may too."""
        n = 0
        queue = self._queue
        while queue:
            try:
                kind, record, t_queued = queue.popleft()
            except IndexError:
                break
            n += 1
            self._handle(kind, record)
            self.lag_s.append(time.perf_counter() - t_queued)
        return n

    def _handle(self, kind: int, record: object) -> None:
        enc = self._encoder
        try:
            if kind == _TICK:
                samples = enc.tick(record)  # type: ignore[arg-type]
            elif kind == _EVENT:
                samples = enc.event(record)  # type: ignore[arg-type]
            else:
                samples = enc.waypoint(record)  # type: ignore[arg-type]
        except (ValueError, TypeError, AttributeError, OverflowError, struct.error) as exc:
            self.bad_records += 1
            _log.debug("live tap: record skipped: %s", exc)
            return
        with self._lock:
            for sample in samples:
                if sample.channel.latched:
                    self._latched[sample.channel.topic] = sample
                for transport in self._transports:
                    try:
                        transport.publish(sample)
                    except Exception as exc:  # one broken sink must not stop the others
                        _log.warning("live transport %r failed: %s", transport, exc)
                self.published += 1

    def _run(self) -> None:
        while not self._stop.is_set():
            self._wake.wait(_POLL_S)
            self._wake.clear()
            self.drain()
        self.drain()

    def close(self) -> None:
        """Publish what is queued, stop the thread, close every transport; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        with self._lock:
            transports, self._transports = self._transports, []
        for transport in transports:
            with contextlib.suppress(Exception):
                transport.close()
