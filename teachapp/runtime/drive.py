"""A drive in the control loop: something (a program run) that moves the robot for a while
instead of the controller, behind the same safety supervisor.

::

    ControlLoop.tick ──(a drive runs)──▶ DriveSlot.tick ─▶ Drive.tick
                                                          ├─ SupervisedBackend.read_state
                                                          │    └─ supervisor.check_input (events)
                                                          ├─ SupervisedBackend.send_command
                                                          │    └─ ControlLoop.send_guarded: zero
                                                          │       when rejected, halted or in a
                                                          │       protective stop; the limiter
                                                          └─ LoopSink: ticks, events, waypoints
                                                               to every sink of the loop

The drive (:class:`Drive`) is built in the control process by a picklable factory
(:class:`~teachapp.runtime.control_protocol.StartDrive`), so this layer
never imports what drives (the program layer is above it). When the drive is over (finished,
failed, stopped) the slot hands the robot back to the controller at the next tick. An operator
stop (:meth:`ControlLoop.halt`) stops the drive.
"""

from __future__ import annotations

import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from teachapp.recording.records import EventRecord, TickRecord, TickSink, WaypointRecord
from teachapp.robot.backend import RobotBackend, RobotCommand, RobotState


@dataclass(frozen=True, slots=True)
class DriveState:
    """Where a drive is (the page shows it)."""

    status: str
    """``ready``, ``running``, ``waiting_for_step``, ``stopped``, ``finished`` or ``failed``."""
    finished: bool
    """The drive is over (stopped, finished or failed): the controller has the robot again."""
    step_index: int | None
    """The step being executed (0-based), None before the first and after the last."""
    speed: float
    """The speed override in (0, 1]."""
    text: str
    """The drive's last message."""


class Drive(typing.Protocol):
    """Drives the robot for a while instead of the controller, one control period per
    :meth:`tick`, through the backend it was built with (a program run:
    :class:`teachapp.program.drive.ProgramDrive`)."""

    def start(self) -> None: ...
    def tick(self) -> None: ...
    def state(self) -> DriveState: ...
    def next_step(self) -> None: ...
    def stop(self) -> None: ...
    def set_speed(self, fraction: float) -> None: ...


DriveFactory = Callable[[RobotBackend, TickSink], Drive]
"""``factory(backend, sink) -> Drive``, built in the control process (picklable: a
module-level function or a ``functools.partial`` of one). ``backend`` is the loop's robot behind
the safety supervisor; ``sink`` takes the drive's ticks, events and waypoints to the loop's sinks
(the page, a recording)."""


class ControlLoop(Protocol):
    """What a drive uses of :class:`teachapp.runtime.loop.ControlLoop` (which imports this
    module, so it is named here by its shape)."""

    backend: RobotBackend
    supervisor: Any

    @property
    def last_tick(self) -> TickRecord | None: ...
    def emit_event(self, event: EventRecord) -> None: ...
    def note_state(self, state: RobotState) -> None: ...
    def send_guarded(self, command: RobotCommand, state: RobotState, ok: bool) -> RobotCommand: ...
    def reset_protective_stop(self) -> None: ...
    def publish_tick(self, record: TickRecord) -> None: ...
    def publish_waypoint(self, waypoint: WaypointRecord) -> None: ...
    def end_drive(self) -> DriveState | None: ...


class SupervisedBackend(RobotBackend):
    """The loop's robot as a drive sees it: every state checked by the loop's supervisor, every
    command sent as the loop sends its own (:meth:`ControlLoop.send_guarded`). The connection
    stays the loop's: connect and disconnect do nothing."""

    def __init__(self, loop: ControlLoop) -> None:
        self._loop = loop
        self._ok = True
        self._state: RobotState | None = None

    def connect(self) -> None:
        pass

    def disconnect(self) -> None:
        pass

    def read_state(self) -> RobotState:
        state = self._loop.backend.read_state()
        sup = self._loop.supervisor
        if sup is not None:
            verdict = sup.check_input(state, state.t_ns)
            for event in verdict.events:
                self._loop.emit_event(event)
            self._ok = bool(verdict.ok)
        self._state = state
        self._loop.note_state(state)
        return state

    def send_command(self, command: RobotCommand) -> RobotCommand:
        state = self._state if self._state is not None else self.read_state()
        return self._loop.send_guarded(command, state, self._ok)

    def stop(self) -> None:
        self._loop.backend.stop()

    def reset_protective_stop(self) -> None:
        self._loop.reset_protective_stop()

    def set_gripper(self, closed: bool) -> None:
        self._loop.backend.set_gripper(closed)

    def set_digital_output(self, target: str, index: int, value: bool) -> None:
        self._loop.backend.set_digital_output(target, index, value)

    @property
    def period_s(self) -> float:
        return self._loop.backend.period_s


class LoopSink:
    """The drive's output to the loop: its ticks become the loop's latest, and everything goes
    to every sink of the loop (the page, a recording)."""

    def __init__(self, loop: ControlLoop) -> None:
        self._loop = loop

    def log_tick(self, tick: TickRecord) -> None:
        self._loop.publish_tick(tick)

    def log_event(self, event: EventRecord) -> None:
        self._loop.emit_event(event)

    def log_waypoint(self, waypoint: WaypointRecord) -> None:
        self._loop.publish_waypoint(waypoint)


class DriveSlot:
    """The running drive of a loop (module docstring)."""

    def __init__(self, loop: ControlLoop, factory: DriveFactory) -> None:
        self._loop = loop
        self.drive: Drive = factory(SupervisedBackend(loop), LoopSink(loop))

    def start(self) -> None:
        self.drive.start()

    def tick(self) -> TickRecord | None:
        """One period of the drive; the loop's latest tick. When the drive is over, the loop
        takes the robot back (from the next tick on)."""
        self.drive.tick()
        if self.drive.state().finished:
            self._loop.end_drive()
        return self._loop.last_tick

    def state(self) -> DriveState:
        return self.drive.state()

    def next_step(self) -> None:
        self.drive.next_step()

    def stop(self) -> None:
        self.drive.stop()

    def set_speed(self, fraction: float) -> None:
        self.drive.set_speed(fraction)


__all__ = [
    "Drive",
    "DriveFactory",
    "DriveSlot",
    "DriveState",
    "LoopSink",
    "SupervisedBackend",
]
