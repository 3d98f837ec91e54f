"""The one exception hierarchy of teachapp.

Every error a user can cause (bad arguments, corrupt files, invalid parameters, faults of the
robot) is a :class:`TeachappError`. The CLI turns it into one readable line on stderr and exit
code 2; anything else is a bug.
"""

from __future__ import annotations


class TeachappError(Exception):
    """Base class of every error teachapp raises on purpose."""


class InvalidInputError(TeachappError, ValueError):
    """An argument, parameter or file content is not valid; the message says what is valid."""


class ModelError(InvalidInputError):
    """A robot model name is unknown or a model file is invalid."""


class RecordingError(TeachappError):
    """A recording cannot be read, written or recovered (corrupt, foreign or truncated file)."""


class LiveError(TeachappError):
    """A live transport cannot start or run (a Zenoh router unreachable, a port taken)."""


class RobotError(TeachappError):
    """The robot backend refused a request or is not in a state to accept it."""


class ProtectiveStopError(RobotError):
    """The robot is in a protective stop; it must be reset before it moves again."""


class SafetyFault(TeachappError):
    """A safety supervisor detected invalid sensor or state data (NaN, out of range, stale)."""
