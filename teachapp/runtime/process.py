"""The control loop in a process of its own: ticks that no web server, browser or plot can delay.

Data flow::

    web server process                                control process (real-time when allowed)
    ───────────────────────────────                    ─────────────────────────────────────────
    ControlProcess.call(MarkWaypoint(…)) ──────pipe──▶ command thread ─▶ runner.submit(...) ─┐
    ControlProcess.send_hand(pose) / release ──pipe──▶ command thread ─▶ SpringHand (the sim) │
    heartbeat thread, every 0.1 s ─────────────pipe──▶ command thread (watchdog)              │
                                                                                              ▼
                                          RealtimeRunner 500 Hz ─▶ ControlLoop.tick ─▶ backend
                                                                     │ sinks
                                                  DemoRecorder ◀─────┤ (its own writer thread)
    receiver thread ◀──────────pipe──── feeder thread ◀── _Forwarder ┘ (every N-th tick,
        └─▶ on_tick / on_event / on_waypoint (the view)                   every event and waypoint)

Why a process: a Python process has one interpreter lock. In one process with the web server, the
control thread waits for the lock whenever another thread holds it; when that thread is itself
descheduled (a browser rendering in software takes most of a 2-core machine), the control thread
waits for the scheduler, not for the 0.5 ms switch interval, and misses its period although it has
real-time priority (priority inversion). Here every thread of the control process is real-time
(:mod:`teachapp.runtime.priority`), so whoever holds its lock is never preempted by the rest of the
machine, and the web server's threads hold a different lock.

Nothing is lost when something breaks:

- The server process ends (crash, kill): the pipe reaches end of file; the control process finishes
  the recording (a complete ``.mcap``), stops the robot and exits.
- The server process hangs: no heartbeat for :data:`WATCHDOG_S`; the control process lets go of the
  hand and halts the robot (an ``operator_lost`` event) and keeps recording.
- The control process ends: pending calls fail with :class:`RobotError`;
  :attr:`ControlProcess.error` says why; a recording it was writing is left as ``.part`` for
  ``teachapp recover``.

The control process's side is :mod:`teachapp.runtime.control_host`; what the two say to each
other (the spec, the tick status, one typed class per command) is
:mod:`teachapp.runtime.control_protocol`, which both import; the host never imports this
module (no cycle). The backend is built *in*
the control process by ``ControlSpec.backend_factory(desc)`` (default:
the simulated CHIMERA), which is where a real robot's connection (RTDE, the MiR's API) belongs.
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing
import signal
import threading
from collections.abc import Callable
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from teachapp.errors import RobotError
from teachapp.recording.records import EventRecord, TickRecord, WaypointRecord
from teachapp.runtime.control_protocol import (
    CALL_TIMEOUT_S,
    CLOSE_TIMEOUT_S,
    FORWARD_QUEUE,
    HEARTBEAT_S,
    START_TIMEOUT_S,
    WATCHDOG_S,
    BackendFactory,
    Command,
    ControlSpec,
    ReadyReport,
    Shutdown,
    TickStatus,
    check_command,
)

__all__ = [  # re-exported: they were defined here before control_protocol
    "CALL_TIMEOUT_S",
    "CLOSE_TIMEOUT_S",
    "FORWARD_QUEUE",
    "HEARTBEAT_S",
    "START_TIMEOUT_S",
    "WATCHDOG_S",
    "BackendFactory",
    "ControlProcess",
    "ControlSpec",
    "TickStatus",
]
R = TypeVar("R")
EXIT_WAIT_S = 1.0  # [s] how long a process whose pipe closed is given to be reaped


class ControlProcess:
    """Starts the control process and talks to it (module docstring).

    ``on_tick(tick, status)``, ``on_event(event)`` and ``on_waypoint(waypoint)`` run on the
    receiver thread: keep them short (the view's sink swaps references).
    """

    def __init__(
        self,
        spec: ControlSpec,
        *,
        on_tick: Callable[[TickRecord, TickStatus], None] | None = None,
        on_event: Callable[[EventRecord], None] | None = None,
        on_waypoint: Callable[[WaypointRecord], None] | None = None,
    ) -> None:
        if spec.forward_every < 1:
            raise RobotError("forward_every must be ≥ 1")
        self.spec = spec
        self._on_tick = on_tick
        self._on_event = on_event
        self._on_waypoint = on_waypoint
        self._conn: Connection | None = None
        self._proc: Any = None
        self._send_lock = threading.Lock()
        self._pending: dict[int, Future[Any]] = {}
        self._pending_lock = threading.Lock()
        self._ids = itertools.count(1)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.info: ReadyReport | None = None
        """What the control process reported when ready (None before)."""
        self.error: str | None = None
        """Why the control process ended or failed, if it did."""
        self.status: TickStatus | None = None
        """The status that came with the latest forwarded tick."""

    @property
    def pid(self) -> int | None:
        """The control process's id while it runs."""
        return None if self._proc is None else self._proc.pid

    @property
    def alive(self) -> bool:
        return self._proc is not None and self._proc.is_alive() and self.error is None

    # --- life cycle ---------------------------------------------------------------------------
    def start(self, timeout_s: float = START_TIMEOUT_S) -> ReadyReport:
        """Start the process; returns its ready report. Raises :class:`RobotError` if it fails
        (its own message: e.g. the backend could not connect)."""
        if self._proc is not None:
            if self.info is None:
                raise RobotError("the control process is still starting")
            return self.info
        from teachapp.runtime.control_host import control_process_main

        ctx = _context()
        parent, child = ctx.Pipe(duplex=True)
        proc = ctx.Process(
            target=control_process_main, args=(self.spec, child), name="teachapp-control"
        )
        proc.daemon = True  # the interpreter's exit SIGTERMs it: it finishes its file first
        proc.start()
        child.close()
        self._conn, self._proc = parent, proc
        try:
            if not parent.poll(timeout_s):
                raise RobotError(f"the control process did not start within {timeout_s:g} s")
            kind, payload = parent.recv()
        except (EOFError, OSError) as exc:
            self._reap()
            raise RobotError(f"the control process ended while starting ({exc})") from None
        except RobotError:
            self._reap()
            raise
        if kind != "ready" or not isinstance(payload, ReadyReport):
            self._reap()
            raise RobotError(str(payload))
        self.info = payload
        for name, target in (("receiver", self._receive), ("heartbeat", self._beat)):
            t = threading.Thread(target=target, name=f"teachapp-control-{name}", daemon=True)
            t.start()
            self._threads.append(t)
        return self.info

    def close(self, timeout_s: float = CLOSE_TIMEOUT_S) -> Path | None:
        """Orderly shutdown: the recording is finished, the robot stopped, the process joined.
        Returns the finished recording's path (None if none was running); idempotent."""
        if self._proc is None:
            return None
        path: Path | None = None
        try:
            if self.alive:
                path = self.call(Shutdown(), timeout_s=timeout_s)
        except RobotError:
            pass
        finally:
            self._stop.set()
            self._reap(timeout_s)
        return path

    def _reap(self, timeout_s: float = CLOSE_TIMEOUT_S) -> None:
        proc, self._proc = self._proc, None
        if self._conn is not None:
            with contextlib.suppress(OSError):
                self._conn.close()
        if proc is not None:
            proc.join(timeout_s)
            if proc.is_alive():  # stuck: SIGTERM lets it finish its file, then SIGKILL
                proc.terminate()
                proc.join(2.0)
                if proc.is_alive():
                    proc.kill()
                    proc.join(2.0)
        for t in self._threads:
            if t is not threading.current_thread():
                t.join(1.0)
        self._threads.clear()
        self._fail_pending("the control process was closed")

    # --- messages -----------------------------------------------------------------------------
    def _send(self, msg: tuple[Any, ...]) -> None:
        conn = self._conn
        if conn is None or self.error is not None:
            raise RobotError(self.error or "the control process is not running")
        try:
            with self._send_lock:
                conn.send(msg)
        except (OSError, ValueError) as exc:
            raise RobotError(f"the control process does not answer ({exc})") from None

    def send_hand(self, position_world_m: np.ndarray, quat_world_xyzw: np.ndarray | None) -> None:
        """The operator's hand target (Σ_W [m], quaternion x, y, z, w); fire and forget."""
        self._send(("hand", position_world_m, quat_world_xyzw))

    def send_release(self) -> None:
        """Let go of the hand; fire and forget."""
        self._send(("release",))

    def call_async(self, command: Command[R]) -> Future[R]:
        """Ask the control process to run ``command`` (a command of
        :mod:`teachapp.runtime.control_protocol`); the reply's Future. Anything else is refused
        here, before it is sent (RobotError)."""
        check_command(command)
        fut: Future[R] = Future()
        req = next(self._ids)
        with self._pending_lock:
            self._pending[req] = fut
        try:
            self._send(("call", req, command))
        except RobotError:
            with self._pending_lock:
                self._pending.pop(req, None)
            raise
        return fut

    def call(self, command: Command[R], *, timeout_s: float = CALL_TIMEOUT_S) -> R:
        """:meth:`call_async` and wait; the command's exception is raised here."""
        fut = self.call_async(command)
        try:
            return fut.result(timeout=timeout_s)
        except FutureTimeout:
            raise RobotError(
                f"the control process did not answer {type(command).__name__} "
                f"within {timeout_s:g} s"
            ) from None

    def _fail_pending(self, why: str) -> None:
        with self._pending_lock:
            pending, self._pending = self._pending, {}
        for fut in pending.values():
            if not fut.done():
                fut.set_exception(RobotError(why))

    def _receive(self) -> None:
        conn = self._conn
        assert conn is not None
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                break
            except Exception as exc:  # an unpicklable message: say so, keep going
                self.error = f"bad message from the control process: {exc}"
                break
            kind = msg[0]
            try:
                if kind == "tick":
                    self.status = msg[2]
                    if self._on_tick is not None:
                        self._on_tick(msg[1], msg[2])
                elif kind == "event":
                    if self._on_event is not None:
                        self._on_event(msg[1])
                elif kind == "waypoint":
                    if self._on_waypoint is not None:
                        self._on_waypoint(msg[1])
                elif kind == "reply":
                    _, req, ok, value = msg
                    with self._pending_lock:
                        fut = self._pending.pop(req, None)
                    if fut is not None:
                        if ok:
                            fut.set_result(value)
                        else:
                            fut.set_exception(value)
                elif kind == "error":
                    self.error = str(msg[1])
            except Exception:  # a broken view callback must not stop the replies
                pass
        if not self._stop.is_set() and self.error is None:
            self.error = f"the control process ended ({_how_it_ended(self._proc)})"
        self._fail_pending(self.error or "the control process ended")

    def _beat(self) -> None:
        while not self._stop.wait(HEARTBEAT_S):
            try:
                self._send(("beat",))
            except RobotError:
                return


def _how_it_ended(proc: Any) -> str:
    """How a control process whose pipe closed ended: its exit code, or the signal that killed
    it (a crash in a robot client library is a SIGSEGV or SIGABRT). The pipe closes a moment
    before the process can be reaped: wait for it briefly."""
    if proc is None:
        return "exit code unknown"
    with contextlib.suppress(AssertionError, OSError, ValueError):
        proc.join(EXIT_WAIT_S)
    code = proc.exitcode
    if code is None:
        return f"still running {EXIT_WAIT_S:g} s after its pipe closed"
    if code < 0:
        with contextlib.suppress(ValueError):
            return f"killed by {signal.Signals(-code).name}"
    return f"exit code {code}"


def _context() -> Any:
    """``forkserver``: children fork from a clean server process that has imported the control
    code once (fast to start, no threads of the web server inherited), where it exists."""
    try:
        ctx = multiprocessing.get_context("forkserver")
    except ValueError:  # not on this platform
        return multiprocessing.get_context("spawn")
    with contextlib.suppress(Exception):
        ctx.set_forkserver_preload(["teachapp.runtime.control_host"])
    return ctx
