"""The control loop in a process of its own: ticks that no web server, browser or plot can delay.

Data flow::

    web server process                                control process (real-time when allowed)
    ───────────────────────────────                    ─────────────────────────────────────────
    ControlProcess.call("mark_waypoint") ──────pipe──▶ command thread ─▶ runner.submit(...) ─┐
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

The backend is built *in* the control process by ``ControlSpec.backend_factory(desc)`` (default:
the simulated CHIMERA), which is where a real robot's connection (RTDE, the MiR's API) belongs.
"""

from __future__ import annotations

import collections
import contextlib
import gc
import itertools
import multiprocessing
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

from teachapp.control.params import ControllerParams
from teachapp.errors import RobotError, SafetyFault
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.records import EventLevel, EventRecord, TickRecord, WaypointRecord
from teachapp.robot.backend import RobotBackend
from teachapp.safety.config import SafetyConfig

START_TIMEOUT_S = 60.0  # [s] longest wait for the control process to report ready
CALL_TIMEOUT_S = 2.0  # [s] longest wait for a call's reply
CLOSE_TIMEOUT_S = 10.0  # [s] longest wait for an orderly shutdown (finishing a recording)
HEARTBEAT_S = 0.1  # [s] period of the server's heartbeat
WATCHDOG_S = 0.5  # [s] silence of the server after which the hand is let go and the robot halted
FORWARD_QUEUE = 2000  # records waiting for the feeder thread; more are dropped (and counted)

BackendFactory = Callable[[RobotDescription], RobotBackend]


@dataclass(frozen=True)
class ControlSpec:
    """What the control process builds (pickled to it, so every field must pickle)."""

    desc: RobotDescription
    params: ControllerParams
    rate_hz: float = 500.0
    """Control rate [Hz]."""
    backend_factory: BackendFactory | None = None
    """``factory(desc) -> RobotBackend``, a picklable callable (a module-level function or a
    ``functools.partial``); None: :class:`teachapp.robot.sim.SimulatedChimera`."""
    safety: SafetyConfig | None = field(default_factory=SafetyConfig)
    """The safety supervisor's configuration; None: no supervisor (tests only)."""
    forward_every: int = 10
    """Every N-th tick goes to the server (500 Hz / 10 = 50 Hz for the view); events and
    waypoints always."""
    realtime: bool = True
    """Ask for SCHED_FIFO (best effort, :mod:`teachapp.runtime.priority`)."""
    watchdog_s: float = WATCHDOG_S
    """[s] server silence after which the hand is released and the robot halted."""


@dataclass(frozen=True, slots=True)
class TickStatus:
    """Sent with each forwarded tick."""

    n_ticks: int
    """Control ticks run so far."""
    halted: bool
    """The operator stop is on."""
    holding: bool
    """The simulated hand holds a target."""
    dropped: int
    """Records the feeder dropped so far (a server that did not keep up)."""


# ================================================================================================
# The server side
# ================================================================================================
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
        self.info: dict[str, Any] = {}
        """What the control process reported when ready (``priority``, ``params``)."""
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
    def start(self, timeout_s: float = START_TIMEOUT_S) -> dict[str, Any]:
        """Start the process; returns its ready report. Raises :class:`RobotError` if it fails
        (its own message: e.g. the backend could not connect)."""
        if self._proc is not None:
            return self.info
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
        if kind != "ready":
            self._reap()
            raise RobotError(str(payload))
        self.info = dict(payload)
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
                path = self.call("shutdown", timeout_s=timeout_s)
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

    def call_async(self, name: str, *args: Any) -> Future[Any]:
        """Ask the control process to run command ``name`` (see ``_Host``); the reply's Future."""
        fut: Future[Any] = Future()
        req = next(self._ids)
        with self._pending_lock:
            self._pending[req] = fut
        try:
            self._send(("call", req, name, args))
        except RobotError:
            with self._pending_lock:
                self._pending.pop(req, None)
            raise
        return fut

    def call(self, name: str, *args: Any, timeout_s: float = CALL_TIMEOUT_S) -> Any:
        """:meth:`call_async` and wait; the command's exception is raised here."""
        fut = self.call_async(name, *args)
        try:
            return fut.result(timeout=timeout_s)
        except FutureTimeout:
            raise RobotError(
                f"the control process did not answer {name!r} within {timeout_s:g} s"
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
            proc = self._proc
            code = proc.exitcode if proc is not None else None
            self.error = f"the control process ended (exit code {code})"
        self._fail_pending(self.error or "the control process ended")

    def _beat(self) -> None:
        while not self._stop.wait(HEARTBEAT_S):
            try:
                self._send(("beat",))
            except RobotError:
                return


def _context() -> Any:
    """``forkserver``: children fork from a clean server process that has imported the control
    code once (fast to start, no threads of the web server inherited), where it exists."""
    try:
        ctx = multiprocessing.get_context("forkserver")
    except ValueError:  # not on this platform
        return multiprocessing.get_context("spawn")
    with contextlib.suppress(Exception):
        ctx.set_forkserver_preload(["teachapp.runtime.process"])
    return ctx


# ================================================================================================
# The control process
# ================================================================================================
class _Forwarder:
    """A TickSink on the control thread: queues every N-th tick and every event and waypoint for
    the feeder thread, which pickles and sends them. Never blocks; drops (counted) when full."""

    def __init__(self, host: _Host, every: int) -> None:
        self._host = host
        self._every = every
        self.n_ticks = 0
        self.dropped = 0
        self.queue: collections.deque[tuple[Any, ...]] = collections.deque()
        self._ready = threading.Semaphore(0)

    def _put(self, item: tuple[Any, ...]) -> None:
        if len(self.queue) >= FORWARD_QUEUE:
            self.dropped += 1
            return
        self.queue.append(item)
        self._ready.release()

    def log_tick(self, tick: TickRecord) -> None:
        self.n_ticks += 1
        if self.n_ticks % self._every:
            return
        host = self._host
        status = TickStatus(self.n_ticks, host.loop.halted, host.hand.holding, self.dropped)
        self._put(("tick", tick, status))

    def log_event(self, event: EventRecord) -> None:
        self._put(("event", event))

    def log_waypoint(self, waypoint: WaypointRecord) -> None:
        self._put(("waypoint", waypoint))

    def take(self, timeout_s: float) -> tuple[Any, ...] | None:
        if not self._ready.acquire(timeout=timeout_s):
            return None
        return self.queue.popleft()


class _Host:
    """Everything of the control process: backend, hand, supervisor, loop, runner, recorder."""

    def __init__(self, spec: ControlSpec, conn: Connection) -> None:
        from teachapp.robot.operator import SpringHand
        from teachapp.runtime.loop import ControlLoop
        from teachapp.runtime.realtime import RealtimeRunner

        self.spec = spec
        self.conn = conn
        self.send_lock = threading.Lock()
        self.hand = SpringHand()
        if spec.backend_factory is None:
            from teachapp.robot.sim import SimulatedChimera

            backend: RobotBackend = SimulatedChimera(spec.desc)
        else:
            backend = spec.backend_factory(spec.desc)
        set_operator = getattr(backend, "set_operator", None)
        if set_operator is not None:
            set_operator(self.hand)
        self.supervisor: Any = None
        if spec.safety is not None:
            from teachapp.safety.supervisor import SafetySupervisor

            self.supervisor = SafetySupervisor(spec.desc, spec.safety, 1.0 / spec.rate_hz)
        self.loop = ControlLoop(spec.desc, spec.params, backend, supervisor=self.supervisor)
        self.forwarder = _Forwarder(self, spec.forward_every)
        self.loop.add_sink(self.forwarder)
        self.runner = RealtimeRunner(self.loop, rate_hz=spec.rate_hz)
        self.recorder: Any = None
        self.last_message_s = time.monotonic()
        self._feeding = threading.Event()
        self._feeder = threading.Thread(target=self._feed, name="teachapp-feeder", daemon=True)

    # --- plumbing -----------------------------------------------------------------------------
    def send(self, msg: tuple[Any, ...]) -> None:
        with self.send_lock:
            self.conn.send(msg)

    def _feed(self) -> None:
        while self._feeding.is_set() or self.forwarder.queue:
            item = self.forwarder.take(0.05)
            if item is None:
                continue
            try:
                self.send(item)
            except (OSError, ValueError):  # the server is gone: the command thread shuts down
                return

    def on_control(self, fn: Callable[[Any], Any], timeout_s: float = CALL_TIMEOUT_S) -> Any:
        """Run ``fn(loop)`` on the control thread between two ticks; its result."""
        return self.runner.submit(fn).result(timeout=timeout_s)

    # --- life cycle ---------------------------------------------------------------------------
    def start(self) -> str:
        from teachapp.runtime.priority import CONTROL_PRIORITY, set_fifo_priority

        self.loop.start()
        self.runner.start()  # what it forwards waits in the queue until serve() (after "ready")
        if not self.spec.realtime:
            return "normal priority (real-time scheduling not asked for)"
        thread = self.runner.thread
        return set_fifo_priority(getattr(thread, "native_id", None), CONTROL_PRIORITY)

    def shutdown(self) -> Path | None:
        """Finish the recording, stop the robot, stop the threads."""
        path: Path | None = None
        with contextlib.suppress(Exception):
            path = self.cmd_stop_recording()
        self.hand.release()
        with contextlib.suppress(Exception):
            self.runner.stop()
        with contextlib.suppress(Exception):
            self.loop.close()
        self._feeding.clear()
        if self._feeder.is_alive():
            self._feeder.join(2.0)
        return path

    # --- commands (``ControlProcess.call(name, ...)`` runs ``cmd_<name>``) ----------------------
    def cmd_halt(self) -> None:
        self.on_control(lambda loop: loop.halt())

    def cmd_halted(self) -> bool:
        halted: bool = self.on_control(lambda loop: loop.halted)
        return halted

    def cmd_grab(self) -> None:
        """The operator takes the hand: undo an operator stop."""
        self.on_control(lambda loop: loop.resume() if loop.halted else None)

    def cmd_reset_protective_stop(self) -> None:
        self.on_control(lambda loop: (loop.reset_protective_stop(), loop.resume()))

    def cmd_set_params(self, params: ControllerParams) -> ControllerParams:
        def run(loop: Any) -> ControllerParams:
            loop.set_params(params)
            p: ControllerParams = loop.params
            return p

        result: ControllerParams = self.on_control(run)
        return result

    def cmd_zero_bias(self) -> EventRecord:
        if self.hand.holding:
            raise SafetyFault("release the hand before zeroing the force-torque sensor")

        def run(loop: Any) -> EventRecord:
            sup = loop.supervisor
            if sup is None or not hasattr(sup, "zero_bias"):
                raise SafetyFault("no safety supervisor: the force-torque bias cannot be zeroed")
            raw = sup.last_raw_wrench_sensor
            if raw is None:
                raise SafetyFault("no valid force-torque reading yet: cannot zero the sensor")
            tick = loop.last_tick
            ev: EventRecord = sup.zero_bias(raw, tick.t_ns if tick is not None else None)
            loop.emit_event(ev)
            return ev

        event: EventRecord = self.on_control(run)
        return event

    def cmd_log_event(self, kind: str, text: str, level: int) -> EventRecord:
        """An event from the web server (e.g. the operator's browser was lost), stamped with the
        control clock, to every sink (a recording keeps it)."""

        def run(loop: Any) -> EventRecord:
            t_ns = loop.last_tick.t_ns if loop.last_tick is not None else 0
            event = EventRecord(t_ns=t_ns, level=EventLevel(level), kind=kind, text=text)
            loop.emit_event(event)
            return event

        event: EventRecord = self.on_control(run)
        return event

    def cmd_bias(self) -> np.ndarray | None:
        bias = getattr(self.supervisor, "bias_sensor", None)
        return None if bias is None else np.array(bias, dtype=float)

    def cmd_mark_waypoint(self, label: str) -> WaypointRecord:
        wp: WaypointRecord = self.on_control(lambda loop: loop.mark_waypoint(label))
        return wp

    def cmd_remove_last_waypoint(self) -> int | None:
        index: int | None = self.on_control(lambda loop: loop.remove_last_waypoint())
        return index

    def cmd_waypoints(self) -> list[WaypointRecord]:
        wps: list[WaypointRecord] = self.on_control(lambda loop: list(loop.waypoints))
        return wps

    def cmd_recent_events(self) -> list[EventRecord]:
        events: list[EventRecord] = self.on_control(lambda loop: list(loop.recent_events))
        return events

    def cmd_last_tick(self) -> TickRecord | None:
        tick: TickRecord | None = self.on_control(lambda loop: loop.last_tick)
        return tick

    def cmd_start_recording(self, path: Path, task: str, note: str) -> Path:
        from teachapp.errors import RecordingError
        from teachapp.recording.writer import DemoRecorder

        if self.recorder is not None:
            raise RecordingError("already recording")
        recorder = DemoRecorder.create(
            path,
            description=self.spec.desc,
            params=self.loop.params,
            task=task,
            note=note,
            rate_hz=None,  # every tick
        )
        try:
            self.on_control(lambda loop: loop.add_sink(recorder))
        except BaseException:
            recorder.close()
            raise
        self.recorder = recorder
        return Path(path)

    def cmd_stop_recording(self) -> Path | None:
        recorder, self.recorder = self.recorder, None
        if recorder is None:
            return None
        with contextlib.suppress(Exception):  # a dead control thread: finish the file anyway
            self.on_control(lambda loop: loop.remove_sink(recorder))
        final: Path = recorder.close()
        return final

    def cmd_stats(self) -> Any:
        return self.runner.stats()

    def cmd_reset_stats(self) -> None:
        self.runner.reset_stats()

    # --- the command thread -------------------------------------------------------------------
    def serve(self) -> Path | None:
        """Answer the server until it says shutdown or goes away; returns the last recording."""
        conn = self.conn
        self._feeding.set()
        self._feeder.start()
        reported_error = False
        lost = False
        while True:
            try:
                ready = conn.poll(0.05)
                msg = conn.recv() if ready else None
            except (EOFError, OSError):
                return self.shutdown()  # the server is gone: finish the file, stop
            now = time.monotonic()
            if msg is not None:
                self.last_message_s = now
                lost = False
                kind = msg[0]
                if kind == "hand":
                    self.hand.set_target(msg[1], msg[2])
                elif kind == "release":
                    self.hand.release()
                elif kind == "call":
                    _, req, name, args = msg
                    if name == "shutdown":
                        path = self.shutdown()
                        self._reply(req, True, path)
                        return path
                    self._run(req, name, args)
            elif not lost and now - self.last_message_s > self.spec.watchdog_s:
                lost = True
                self._server_lost(now - self.last_message_s)
            if self.runner.error is not None and not reported_error:
                reported_error = True
                with contextlib.suppress(OSError, ValueError):
                    self.send(("error", f"control thread stopped: {self.runner.error!r}"))

    def _run(self, req: int, name: str, args: tuple[Any, ...]) -> None:
        fn = getattr(self, f"cmd_{name}", None)
        if fn is None:
            self._reply(req, False, RobotError(f"unknown control command {name!r}"))
            return
        try:
            self._reply(req, True, fn(*args))
        except Exception as exc:
            self._reply(req, False, exc)

    def _reply(self, req: int, ok: bool, value: Any) -> None:
        try:
            self.send(("reply", req, ok, value))
        except (OSError, ValueError):
            return
        except Exception as exc:  # the value or exception does not pickle
            text = f"{type(value).__name__}: {value}" if not ok else f"unpicklable reply: {exc}"
            with contextlib.suppress(OSError, ValueError):
                self.send(("reply", req, False, RobotError(text)))

    def _server_lost(self, silent_s: float) -> None:
        """The server said nothing for ``silent_s`` [s]: let go and halt (the recording goes on)."""
        if not self.hand.holding:
            return
        self.hand.release()
        text = f"no word from the web server for {silent_s:.2f} s: hand released, robot halted"

        def run(loop: Any) -> None:
            loop.halt()
            t_ns = loop.last_tick.t_ns if loop.last_tick is not None else 0
            loop.emit_event(
                EventRecord(t_ns=t_ns, level=EventLevel.WARN, kind="operator_lost", text=text)
            )

        with contextlib.suppress(Exception):
            self.on_control(run)


def control_process_main(spec: ControlSpec, conn: Connection) -> None:
    """Entry point of the control process (``multiprocessing`` target)."""
    from teachapp.runtime.priority import HELPER_PRIORITY, set_fifo_priority

    # Ctrl-C reaches the whole terminal's process group: the server decides when to stop (it asks
    # for the recording to be finished); SIGTERM (the server's interpreter exiting) finishes the
    # file and exits.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _raise_exit)
    if spec.realtime:
        set_fifo_priority(0, HELPER_PRIORITY)  # this thread; threads started later inherit it
    try:
        host = _Host(spec, conn)
        # Everything built so far (models, modules, the simulator) lives as long as the process:
        # out of the collector's sight, a full collection walks only what came after. Unfrozen,
        # one takes ≈ 10 ms here, with the interpreter lock held, i.e. a late tick.
        gc.collect()
        gc.freeze()
        priority = host.start()
    except Exception as exc:
        with contextlib.suppress(OSError, ValueError):
            conn.send(("fatal", f"{exc}" if str(exc) else repr(exc)))
        return
    conn.send(("ready", {"priority": priority, "params": host.loop.params}))
    try:
        host.serve()
    finally:
        if host.recorder is not None or host.runner.running:
            host.shutdown()


def _raise_exit(signum: int, frame: Any) -> None:
    raise SystemExit(0)
