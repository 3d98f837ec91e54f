"""RTDE wire format (UR's RTDE guide, protocol version 2): framing, message types, field types.

A packet is ``uint16 size`` (header included) · ``uint8 type`` · payload, big-endian. Used here:

=====  ==========================  =========================================================
type   client → server             server → client
=====  ==========================  =========================================================
``V``  uint16 protocol version     uint8 accepted
``v``  (empty)                     4 × uint32 major, minor, bugfix, build
``O``  double Hz, names "a,b,..."  uint8 recipe id, types "T1,T2,..." (``NOT_FOUND``)
``I``  names "a,b,..."             uint8 recipe id, types (``NOT_FOUND`` / ``IN_USE``)
``S``  (empty)                     uint8 accepted
``P``  (empty)                     uint8 accepted
``U``  uint8 recipe id, fields     uint8 recipe id, fields
=====  ==========================  =========================================================
"""

from __future__ import annotations

import socket
import struct
from collections.abc import Sequence
from dataclasses import dataclass

PORT = 30004
HEADER = struct.Struct(">HB")

MSG_PROTOCOL_VERSION = ord("V")
MSG_CONTROLLER_VERSION = ord("v")
MSG_SETUP_OUTPUTS = ord("O")
MSG_SETUP_INPUTS = ord("I")
MSG_START = ord("S")
MSG_PAUSE = ord("P")
MSG_DATA = ord("U")
MSG_TEXT = ord("M")

# Field type → struct format (big-endian, no header).
TYPE_FORMATS: dict[str, str] = {
    "BOOL": "?",
    "UINT8": "B",
    "UINT32": "I",
    "UINT64": "Q",
    "INT32": "i",
    "DOUBLE": "d",
    "VECTOR3D": "3d",
    "VECTOR6D": "6d",
    "VECTOR6INT32": "6i",
    "VECTOR6UINT32": "6I",
}

_V6 = "VECTOR6D"
OUTPUT_TYPES: dict[str, str] = {
    "timestamp": "DOUBLE",
    "target_q": _V6,
    "target_qd": _V6,
    "target_qdd": _V6,
    "target_current": _V6,
    "target_moment": _V6,
    "actual_q": _V6,
    "actual_qd": _V6,
    "actual_qdd": _V6,
    "actual_current": _V6,
    "actual_current_as_torque": _V6,
    "actual_moment": _V6,
    "joint_control_output": _V6,
    "actual_TCP_pose": _V6,
    "actual_TCP_speed": _V6,
    "actual_TCP_force": _V6,
    "target_TCP_pose": _V6,
    "target_TCP_speed": _V6,
    "actual_digital_input_bits": "UINT64",
    "joint_temperatures": _V6,
    "actual_execution_time": "DOUBLE",
    "robot_mode": "INT32",
    "joint_mode": "VECTOR6INT32",
    "safety_mode": "INT32",
    "safety_status": "INT32",
    "actual_tool_accelerometer": "VECTOR3D",
    "speed_scaling": "DOUBLE",
    "target_speed_fraction": "DOUBLE",
    "actual_momentum": "DOUBLE",
    "actual_main_voltage": "DOUBLE",
    "actual_robot_voltage": "DOUBLE",
    "actual_robot_current": "DOUBLE",
    "actual_joint_voltage": _V6,
    "actual_digital_output_bits": "UINT64",
    "runtime_state": "UINT32",
    "robot_status_bits": "UINT32",
    "safety_status_bits": "UINT32",
    "standard_analog_input0": "DOUBLE",
    "standard_analog_input1": "DOUBLE",
    "standard_analog_output0": "DOUBLE",
    "standard_analog_output1": "DOUBLE",
    "ft_raw_wrench": _V6,
    "payload": "DOUBLE",
    "payload_cog": "VECTOR3D",
    "payload_inertia": _V6,
    "tcp_offset": _V6,
    "output_bit_registers0_to_31": "UINT32",
    "output_bit_registers32_to_63": "UINT32",
    **{f"output_int_register_{i}": "INT32" for i in range(48)},
    **{f"output_double_register_{i}": "DOUBLE" for i in range(48)},
}

INPUT_TYPES: dict[str, str] = {
    "speed_slider_mask": "UINT32",
    "speed_slider_fraction": "DOUBLE",
    "standard_digital_output_mask": "UINT8",
    "standard_digital_output": "UINT8",
    "configurable_digital_output_mask": "UINT8",
    "configurable_digital_output": "UINT8",
    "tool_digital_output_mask": "UINT8",
    "tool_digital_output": "UINT8",
    "standard_analog_output_mask": "UINT8",
    "standard_analog_output_type": "UINT8",
    "standard_analog_output_0": "DOUBLE",
    "standard_analog_output_1": "DOUBLE",
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    "external_force_torque": _V6,
    **{f"input_int_register_{i}": "INT32" for i in range(48)},
    **{f"input_double_register_{i}": "DOUBLE" for i in range(48)},
}


_WIDTHS = {"3d": 3, "6d": 6, "6i": 6, "6I": 6}


class ProtocolError(Exception):
    """The peer sent something that is not RTDE; the connection is closed."""


@dataclass(frozen=True, slots=True)
class Recipe:
    """An output or input recipe: its id, field names and the struct of its data package."""

    recipe_id: int
    names: tuple[str, ...]
    layout: struct.Struct

    @staticmethod
    def build(recipe_id: int, names: Sequence[str], types: dict[str, str]) -> Recipe:
        fmt = ">B" + "".join(TYPE_FORMATS[types[n]] for n in names)
        return Recipe(recipe_id, tuple(names), struct.Struct(fmt))


def pack(msg_type: int, payload: bytes = b"") -> bytes:
    """One RTDE packet."""
    return HEADER.pack(HEADER.size + len(payload), msg_type) + payload


def recv_exact(sock: socket.socket, n: int) -> bytes:
    """Exactly ``n`` bytes, or :class:`ConnectionError` when the peer closed."""
    buf = bytearray()
    while len(buf) < n:
        chunk = sock.recv(n - len(buf))
        if not chunk:
            raise ConnectionError("peer closed the connection")
        buf += chunk
    return bytes(buf)


def recv_packet(sock: socket.socket) -> tuple[int, bytes]:
    """(type, payload) of the next packet."""
    size, msg_type = HEADER.unpack(recv_exact(sock, HEADER.size))
    if size < HEADER.size:
        raise ProtocolError(f"RTDE packet size {size} below the header size")
    return msg_type, recv_exact(sock, size - HEADER.size)


def encode_values(recipe: Recipe, values: dict[str, object]) -> bytes:
    """A data package of ``recipe`` from ``values`` (vectors flattened)."""
    flat: list[object] = [recipe.recipe_id]
    for name in recipe.names:
        v = values[name]
        if isinstance(v, tuple | list):
            flat.extend(v)
        else:
            flat.append(v)
    return recipe.layout.pack(*flat)


def decode_values(recipe: Recipe, types: dict[str, str], payload: bytes) -> dict[str, object]:
    """Field name → value of an input data package (the recipe id byte included in payload)."""
    flat = recipe.layout.unpack(payload)[1:]
    out: dict[str, object] = {}
    i = 0
    for name in recipe.names:
        width = _WIDTHS.get(TYPE_FORMATS[types[name]], 1)
        out[name] = flat[i] if width == 1 else tuple(flat[i : i + width])
        i += width
    return out
