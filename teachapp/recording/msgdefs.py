"""Message definitions as a recording embeds them: the full concatenated ``ros2msg`` text.

rosbag2 (and the MCAP ``ros2`` profile) store, for each schema, the type's own ``.msg`` text
followed by one block per nested type, each block a line of 80 ``=``, a line ``MSG: pkg/Type``
and that type's text, in depth-first order of first use::

    std_msgs/Header header
    string[] name
    ...
    ================================================================================
    MSG: std_msgs/Header
    builtin_interfaces/Time stamp
    ...

Our own types (``teachapp_msgs/msg/ControllerState``, ``Waypoint``, ``WaypointRemoval``) are
``.msg`` files shipped in this package (``recording/msg``); the standard ones are in
:mod:`teachapp.recording.ros_msgdefs`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from teachapp.errors import RecordingError
from teachapp.recording.ros_msgdefs import STANDARD_MSGDEFS

OUR_PACKAGE = "teachapp_msgs"
OUR_TYPES: tuple[str, ...] = ("ControllerState", "Waypoint", "WaypointRemoval")
SEPARATOR = "=" * 80 + "\n"

_PRIMITIVES = frozenset(
    "bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 "
    "string wstring".split()
)
_OUR_MSG_DIR = Path(__file__).with_name("msg")
"""Where the ``.msg`` files of our types are (package data, installed beside this module; read
by path: ``importlib.resources`` adds ≈ 2 ms of imports and look-ups to a recording's start)."""
_ARRAY_SUFFIX = re.compile(r"\[[^\]]*\]$")
_BOUNDED_STRING = re.compile(r"^w?string<=\d+$")


@cache
def own_definition(type_name: str) -> str:
    """The ``.msg`` text of one type (its own fields), e.g. ``"sensor_msgs/msg/JointState"``."""
    if type_name in STANDARD_MSGDEFS:
        return STANDARD_MSGDEFS[type_name]
    pkg, _, short = type_name.partition("/msg/")
    if pkg == OUR_PACKAGE and short in OUR_TYPES:
        return (_OUR_MSG_DIR / f"{short}.msg").read_text(encoding="utf-8")
    raise RecordingError(f"no message definition for {type_name!r}")


def _normalise(type_ref: str, package: str) -> str | None:
    """``pkg/Type`` or ``Type`` (same package) → ``pkg/msg/Type``; None for a primitive."""
    base = _ARRAY_SUFFIX.sub("", type_ref)
    if base in _PRIMITIVES or _BOUNDED_STRING.match(base):
        return None
    if base == "Header":
        return "std_msgs/msg/Header"
    if "/" not in base:
        return f"{package}/msg/{base}"
    parts = base.split("/")
    return f"{parts[0]}/msg/{parts[-1]}"


@dataclass(frozen=True, slots=True)
class MsgField:
    """One field of a ``.msg`` definition (constants are not fields)."""

    name: str
    type_ref: str
    """The type as written: ``"float64[6]"``, ``"Header"``, ``"string<=10"``, ``"Point[]"``."""
    nested: str | None
    """The ``pkg/msg/Type`` of a complex base type, None for a primitive."""


def fields_of(type_name: str) -> list[MsgField]:
    """The fields of one type, in definition order (comments, constants and defaults dropped)."""
    package = type_name.split("/", 1)[0]
    out: list[MsgField] = []
    for raw in own_definition(type_name).splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        type_ref, _, rest = line.partition(" ")
        if "=" in rest:  # a constant
            continue
        name = rest.split()[0]
        out.append(MsgField(name, type_ref, _normalise(type_ref, package)))
    return out


def field_types(type_name: str) -> list[str]:
    """The complex (non-primitive) field types of one type, in field order, as ``pkg/msg/Type``."""
    return [f.nested for f in fields_of(type_name) if f.nested is not None]


@cache
def full_definition(type_name: str) -> str:
    """The concatenated definition of ``type_name`` with every nested type, rosbag2 style."""
    order: list[str] = []
    seen = {type_name}

    def visit(name: str) -> None:
        for dep in field_types(name):
            if dep not in seen:
                seen.add(dep)
                order.append(dep)
                visit(dep)

    visit(type_name)
    blocks = [own_definition(type_name)]
    for dep in order:
        pkg, _, short = dep.partition("/msg/")
        blocks.append(f"{SEPARATOR}MSG: {pkg}/{short}\n{own_definition(dep)}")
    return "".join(block if block.endswith("\n") else block + "\n" for block in blocks)
