"""ROS 2 type hashes (REP 2011, ``RIHS01_<sha256>``) of the message definitions a recording embeds.

The hash of a type is the SHA-256 of a JSON text of its *hashable type description*: the
``type_description_interfaces`` representation of the type and of every type it refers to
(transitively), without comments, constants or default values::

    {"type_description": {"type_name": "pkg/msg/T", "fields": [F, ...]},
     "referenced_type_descriptions": [{"type_name": ..., "fields": [...]}, ...]}  # by type_name
    F = {"name": "x", "type": {"type_id": ID, "capacity": N, "string_capacity": M,
                               "nested_type_name": "pkg/msg/U" or ""}}

``ID`` is the ``FieldType`` constant of the base type (nested 1, int8 2 … wstring 18, bounded
string 21, bounded wstring 22), plus 48 for a fixed array ``T[N]`` (capacity N), 96 for a
bounded sequence ``T[<=N]`` (capacity N), 144 for an unbounded sequence ``T[]``. The JSON is
Python's ``json.dumps`` with ``separators=(", ", ": ")`` and keys in the order above
(rosidl_generator_type_description, the generator REP 2011 names). rmw_zenoh puts the hash
into every data key and liveliness token, so a subscriber matches only a publisher whose hash
equals its own; the tests compare ours with ``rosbags``' independent implementation.
"""

from __future__ import annotations

import hashlib
import json
import re
from functools import cache
from typing import Any

from teachapp.errors import RecordingError
from teachapp.recording.msgdefs import fields_of

RIHS01_PREFIX = "RIHS01_"
_NESTED = 1
_FIELD_TYPE_ID: dict[str, int] = {
    "int8": 2, "uint8": 3, "int16": 4, "uint16": 5, "int32": 6, "uint32": 7,
    "int64": 8, "uint64": 9, "float32": 10, "float64": 11, "char": 3, "bool": 15,
    "byte": 16, "string": 17, "wstring": 18,
}  # fmt: skip
"""``.msg`` primitive → FieldType id (``char`` is IDL ``uint8``, ``byte`` is ``octet``)."""
_BOUNDED_STRING_ID = {"string": 21, "wstring": 22}
_ARRAY, _BOUNDED_SEQUENCE, _SEQUENCE = 48, 96, 144
_SUFFIX = re.compile(r"^(?P<base>[^\[]+)(?:\[(?P<bound><=)?(?P<n>\d*)\])?$")
_STRING_BOUND = re.compile(r"^(?P<kind>w?string)<=(?P<n>\d+)$")


def _field_type(type_ref: str, nested: str | None) -> dict[str, Any]:
    """The ``FieldType`` of a ``.msg`` type reference (``float64[6]``, ``string<=8``, …)."""
    m = _SUFFIX.match(type_ref)
    if m is None:
        raise RecordingError(f"cannot parse the field type {type_ref!r}")
    base, n = m["base"], m["n"]
    capacity, offset = 0, 0
    if "[" in type_ref:
        if m["bound"]:
            offset, capacity = _BOUNDED_SEQUENCE, int(n)
        elif n:
            offset, capacity = _ARRAY, int(n)
        else:
            offset = _SEQUENCE
    string_capacity = 0
    if nested is not None:
        type_id = _NESTED
    elif (bounded := _STRING_BOUND.match(base)) is not None:
        type_id, string_capacity = _BOUNDED_STRING_ID[bounded["kind"]], int(bounded["n"])
    elif base in _FIELD_TYPE_ID:
        type_id = _FIELD_TYPE_ID[base]
    else:
        raise RecordingError(f"unknown primitive type {base!r}")
    return {
        "type_id": type_id + offset,
        "capacity": capacity,
        "string_capacity": string_capacity,
        "nested_type_name": nested or "",
    }


def _description(type_name: str) -> dict[str, Any]:
    fields = [
        {"name": f.name, "type": _field_type(f.type_ref, f.nested)} for f in fields_of(type_name)
    ]
    if not fields:  # rosidl gives an empty message this one member
        fields = [
            {"name": "structure_needs_at_least_one_member", "type": _field_type("uint8", None)}
        ]
    return {"type_name": type_name, "fields": fields}


def hashable_type_description(type_name: str) -> dict[str, Any]:
    """The REP 2011 hashable representation of ``type_name`` (``"pkg/msg/Type"``)."""
    seen: set[str] = set()
    order: list[str] = []

    def visit(name: str) -> None:
        for f in fields_of(name):
            if f.nested is not None and f.nested not in seen:
                seen.add(f.nested)
                order.append(f.nested)
                visit(f.nested)

    visit(type_name)
    return {
        "type_description": _description(type_name),
        "referenced_type_descriptions": [_description(n) for n in sorted(order)],
    }


@cache
def type_hash_rihs01(type_name: str) -> str:
    """``RIHS01_`` + the SHA-256 (hex) of the hashable description of ``type_name``."""
    text = json.dumps(
        hashable_type_description(type_name),
        ensure_ascii=True,
        allow_nan=False,
        indent=None,
        separators=(", ", ": "),
        sort_keys=False,
    )
    return RIHS01_PREFIX + hashlib.sha256(text.encode("utf-8")).hexdigest()
