"""What the web server and the control process say to each other: one typed definition each.

Both sides import this module (:mod:`teachapp.runtime.process` is the server's side,
:mod:`teachapp.runtime.control_host` the control process's); the host imports nothing of the
server's side, so there is no import cycle. A command is a frozen dataclass whose base names
its reply type::

    @dataclass(frozen=True)
    class MarkWaypoint(Command[WaypointRecord]):
        label: str

    wp = process.call(MarkWaypoint("above bin"))   # mypy: wp is a WaypointRecord

so a renamed command fails at import and a wrong argument in mypy, and at once when the command
is built (:meth:`Command.__post_init__` checks every field against its annotation). The host has
one handler per command, in a table checked when it is imported: every command handled, each
handler's reply annotation equal to its command's (:func:`check_handlers`). The commands travel
pickled over the process pipe; an object that is not a registered command is refused before it
is sent, and again by the host.
"""

from __future__ import annotations

import inspect
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Generic, TypeVar, get_args, get_origin

import numpy as np
from numpy.typing import NDArray

from teachapp.control.params import ControllerParams
from teachapp.errors import RobotError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.records import (
    EventLevel,
    EventRecord,
    TickRecord,
    WaypointAction,
    WaypointRecord,
)
from teachapp.robot.backend import RobotBackend
from teachapp.robot.sim import SimPart
from teachapp.runtime.drive import DriveFactory, DriveState
from teachapp.runtime.realtime import JitterStats
from teachapp.safety.config import SafetyConfig

START_TIMEOUT_S = 60.0  # [s] longest wait for the control process to report ready
CALL_TIMEOUT_S = 2.0  # [s] longest wait for a call's reply
CLOSE_TIMEOUT_S = 10.0  # [s] longest wait for an orderly shutdown (finishing a recording)
HEARTBEAT_S = 0.1  # [s] period of the server's heartbeat
WATCHDOG_S = 0.5  # [s] silence of the server after which the hand is let go and the robot halted
FORWARD_QUEUE = 2000  # records waiting for the feeder thread; more are dropped (and counted)

BackendFactory = Callable[[RobotDescription], RobotBackend]
Array = NDArray[np.float64]
R = TypeVar("R")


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
    sim_part: SimPart | None = None
    """The part in the simulated cell (the simulator only)."""


@dataclass(frozen=True, slots=True)
class TickStatus:
    """Sent with each forwarded tick."""

    n_ticks: int
    """Control ticks run so far."""
    halted: bool
    """The operator stop is on."""
    dropped: int
    """Records the feeder dropped so far (a server that did not keep up)."""
    part_position_world_m: tuple[float, float, float] | None = None
    """Where the part the gripper picks up is at this tick, in Σ_W [m] (the simulator's part:
    at the TCP while held); None when the backend knows of no part. For the page's view only:
    it is not in the tick, so no recording has it."""


@dataclass(frozen=True, slots=True)
class ReadyReport:
    """What the control process reports once it runs."""

    priority: str
    """The control thread's scheduling, as :func:`teachapp.runtime.priority.set_fifo_priority`
    reports it (real-time or why not)."""
    params: ControllerParams
    """The controller parameters in force."""


# --- commands ---------------------------------------------------------------------------------

COMMANDS: dict[str, type[Command[Any]]] = {}
"""Every command, by class name (filled as they are defined)."""


class Command(Generic[R]):
    """A request to the control process whose reply is an ``R`` (module docstring).

    Subclasses are frozen dataclasses; they register themselves in :data:`COMMANDS`.
    """

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.__name__ in COMMANDS:
            raise TypeError(f"two control commands named {cls.__name__!r}")
        COMMANDS[cls.__name__] = cls

    def __post_init__(self) -> None:
        for f in fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            want = _field_types(type(self))[f.name]
            if not _conforms(value, want):
                raise TypeError(
                    f"{type(self).__name__}.{f.name} must be {_type_name(want)}, "
                    f"not {type(value).__name__} {value!r}"
                )


def reply_type(command_type: type[Command[Any]]) -> Any:
    """The ``R`` of ``class X(Command[R])``."""
    for base in getattr(command_type, "__orig_bases__", ()):
        if get_origin(base) is Command:
            (reply,) = get_args(base)
            return _normalise(reply)
    raise TypeError(f"{command_type.__name__} does not name its reply type (Command[R])")


def check_command(command: object) -> Command[Any]:
    """``command`` if it is a registered command (this very class), else RobotError."""
    if not isinstance(command, Command) or COMMANDS.get(type(command).__name__) is not type(
        command
    ):
        raise RobotError(
            f"unknown control command {command!r}; the commands are "
            f"{', '.join(sorted(COMMANDS))} (teachapp.runtime.control_protocol)"
        )
    return command


def check_handlers(handlers: Mapping[type[Command[Any]], Callable[..., Any]]) -> None:
    """One handler per command, each declaring its command's reply type; TypeError otherwise.

    A handler is ``fn(host, command: X) -> R``: its last parameter annotated with the command
    class ``X`` it is filed under, its return annotation equal to ``X``'s ``R`` (both resolved
    with :func:`typing.get_type_hints`).
    """
    missing = sorted(set(COMMANDS) - {c.__name__ for c in handlers})
    unknown = sorted(c.__name__ for c in handlers if COMMANDS.get(c.__name__) is not c)
    if missing or unknown:
        raise TypeError(f"control command handlers: missing {missing}, unknown {unknown}")
    for command_type, fn in handlers.items():
        hints = typing.get_type_hints(fn)
        if "return" not in hints:
            raise TypeError(f"the handler of {command_type.__name__} has no return annotation")
        params = list(inspect.signature(fn).parameters)
        if not params or hints.get(params[-1]) is not command_type:
            raise TypeError(
                f"the handler of {command_type.__name__} must take a {command_type.__name__}"
            )
        got, want = _normalise(hints["return"]), reply_type(command_type)
        if got != want:
            raise TypeError(
                f"the handler of {command_type.__name__} returns {_type_name(got)}, "
                f"the command promises {_type_name(want)}"
            )


@dataclass(frozen=True)
class Halt(Command[None]):
    """Operator stop: the command is zero until resumed."""


@dataclass(frozen=True)
class Halted(Command[bool]):
    """Is the operator stop on?"""


@dataclass(frozen=True)
class Grab(Command[None]):
    """The operator takes the hand: undo an operator stop."""


@dataclass(frozen=True)
class ResetProtectiveStop(Command[None]):
    """Clear a protective stop and an operator stop."""


@dataclass(frozen=True)
class SetParams(Command[ControllerParams]):
    """Apply validated parameters from the next tick on; the parameters in force."""

    params: ControllerParams


@dataclass(frozen=True)
class ZeroBias(Command[EventRecord]):
    """Tare the force-torque sensor (hand released); the ``bias`` event."""


@dataclass(frozen=True)
class LogEvent(Command[EventRecord]):
    """An event of the web side, stamped with the control clock, to every sink."""

    kind: str
    text: str
    level: EventLevel


@dataclass(frozen=True)
class Bias(Command[Array | None]):
    """The bias the supervisor removes, in Σ_S [N, N·m]; None without a supervisor."""


@dataclass(frozen=True)
class MarkWaypoint(Command[WaypointRecord]):
    """Mark the current pose as a waypoint."""

    label: str


@dataclass(frozen=True)
class ToggleGripper(Command[WaypointRecord]):
    """``G``: close the gripper when open, open it when closed; the waypoint carrying it."""

    label: str


@dataclass(frozen=True)
class MarkAction(Command[WaypointRecord]):
    """A waypoint carrying a wait or a set-output action."""

    action: WaypointAction
    label: str


@dataclass(frozen=True)
class SetPartMass(Command[None]):
    """Declare the part's mass [kg]: the payload while the gripper is closed."""

    mass_kg: float


@dataclass(frozen=True)
class RemoveLastWaypoint(Command[int | None]):
    """Withdraw the last standing waypoint; its index (None if there is none)."""


@dataclass(frozen=True)
class Waypoints(Command[list[WaypointRecord]]):
    """The waypoints marked and not withdrawn."""


@dataclass(frozen=True)
class RecentEvents(Command[list[EventRecord]]):
    """The loop's last events."""


@dataclass(frozen=True)
class LastTick(Command[TickRecord | None]):
    """The loop's latest tick (None before the first)."""


@dataclass(frozen=True)
class StartRecording(Command[Path]):
    """Start recording to ``path`` (``NAME.mcap``; written as ``NAME.mcap.part``)."""

    path: Path
    task: str
    note: str


@dataclass(frozen=True)
class StopRecording(Command[Path | None]):
    """Finish the recording; the final path (None if none was running)."""


@dataclass(frozen=True)
class Stats(Command[JitterStats]):
    """The control thread's jitter statistics."""


@dataclass(frozen=True)
class ResetStats(Command[None]):
    """Restart the jitter statistics."""


@dataclass(frozen=True)
class Shutdown(Command[Path | None]):
    """Finish the recording, stop the robot, end the process; the recording's final path."""


# --- drives: something that moves the robot instead of the controller (a program run) ---------


@dataclass(frozen=True)
class StartDrive(Command[DriveState]):
    """Build the drive and start it (its own errors, e.g. an invalid program, come back);
    refused while another drive runs or the robot is in a protective stop."""

    factory: DriveFactory


@dataclass(frozen=True)
class DriveNextStep(Command[DriveState | None]):
    """Single-step: go on with the next step; the drive's state (None: no drive)."""


@dataclass(frozen=True)
class StopDrive(Command[DriveState | None]):
    """Stop the drive now (the robot halts; the controller takes over at rest)."""


@dataclass(frozen=True)
class DriveSpeed(Command[DriveState | None]):
    """Speed override in (0, 1] from the drive's next move on."""

    fraction: float


@dataclass(frozen=True)
class DriveStatus(Command[DriveState | None]):
    """The drive's state (the last one, after it ended), None before the first drive."""


# --- field checks -------------------------------------------------------------------------------


_FIELD_TYPES: dict[str, dict[str, Any]] = {}


def _field_types(command_type: type[Command[Any]]) -> dict[str, Any]:
    """The fields' annotations, resolved once per command."""
    key = f"{command_type.__module__}.{command_type.__qualname__}"
    hints = _FIELD_TYPES.get(key)
    if hints is None:
        hints = {k: _normalise(v) for k, v in typing.get_type_hints(command_type).items()}
        _FIELD_TYPES[key] = hints
    return hints


def _normalise(t: Any) -> Any:
    """``None`` → ``NoneType``; ``Union[a, b]`` → ``a | b`` (one spelling to compare)."""
    if t is None:
        return type(None)
    if get_origin(t) is typing.Union:
        args = tuple(_normalise(a) for a in get_args(t))
        out = args[0]
        for a in args[1:]:
            out = out | a
        return out
    return t


def _conforms(value: object, want: Any) -> bool:
    """``isinstance`` for plain classes and unions of them; other hints are not checked."""
    if isinstance(want, types.UnionType):
        return any(_conforms(value, a) for a in get_args(want))
    if isinstance(want, type) and get_origin(want) is None:
        if want is float:
            return isinstance(value, float | int) and not isinstance(value, bool)
        return isinstance(value, want)
    return True


def _type_name(t: Any) -> str:
    return t.__name__ if isinstance(t, type) and get_origin(t) is None else str(t)
