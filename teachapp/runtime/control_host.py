"""The control process's side of :mod:`teachapp.runtime.process`: what runs in the child.

:func:`control_process_main` builds a :class:`_Host` (backend, simulated hand, supervisor,
control loop, real-time runner), reports "ready" and then serves the web server's messages on
its command thread until told to shut down or the pipe closes. Each command of
:mod:`teachapp.runtime.control_protocol` has one handler in :data:`HANDLERS`, a table checked
when this module is imported. A :class:`_Forwarder` on the
control thread queues every N-th tick and every event and waypoint for the feeder thread, which
pickles and sends them; the control thread never waits for the pipe.
"""

from __future__ import annotations

import collections
import contextlib
import gc
import signal
import threading
import time
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

from teachapp.control.params import ControllerParams
from teachapp.errors import RobotError, SafetyFault
from teachapp.recording.records import EventLevel, EventRecord, TickRecord, WaypointRecord
from teachapp.robot.backend import RobotBackend
from teachapp.runtime.control_protocol import (
    CALL_TIMEOUT_S,
    FORWARD_QUEUE,
    Array,
    Bias,
    Command,
    ControlSpec,
    DriveNextStep,
    DriveSpeed,
    DriveState,
    DriveStatus,
    Grab,
    Halt,
    Halted,
    LastTick,
    LogEvent,
    MarkAction,
    MarkWaypoint,
    ReadyReport,
    RecentEvents,
    RemoveLastWaypoint,
    ResetProtectiveStop,
    ResetStats,
    SetParams,
    SetPartMass,
    Shutdown,
    StartDrive,
    StartRecording,
    Stats,
    StopDrive,
    StopRecording,
    TickStatus,
    ToggleGripper,
    Waypoints,
    ZeroBias,
    check_command,
    check_handlers,
)
from teachapp.runtime.realtime import JitterStats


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
        part = host.backend.part_position_world()
        where = None if part is None else (float(part[0]), float(part[1]), float(part[2]))
        status = TickStatus(self.n_ticks, host.loop.halted, self.dropped, where)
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

            backend: RobotBackend = SimulatedChimera(spec.desc, part=spec.sim_part)
        else:
            backend = spec.backend_factory(spec.desc)
        set_operator = getattr(backend, "set_operator", None)
        if set_operator is not None:
            set_operator(self.hand)
        self.supervisor: Any = None
        if spec.safety is not None:
            from teachapp.safety.supervisor import SafetySupervisor

            self.supervisor = SafetySupervisor(spec.desc, spec.safety, 1.0 / spec.rate_hz)
        self.backend = backend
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
            path = self.stop_recording()
        self.hand.release()
        with contextlib.suppress(Exception):
            self.runner.stop()
        with contextlib.suppress(Exception):
            self.loop.close()
        self._feeding.clear()
        if self._feeder.is_alive():
            self._feeder.join(2.0)
        return path

    # --- commands: one handler per command of :mod:`~teachapp.runtime.control_protocol` --------
    def _halt(self, cmd: Halt) -> None:
        self.on_control(lambda loop: loop.halt())

    def _halted(self, cmd: Halted) -> bool:
        halted: bool = self.on_control(lambda loop: loop.halted)
        return halted

    def _grab(self, cmd: Grab) -> None:
        """The operator takes the hand: a program run stops (the hand guides, not the
        program); an operator stop is undone."""

        def run(loop: Any) -> None:
            loop.stop_drive()
            if loop.halted:
                loop.resume()

        self.on_control(run)

    def _reset_protective_stop(self, cmd: ResetProtectiveStop) -> None:
        self.on_control(lambda loop: (loop.reset_protective_stop(), loop.resume()))

    def _set_params(self, cmd: SetParams) -> ControllerParams:
        def run(loop: Any) -> ControllerParams:
            loop.set_params(cmd.params)
            p: ControllerParams = loop.params
            return p

        result: ControllerParams = self.on_control(run)
        return result

    def _zero_bias(self, cmd: ZeroBias) -> EventRecord:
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

    def _log_event(self, cmd: LogEvent) -> EventRecord:
        """An event from the web server (e.g. the operator's browser was lost), stamped with the
        control clock, to every sink (a recording keeps it)."""

        def run(loop: Any) -> EventRecord:
            t_ns = loop.last_tick.t_ns if loop.last_tick is not None else 0
            event = EventRecord(t_ns=t_ns, level=cmd.level, kind=cmd.kind, text=cmd.text)
            loop.emit_event(event)
            return event

        event: EventRecord = self.on_control(run)
        return event

    def _bias(self, cmd: Bias) -> Array | None:
        bias = getattr(self.supervisor, "bias_sensor", None)
        return None if bias is None else np.array(bias, dtype=float)

    def _mark_waypoint(self, cmd: MarkWaypoint) -> WaypointRecord:
        wp: WaypointRecord = self.on_control(lambda loop: loop.mark_waypoint(cmd.label))
        return wp

    def _toggle_gripper(self, cmd: ToggleGripper) -> WaypointRecord:
        wp: WaypointRecord = self.on_control(lambda loop: loop.toggle_gripper(cmd.label))
        return wp

    def _mark_action(self, cmd: MarkAction) -> WaypointRecord:
        wp: WaypointRecord = self.on_control(lambda loop: loop.mark_action(cmd.action, cmd.label))
        return wp

    def _set_part_mass(self, cmd: SetPartMass) -> None:
        """Declare the part mass; refused while a recording runs: the recording keeps the mass
        declared when it started (``teachapp.user`` ``part_mass_kg``), for its whole length."""
        from teachapp.errors import InvalidInputError

        if self.recorder is not None and self.recorder.failure is None:
            raise InvalidInputError(
                "the part mass cannot change while recording (the recording keeps the mass "
                "declared at its start): stop the recording first"
            )
        self.on_control(lambda loop: loop.set_part_mass(cmd.mass_kg))

    def _remove_last_waypoint(self, cmd: RemoveLastWaypoint) -> int | None:
        index: int | None = self.on_control(lambda loop: loop.remove_last_waypoint())
        return index

    def _waypoints(self, cmd: Waypoints) -> list[WaypointRecord]:
        wps: list[WaypointRecord] = self.on_control(lambda loop: list(loop.waypoints))
        return wps

    def _recent_events(self, cmd: RecentEvents) -> list[EventRecord]:
        events: list[EventRecord] = self.on_control(lambda loop: list(loop.recent_events))
        return events

    def _last_tick(self, cmd: LastTick) -> TickRecord | None:
        tick: TickRecord | None = self.on_control(lambda loop: loop.last_tick)
        return tick

    def _start_recording(self, cmd: StartRecording) -> Path:
        from teachapp.errors import RecordingError
        from teachapp.recording.metadata import part_mass_metadata
        from teachapp.recording.writer import DemoRecorder

        if self.recorder is not None:
            if self.recorder.failure is None:
                raise RecordingError("already recording")
            self._drop_failed_recording()
        part_mass_kg: float = self.on_control(lambda loop: loop.part_mass_kg)
        recorder = DemoRecorder.create(
            cmd.path,
            description=self.spec.desc,
            params=self.loop.params,
            task=cmd.task,
            note=cmd.note,
            metadata=part_mass_metadata(part_mass_kg),  # the mass declared now (fixed while on)
            rate_hz=None,  # every tick
            blocking=False,  # the control thread never waits for the disk: drop and count
            on_failure=self._recording_failed,
        )
        try:
            self.on_control(lambda loop: loop.add_sink(recorder))
        except BaseException:
            recorder.close()
            raise
        self.recorder = recorder
        return Path(cmd.path)

    def _stop_recording(self, cmd: StopRecording) -> Path | None:
        return self.stop_recording()

    def stop_recording(self) -> Path | None:
        recorder, self.recorder = self.recorder, None
        if recorder is None:
            return None
        with contextlib.suppress(Exception):  # a dead control thread: finish the file anyway
            self.on_control(lambda loop: loop.remove_sink(recorder))
        final: Path = recorder.close()
        return final

    def _drop_failed_recording(self) -> None:
        """Let go of a recording whose storage failed (its ``.part`` stays for recover)."""
        recorder, self.recorder = self.recorder, None
        if recorder is not None:
            with contextlib.suppress(Exception):
                self.on_control(lambda loop: loop.remove_sink(recorder))
            with contextlib.suppress(Exception):
                recorder.close()  # raises RecordingError: it failed

    def _recording_failed(self, failure: Any) -> None:
        """The recording's storage failed (a full disk, a vanished folder; on the writer
        thread): let go of the hand, halt, and say so in an event the server shows. The
        control loop goes on; a new recording can start once the storage is back."""
        from teachapp.recording.part_file import RECORDING_FAILED

        self.hand.release()

        def run(loop: Any) -> None:
            loop.halt()
            t_ns = loop.last_tick.t_ns if loop.last_tick is not None else 0
            loop.emit_event(
                EventRecord(t_ns=t_ns, level=EventLevel.ERROR, kind=RECORDING_FAILED,
                            text=failure.text)
            )  # fmt: skip

        self.runner.submit(run)  # not waited for: this is the writer thread

    def _start_drive(self, cmd: StartDrive) -> DriveState:
        from teachapp.runtime.drive import DriveSlot

        slot = DriveSlot(self.loop, cmd.factory)  # built here, not between two ticks
        state: DriveState = self.on_control(lambda loop: loop.start_drive(slot))
        return state

    def _drive_next_step(self, cmd: DriveNextStep) -> DriveState | None:
        def run(loop: Any) -> DriveState | None:
            if loop.drive is not None:
                loop.drive.next_step()
            return loop.drive_state

        state: DriveState | None = self.on_control(run)
        return state

    def _stop_drive(self, cmd: StopDrive) -> DriveState | None:
        state: DriveState | None = self.on_control(lambda loop: loop.stop_drive())
        return state

    def _drive_speed(self, cmd: DriveSpeed) -> DriveState | None:
        def run(loop: Any) -> DriveState | None:
            if loop.drive is not None:
                loop.drive.set_speed(cmd.fraction)
            return loop.drive_state

        state: DriveState | None = self.on_control(run)
        return state

    def _drive_status(self, cmd: DriveStatus) -> DriveState | None:
        state: DriveState | None = self.on_control(lambda loop: loop.drive_state)
        return state

    def _stats(self, cmd: Stats) -> JitterStats:
        return self.runner.stats()

    def _reset_stats(self, cmd: ResetStats) -> None:
        self.runner.reset_stats()

    def _shutdown(self, cmd: Shutdown) -> Path | None:
        return self.shutdown()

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
                    _, req, command = msg
                    if isinstance(command, Shutdown):
                        path = self.shutdown()
                        self._reply(req, True, path)
                        return path
                    self._run(req, command)
            elif not lost and now - self.last_message_s > self.spec.watchdog_s:
                lost = True
                self._server_lost(now - self.last_message_s)
            if self.runner.error is not None and not reported_error:
                reported_error = True
                with contextlib.suppress(OSError, ValueError):
                    self.send(("error", f"control thread stopped: {self.runner.error!r}"))

    def _run(self, req: int, command: object) -> None:
        try:
            cmd = check_command(command)
            self._reply(req, True, HANDLERS[type(cmd)](self, cmd))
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


HANDLERS: dict[type[Command[Any]], Callable[[_Host, Any], Any]] = {
    Halt: _Host._halt,
    Halted: _Host._halted,
    Grab: _Host._grab,
    ResetProtectiveStop: _Host._reset_protective_stop,
    SetParams: _Host._set_params,
    ZeroBias: _Host._zero_bias,
    LogEvent: _Host._log_event,
    Bias: _Host._bias,
    MarkWaypoint: _Host._mark_waypoint,
    ToggleGripper: _Host._toggle_gripper,
    MarkAction: _Host._mark_action,
    SetPartMass: _Host._set_part_mass,
    RemoveLastWaypoint: _Host._remove_last_waypoint,
    Waypoints: _Host._waypoints,
    RecentEvents: _Host._recent_events,
    LastTick: _Host._last_tick,
    StartRecording: _Host._start_recording,
    StopRecording: _Host._stop_recording,
    Stats: _Host._stats,
    ResetStats: _Host._reset_stats,
    Shutdown: _Host._shutdown,
    StartDrive: _Host._start_drive,
    DriveNextStep: _Host._drive_next_step,
    StopDrive: _Host._stop_drive,
    DriveSpeed: _Host._drive_speed,
    DriveStatus: _Host._drive_status,
}
"""Command → handler; checked now, at import (:func:`check_handlers`)."""
check_handlers(HANDLERS)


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
    conn.send(("ready", ReadyReport(priority=priority, params=host.loop.params)))
    try:
        host.serve()
    finally:
        if host.recorder is not None or host.runner.running:
            host.shutdown()


def _raise_exit(signum: int, frame: Any) -> None:
    raise SystemExit(0)
