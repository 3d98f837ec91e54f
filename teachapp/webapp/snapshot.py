"""The view's window on the control loop: the latest tick and a short history for the plot.

``ViewSink`` is a :class:`teachapp.recording.records.TickSink` that runs on the control thread,
so it only swaps a reference and, every ``decimation``-th tick, writes a few floats into
preallocated ring buffers (no locks, no allocation per tick). The view thread reads
:attr:`ViewSink.latest` and :meth:`ViewSink.history` whenever it draws; it never blocks control.
Waypoints and events go to bounded deques that the view drains.
"""

from __future__ import annotations

import collections
import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from teachapp.recording.records import EventRecord, TickRecord, WaypointRecord

Array = NDArray[np.float64]

MODE_CODE: dict[str, float] = {"push": -1.0, "ur": 0.0, "pull": 1.0}
"""Mode as a number for the plot: push −1, UR 0, pull +1."""


@dataclass(slots=True)
class History:
    """The last seconds of the plotted signals, oldest first."""

    t_s: Array
    """Control clock [s]."""
    f_ext_n: Array
    """|f_ext| [N]."""
    mode: Array
    """Mode code (push −1, UR 0, pull +1) [-]."""
    elbow: Array
    """|sin q3| [-]."""
    wrist: Array
    """|sin q5| [-]."""
    shoulder_m: Array
    """|S| [m]."""


class ViewSink:
    """Latest tick plus a ring buffer of ``window_s`` seconds sampled every ``decimation`` ticks.

    Also counts the ticks it receives (``n_ticks``) and stamps each waypoint with
    ``time.time()`` when it arrives, the wall clock a browser on the same machine also reads
    (``waypoint_times``: for the key → waypoint latency benchmark).
    """

    def __init__(self, *, rate_hz: float = 500.0, window_s: float = 10.0, decimation: int = 10):
        if rate_hz <= 0 or window_s <= 0 or decimation < 1:
            raise ValueError("rate_hz and window_s must be positive, decimation ≥ 1")
        self.latest: TickRecord | None = None
        self.n_ticks = 0
        self.decimation = decimation
        n = max(2, math.ceil(window_s * rate_hz / decimation))
        self._buf = np.full((6, n), np.nan)
        self._n = n
        self._count = 0
        self.waypoints: collections.deque[WaypointRecord] = collections.deque(maxlen=1000)
        self.events: collections.deque[EventRecord] = collections.deque(maxlen=1000)
        self.waypoint_times: collections.deque[float] = collections.deque(maxlen=1000)

    # --- TickSink (control thread) -------------------------------------------------------
    def log_tick(self, tick: TickRecord) -> None:
        self.latest = tick
        self.n_ticks += 1
        if self.n_ticks % self.decimation:
            return
        i = self._count % self._n
        f = tick.wrench_ext_base
        b = self._buf
        b[0, i] = tick.t_ns * 1e-9
        b[1, i] = math.sqrt(float(f[0]) ** 2 + float(f[1]) ** 2 + float(f[2]) ** 2)
        b[2, i] = MODE_CODE.get(tick.mode, math.nan)
        b[3, i] = tick.elbow
        b[4, i] = tick.wrist
        b[5, i] = abs(tick.shoulder_m)
        self._count += 1

    def log_event(self, event: EventRecord) -> None:
        self.events.append(event)

    def log_waypoint(self, waypoint: WaypointRecord) -> None:
        self.waypoint_times.append(time.time())
        self.waypoints.append(waypoint)

    # --- view thread ----------------------------------------------------------------------
    def history(self) -> History:
        """A copy of the ring buffer, oldest first (fewer rows while it fills)."""
        count = self._count
        if count <= self._n:
            data = self._buf[:, :count].copy()
        else:
            start = count % self._n
            data = np.concatenate((self._buf[:, start:], self._buf[:, :start]), axis=1)
        return History(*(np.ascontiguousarray(row) for row in data))
