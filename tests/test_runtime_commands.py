"""The commands to the control process are typed data (:mod:`teachapp.runtime.control_protocol`):
a wrong argument, an unknown command or a handler table that does not match fails at once, with
a message that names what is wrong, before anything crosses the pipe."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from teachapp.control.params import ControllerParams
from teachapp.errors import RobotError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.records import EventLevel, EventRecord, WaypointRecord
from teachapp.runtime import control_host
from teachapp.runtime.control_protocol import (
    COMMANDS,
    Command,
    ControlSpec,
    Halt,
    LogEvent,
    MarkWaypoint,
    SetParams,
    StartRecording,
    check_handlers,
    reply_type,
)
from teachapp.runtime.process import ControlProcess


def test_wrong_argument_fails_when_the_command_is_built() -> None:
    """An argument of the wrong type is a TypeError naming the command, field and value."""
    with pytest.raises(TypeError, match=r"StartRecording\.path must be Path, not str 'a\.mcap'"):
        StartRecording("a.mcap", "", "")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"MarkWaypoint\.label must be str, not int 3"):
        MarkWaypoint(3)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"LogEvent\.level must be EventLevel"):
        LogEvent("operator_lost", "gone", 30)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"SetParams\.params must be ControllerParams"):
        SetParams({"k_spring": 1.0})  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        MarkWaypoint("a", "b")  # type: ignore[call-arg]
    assert MarkWaypoint("above bin").label == "above bin"


def test_unknown_command_is_refused_before_it_is_sent() -> None:
    """A process that was never started still answers a non-command with 'unknown control
    command' (the check comes before any I/O), listing the commands there are."""
    process = ControlProcess(ControlSpec(RobotDescription(), ControllerParams()))
    with pytest.raises(RobotError, match=r"unknown control command 'mark_waypoint'.*MarkWaypoint"):
        process.call("mark_waypoint")  # type: ignore[arg-type]
    with pytest.raises(RobotError, match="not running"):
        process.call(Halt())  # a real command gets as far as the (absent) pipe


def test_the_host_handles_every_command_with_its_reply_type() -> None:
    """The host's table (checked at its import) has one handler per command, and each
    handler's return annotation is the command's reply type."""
    assert set(control_host.HANDLERS) == set(COMMANDS.values())
    check_handlers(control_host.HANDLERS)  # what the import did; raises on any mismatch
    assert reply_type(MarkWaypoint) is WaypointRecord
    assert reply_type(Halt) is type(None)


def test_a_handler_table_that_does_not_match_fails() -> None:
    """A missing handler, a handler that returns another type, or one filed under the wrong
    command is a TypeError that says which."""
    table: dict[type[Command[Any]], Any] = dict(control_host.HANDLERS)
    del table[Halt]
    with pytest.raises(TypeError, match=r"missing \['Halt'\]"):
        check_handlers(table)

    def wrong_reply(host: object, cmd: MarkWaypoint) -> EventRecord:
        raise AssertionError

    table = dict(control_host.HANDLERS)
    table[MarkWaypoint] = wrong_reply
    with pytest.raises(TypeError, match=r"MarkWaypoint returns EventRecord.*WaypointRecord"):
        check_handlers(table)

    table = dict(control_host.HANDLERS)
    table[Halt] = control_host.HANDLERS[MarkWaypoint]
    with pytest.raises(TypeError, match="handler of Halt must take a Halt"):
        check_handlers(table)


def test_two_commands_cannot_share_a_name() -> None:
    """A second command class named like an existing one is refused when it is defined."""
    with pytest.raises(TypeError, match="two control commands named 'Halt'"):

        @dataclass(frozen=True)
        class Halt(Command[None]):
            pass


def test_commands_are_data() -> None:
    """A command is a frozen value: equal by content, hashable, immutable."""
    a = StartRecording(Path("x.mcap"), "pick", "")
    assert a == StartRecording(Path("x.mcap"), "pick", "") and hash(a) == hash(a)
    with pytest.raises(AttributeError):
        a.task = "place"  # type: ignore[misc]
    assert LogEvent("k", "t", EventLevel.WARN).level is EventLevel.WARN
