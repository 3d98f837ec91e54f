"""The control thread's side of a recording: decimate, copy, queue — and what a full queue does.

Everything here runs on the control thread except :meth:`RecordQueue.take` (the writer thread).
No lock, no I/O, no encoding: a tick costs one copy (:func:`pack_tick`, one
``np.concatenate``) and one ``deque.append``.

The policy when the writer falls behind (the disk is slow, the machine is busy, the writer is
stalled) is chosen per recording:

- **drop** (``blocking=False``; what ``teachapp serve`` uses): the control thread never waits
  for the writer. A full queue (``queue_ticks`` ticks) drops the tick and counts it
  (:attr:`RecordQueue.dropped_ticks`); the writer thread records a ``queue_full`` WARN event
  with the number lost when it catches up, and the summary metadata says how many. Events and
  waypoints have :data:`EVENT_RESERVE` entries beyond the ticks; past that they are dropped,
  counted, and reported by an ``ERROR`` event at close.
- **pace** (``blocking=True``): the producer waits for room. Only for a producer that is not
  real time (a headless simulation, ``replay --execute``, a soak, a test): nothing is lost.
- **auto** (``blocking=None``, the default): drop, unless the control clock has run more than
  twice as fast as the wall clock since the first tick (then nobody waits in real time: a
  headless simulation) — then pace. A real-time loop runs at 1× and so never waits.

A producer waiting in **pace** mode stops waiting when the writer thread ends (a failed disk):
it drops from then on.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from teachapp.recording.records import EventRecord, TickRecord, WaypointRecord
from teachapp.recording.tick_encoding import TICK_ARRAYS, pack_tick

DEFAULT_QUEUE_TICKS = 5000  # ticks the queue holds (10 s at 500 Hz) before it drops
EVENT_RESERVE = 1000  # further events/waypoints accepted when the tick capacity is full
_PACE_POLL_S = 0.001  # [s] how often a paced producer looks for room

KIND_TICK = 0
"""A tick as :func:`pack_tick` copied it: (vector, scalars)."""
KIND_EVENT = 1
KIND_WAYPOINT = 2
KIND_BAD_TICK = 3
"""A tick that could not be copied: (t_ns, what is wrong with it)."""

QueueItem = tuple[int, Any]


def _shape_problem(tick: TickRecord) -> str:
    """Why :func:`pack_tick` refused ``tick`` (the rare bad tick, not the hot path)."""
    for name, n in TICK_ARRAYS:
        try:
            shape = np.shape(getattr(tick, name))
        except Exception as exc:  # anything at all: the writer reports it as a bad record
            return f"{name} cannot be read: {exc}"
        if shape != (n,):
            return f"{name} has shape {shape}, expected ({n},)"
    return "its arrays cannot be copied into one vector"


class RecordQueue:
    """The bounded queue from the control thread to the writer thread (module docstring).

    ``writer_alive()`` tells a paced producer whether waiting can still help.
    """

    def __init__(
        self,
        *,
        queue_ticks: int,
        rate_hz: float | None,
        blocking: bool | None,
        writer_alive: Callable[[], bool],
    ) -> None:
        self._queue: deque[QueueItem] = deque()
        self._tick_capacity = queue_ticks
        self._event_capacity = queue_ticks + EVENT_RESERVE
        self._blocking = blocking
        self._writer_alive = writer_alive
        self._period_ns = None if rate_hz is None else round(1e9 / rate_hz)
        self._next_keep_ns: int | None = None
        self._clock0: tuple[int, float] | None = None
        """(first control time [ns], wall time [s]) of log_tick: is the producer real time?"""
        self.closed = False
        """No record is accepted any more (the recording is closing or has failed)."""
        self.dropped_ticks = 0
        """Ticks dropped because the queue was full (each drop is reported by an event)."""
        self.dropped_events = 0
        """Events and waypoints dropped beyond the event reserve (reported at close)."""

    # --- control thread -----------------------------------------------------------------------
    def log_tick(self, tick: TickRecord) -> None:
        """Queue a copy of ``tick``; skipped ticks (``rate_hz``) cost ~nothing."""
        if self.closed:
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
        queue = self._queue
        if len(queue) >= self._tick_capacity and not self._wait_for_room(
            self._tick_capacity, tick.t_ns
        ):
            self.dropped_ticks += 1
            return
        packed = pack_tick(tick)
        if packed is None:
            queue.append((KIND_BAD_TICK, (tick.t_ns, _shape_problem(tick))))
        else:
            queue.append((KIND_TICK, packed))

    def log_event(self, event: EventRecord) -> None:
        """Queue an event (kept within the event reserve)."""
        self._put_event(KIND_EVENT, event, event.t_ns)

    def log_waypoint(self, waypoint: WaypointRecord) -> None:
        """Queue a waypoint (kept within the event reserve)."""
        self._put_event(KIND_WAYPOINT, waypoint, waypoint.t_ns)

    def _put_event(self, kind: int, record: object, t_ns: int) -> None:
        if self.closed:
            return
        if len(self._queue) >= self._event_capacity and not self._wait_for_room(
            self._event_capacity, t_ns
        ):
            self.dropped_events += 1
            return
        self._queue.append((kind, record))

    def faster_than_real_time(self, t_ns: int) -> bool:
        """Since the first tick, the control clock has run more than twice as fast as the wall
        clock (a headless simulation; a real-time loop runs at 1×, catching up included)."""
        clock0 = self._clock0
        if clock0 is None:
            return False
        wall_s = time.monotonic() - clock0[1]
        return (int(t_ns) - clock0[0]) * 1e-9 > 2.0 * wall_s

    def _wait_for_room(self, capacity: int, t_ns: int) -> bool:
        """Pace the producer if the policy says so (module docstring); False: drop."""
        blocking = self._blocking
        if blocking is None:
            blocking = self.faster_than_real_time(t_ns)
        if not blocking:
            return False
        while len(self._queue) >= capacity:
            if self.closed or not self._writer_alive():
                return False
            time.sleep(_PACE_POLL_S)
        return True

    # --- writer thread ------------------------------------------------------------------------
    def take(self) -> QueueItem | None:
        """The oldest queued record, or None if the queue is empty."""
        try:
            return self._queue.popleft()
        except IndexError:
            return None

    def __len__(self) -> int:
        return len(self._queue)
