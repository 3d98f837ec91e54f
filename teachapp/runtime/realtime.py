"""A thread that ticks a :class:`ControlLoop` at a fixed wall-clock rate, with jitter statistics.

Usage::

    from teachapp.runtime.realtime import AsyncSink, RealtimeRunner

    runner = RealtimeRunner(loop, rate_hz=500.0)
    loop.add_sink(AsyncSink(view))        # a slow consumer (a view) off the control thread
    runner.start()                        # loop.start() is the caller's job (connect first)
    fut = runner.mark_waypoint("pick")    # thread-safe; runs on the control thread
    waypoint = fut.result(timeout=1.0)
    runner.set_params(new_params); runner.halt(); runner.resume(); runner.reset_protective_stop()
    runner.submit(lambda loop: loop.remove_last_waypoint())   # anything else, on the control thread
    print(runner.stats())                 # period median / p99, max lateness, missed deadlines
    runner.stop()                         # joins the thread; then loop.close()

Pacing is sleep-until-deadline on absolute deadlines t0 + k·T (no drift). A tick that starts
more than one period late counts as a missed deadline; the runner then re-synchronises to the
next deadline instead of running a burst of catch-up ticks (a simulated robot then lags wall
time by the skipped periods; the count says how many).

Operator input needs no entry point: :class:`teachapp.robot.operator.SpringHand` is thread-safe,
so a UI thread calls ``hand.set_target(...)`` / ``hand.release()`` directly while the runner
ticks (the simulator reads the hand once per period).

The GIL: another Python thread (a recorder's writer, the web server) holds the interpreter for up
to ``sys.getswitchinterval()`` (5 ms by default) before the control thread gets it back, which
is longer than a 2 ms period. :meth:`RealtimeRunner.start` therefore lowers the process's switch
interval to ``gil_switch_interval_s`` (0.5 ms; ``None`` leaves it alone).

Thread-safety: every entry point except :meth:`stats`, :attr:`latest_tick` and
:attr:`error` is queued and executed on the control thread between two ticks, so the
:class:`ControlLoop` is only ever touched by one thread. Sinks run on the control thread; a slow
sink should be wrapped in :class:`AsyncSink` (bounded queue, drops when full, never blocks).
"""

from __future__ import annotations

import queue
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from teachapp.control.params import ControllerParams
from teachapp.errors import RobotError
from teachapp.recording.records import EventRecord, TickRecord, TickSink, WaypointRecord
from teachapp.runtime.loop import ControlLoop

T = TypeVar("T")

LATE_BOUND_S = 0.005  # [s] a tick this late counts in JitterStats.late_over_5ms


@dataclass(frozen=True)
class JitterStats:
    """Timing of the runner's ticks over its statistics window."""

    ticks: int
    """Ticks run since start."""
    rate_hz: float
    """Target rate [Hz]."""
    period_median_s: float
    """Median interval between tick starts [s]."""
    period_p99_s: float
    """99th percentile of that interval [s]."""
    lateness_median_s: float
    """Median delay of a tick's start (its control step, after the requests queued before it)
    after its deadline [s]."""
    lateness_p99_s: float
    lateness_max_s: float
    """Largest delay of a tick's start after its deadline [s]."""
    missed_deadlines: int
    """Ticks that started more than one period late (then re-synchronised)."""
    late_over_5ms: int
    """Ticks of the window that started more than 5 ms late (the browser app's jitter bound)."""
    tick_median_s: float
    """Median duration of one tick (read, step, command, sinks) [s]."""
    tick_p99_s: float

    def summary(self) -> str:
        """One readable line."""
        return (
            f"{self.ticks} ticks at {self.rate_hz:g} Hz: period median "
            f"{self.period_median_s * 1e3:.3f} ms, p99 {self.period_p99_s * 1e3:.3f} ms; "
            f"lateness p99 {self.lateness_p99_s * 1e6:.0f} µs, max "
            f"{self.lateness_max_s * 1e6:.0f} µs; missed {self.missed_deadlines}, "
            f"{self.late_over_5ms} over 5 ms late; tick median "
            f"{self.tick_median_s * 1e6:.0f} µs, p99 {self.tick_p99_s * 1e6:.0f} µs"
        )


class RealtimeRunner:
    """Ticks ``loop`` on a daemon thread at ``rate_hz`` (module docstring)."""

    def __init__(
        self,
        loop: ControlLoop,
        rate_hz: float = 500.0,
        *,
        window: int = 30_000,
        gil_switch_interval_s: float | None = 0.0005,
    ) -> None:
        if not 1.0 <= rate_hz <= 5_000.0:
            raise RobotError(f"rate_hz must be in [1, 5000] Hz, got {rate_hz}")
        self.loop = loop
        self.rate_hz = float(rate_hz)
        self._switch_interval_s = gil_switch_interval_s
        self._period_ns = round(1e9 / rate_hz)
        self._requests: queue.SimpleQueue[tuple[Callable[[ControlLoop], Any], Future[Any]]] = (
            queue.SimpleQueue()
        )
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._window = int(window)
        self._periods = np.zeros(self._window)
        self._lateness = np.zeros(self._window)
        self._durations = np.zeros(self._window)
        self._ticks = 0
        self._missed = 0
        self._lateness_max_ns = 0
        self._stats_lock = threading.Lock()
        self.latest_tick: TickRecord | None = None
        """The most recent TickRecord (read from any thread)."""
        self.error: BaseException | None = None
        """The exception that ended the control thread, if any."""

    # --- life cycle ---------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def thread(self) -> threading.Thread | None:
        """The control thread while running (e.g. to raise its scheduling priority)."""
        return self._thread

    def reset_stats(self) -> None:
        """Restart the jitter statistics (so that start-up is not measured)."""
        with self._stats_lock:
            self._ticks = 0
            self._missed = 0
            self._lateness_max_ns = 0
            self._periods[:] = 0.0
            self._lateness[:] = 0.0
            self._durations[:] = 0.0

    def start(self) -> None:
        """Start ticking (the loop's backend must be connected)."""
        if self.running:
            return
        self._stop.clear()
        self.error = None
        if (
            self._switch_interval_s is not None
            and sys.getswitchinterval() > self._switch_interval_s
        ):
            sys.setswitchinterval(self._switch_interval_s)
        self._thread = threading.Thread(target=self._run, name="teachapp-control", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop ticking and join the thread; the robot is told to stop."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
        self._drain_requests(cancel=True)
        try:
            self.loop.backend.stop()
        except Exception:  # the backend may already be disconnected
            pass

    # --- thread-safe entry points -------------------------------------------------------------
    def submit(self, fn: Callable[[ControlLoop], T]) -> Future[T]:
        """Run ``fn(loop)`` on the control thread before the next tick; its result in a Future.

        When the runner is not running, ``fn`` runs at once on the caller's thread.
        """
        fut: Future[T] = Future()
        if not self.running:
            try:
                fut.set_result(fn(self.loop))
            except Exception as exc:
                fut.set_exception(exc)
            return fut
        self._requests.put((fn, fut))
        return fut

    def mark_waypoint(self, label: str = "") -> Future[WaypointRecord]:
        return self.submit(lambda loop: loop.mark_waypoint(label))

    def remove_last_waypoint(self) -> Future[int | None]:
        return self.submit(lambda loop: loop.remove_last_waypoint())

    def halt(self) -> Future[None]:
        return self.submit(lambda loop: loop.halt())

    def resume(self) -> Future[None]:
        return self.submit(lambda loop: loop.resume())

    def set_params(self, params: ControllerParams) -> Future[None]:
        return self.submit(lambda loop: loop.set_params(params))

    def reset_protective_stop(self) -> Future[None]:
        return self.submit(lambda loop: loop.reset_protective_stop())

    # --- statistics ---------------------------------------------------------------------------
    def stats(self) -> JitterStats:
        """Jitter statistics over the last ``window`` ticks."""
        with self._stats_lock:
            n = min(self._ticks, self._window)
            periods = self._periods[:n].copy()
            lateness = self._lateness[:n].copy()
            durations = self._durations[:n].copy()
            ticks, missed, late_max = self._ticks, self._missed, self._lateness_max_ns
        # The first tick has no previous start: its period slot is 0; drop it.
        valid = periods[periods > 0.0]

        def pct(a: np.ndarray, q: float) -> float:
            return float(np.percentile(a, q)) if a.size else 0.0

        return JitterStats(
            ticks=ticks,
            rate_hz=self.rate_hz,
            period_median_s=pct(valid, 50),
            period_p99_s=pct(valid, 99),
            lateness_median_s=pct(lateness, 50),
            lateness_p99_s=pct(lateness, 99),
            lateness_max_s=late_max * 1e-9,
            missed_deadlines=missed,
            late_over_5ms=int(np.count_nonzero(lateness > LATE_BOUND_S)),
            tick_median_s=pct(durations, 50),
            tick_p99_s=pct(durations, 99),
        )

    # --- the control thread -------------------------------------------------------------------
    def _drain_requests(self, cancel: bool = False) -> None:
        while True:
            try:
                fn, fut = self._requests.get_nowait()
            except queue.Empty:
                return
            if cancel:
                fut.cancel()
                continue
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                fut.set_result(fn(self.loop))
            except Exception as exc:
                fut.set_exception(exc)

    def _run(self) -> None:
        period = self._period_ns
        clock = time.perf_counter_ns
        t0 = clock()
        k = 0
        prev_start = 0
        try:
            while not self._stop.is_set():
                deadline = t0 + k * period
                now = clock()
                if now < deadline:
                    time.sleep((deadline - now) * 1e-9)
                self._drain_requests()  # between ticks: a slow request makes this tick late
                start = clock()
                self.latest_tick = self.loop.tick()
                end = clock()
                late = start - deadline
                with self._stats_lock:
                    i = self._ticks % self._window
                    self._periods[i] = (start - prev_start) * 1e-9 if prev_start else 0.0
                    self._lateness[i] = late * 1e-9
                    self._durations[i] = (end - start) * 1e-9
                    self._ticks += 1
                    if late > self._lateness_max_ns:
                        self._lateness_max_ns = late
                    if late > period:
                        self._missed += 1
                prev_start = start
                k += 1
                if late > period:  # re-synchronise: the next deadline after now, no burst
                    k = (end - t0) // period + 1
        except BaseException as exc:  # end the thread, keep the robot still, report
            self.error = exc
            try:
                self.loop.backend.stop()
            except Exception:
                pass


class AsyncSink:
    """A :class:`TickSink` that hands records to ``sink`` on its own thread, never blocking.

    Bounded queue; when it is full the record is dropped and counted in :attr:`dropped`
    (a view wants the latest state, not every tick). Call :meth:`close` to stop the thread.
    """

    def __init__(self, sink: TickSink, maxsize: int = 1000) -> None:
        self.sink = sink
        self.dropped = 0
        self._queue: queue.Queue[tuple[str, Any] | None] = queue.Queue(maxsize=maxsize)
        self._thread = threading.Thread(target=self._run, name="teachapp-sink", daemon=True)
        self._thread.start()

    def _put(self, item: tuple[str, Any]) -> None:
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    def log_tick(self, tick: TickRecord) -> None:
        self._put(("tick", tick))

    def log_event(self, event: EventRecord) -> None:
        self._put(("event", event))

    def log_waypoint(self, waypoint: WaypointRecord) -> None:
        self._put(("waypoint", waypoint))

    def close(self, timeout_s: float = 2.0) -> None:
        """Deliver what is queued, then stop the thread."""
        try:
            self._queue.put(None, timeout=timeout_s)
        except queue.Full:
            return
        self._thread.join(timeout_s)

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            kind, record = item
            try:
                if kind == "tick":
                    self.sink.log_tick(record)
                elif kind == "event":
                    self.sink.log_event(record)
                else:
                    self.sink.log_waypoint(record)
            except Exception:  # a broken consumer must not kill the sink thread
                self.dropped += 1
