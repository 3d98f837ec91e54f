"""A small CDR (XCDR1, little endian) serialiser and deserialiser, as ROS 2 uses it.

Layout rules (OMG CDR, the ``cdr`` message encoding of the MCAP ``ros2`` profile):

- a 4-byte encapsulation header ``00 01 00 00`` (CDR_LE), then the payload;
- every primitive is aligned to its own size (1, 2, 4 or 8 bytes) relative to the start of the
  payload, i.e. after the header;
- ``string``: uint32 length including the terminating NUL, the UTF-8 bytes, the NUL;
- ``T[]`` (sequence): uint32 element count, then the elements; ``T[N]`` (array): the N elements.

Only what recordings need is here; the message layouts are in :mod:`teachapp.recording.messages`.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence

from teachapp.errors import RecordingError

ENCAPSULATION_LE = b"\x00\x01\x00\x00"
_HEADER_BYTES = 4

_U32 = struct.Struct("<I")
_I32 = struct.Struct("<i")
_F64 = struct.Struct("<d")
_F32 = struct.Struct("<f")
_ZEROS = bytes(8)

# Runs of fields that the per-tick message templates pack and the fast decoders unpack in one
# call (:mod:`teachapp.recording.tick_encoding`, :mod:`teachapp.recording.messages`).
TIME_STRUCT = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec
BOOL3_STRUCT = struct.Struct("<3?")
F64X4_STRUCT = struct.Struct("<4d")
F64X5_STRUCT = struct.Struct("<5d")
F64X6_STRUCT = struct.Struct("<6d")
F64X7_STRUCT = struct.Struct("<7d")
F64X38_STRUCT = struct.Struct("<38d")


class CdrWriter:
    """Appends CDR-encoded fields to a buffer; :meth:`data` returns the whole message."""

    __slots__ = ("_buf",)

    def __init__(self) -> None:
        self._buf = bytearray(ENCAPSULATION_LE)

    def _align(self, size: int) -> None:
        pad = -(len(self._buf) - _HEADER_BYTES) % size
        if pad:
            self._buf += _ZEROS[:pad]

    def data(self) -> bytes:
        return bytes(self._buf)

    def reserve(self, align: int, size: int) -> int:
        """Align to ``align``, append ``size`` zero bytes; returns their offset in the message.

        Builds a template: the fields written later with ``struct.pack_into`` at that offset.
        """
        self._align(align)
        offset = len(self._buf)
        self._buf += bytes(size)
        return offset

    def bool(self, value: bool) -> None:
        self._buf.append(1 if value else 0)

    def uint8(self, value: int) -> None:
        self._buf.append(value & 0xFF)

    def int32(self, value: int) -> None:
        self._align(4)
        self._buf += _I32.pack(value)

    def uint32(self, value: int) -> None:
        self._align(4)
        self._buf += _U32.pack(value)

    def float32s(self, values: Sequence[float]) -> None:
        """A fixed run of float32 (no count), e.g. a ColorRGBA."""
        self._align(4)
        self._buf += struct.pack(f"<{len(values)}f", *values)

    def float64(self, value: float) -> None:
        self._align(8)
        self._buf += _F64.pack(value)

    def float64s(self, values: Iterable[float]) -> None:
        """A fixed array ``float64[N]`` (no count) or the fields of a flat struct of float64."""
        seq = [float(v) for v in values]
        if seq:
            self._align(8)
            self._buf += struct.pack(f"<{len(seq)}d", *seq)

    def float64_seq(self, values: Sequence[float]) -> None:
        """A sequence ``float64[]``: count, then the elements."""
        self.uint32(len(values))
        self.float64s(values)

    def string(self, value: str) -> None:
        raw = value.encode("utf-8")
        self._align(4)
        self._buf += _U32.pack(len(raw) + 1)
        self._buf += raw
        self._buf.append(0)

    def string_seq(self, values: Sequence[str]) -> None:
        self.uint32(len(values))
        for value in values:
            self.string(value)

    def time(self, t_ns: int) -> None:
        """builtin_interfaces/Time (int32 sec, uint32 nanosec) from nanoseconds."""
        sec, nanosec = divmod(int(t_ns), 1_000_000_000)
        self._align(4)
        self._buf += TIME_STRUCT.pack(sec, nanosec)

    def header(self, t_ns: int, frame_id: str) -> None:
        """std_msgs/Header."""
        self.time(t_ns)
        self.string(frame_id)


class CdrReader:
    """Reads CDR fields in order from one message (raises :class:`RecordingError` on bad data)."""

    __slots__ = ("_data", "_pos")

    def __init__(self, data: bytes) -> None:
        if len(data) < _HEADER_BYTES or data[1] != 0x01:
            raise RecordingError("not a little-endian CDR message (bad encapsulation header)")
        self._data = memoryview(data)
        self._pos = _HEADER_BYTES

    def _align(self, size: int) -> None:
        self._pos += -(self._pos - _HEADER_BYTES) % size

    def _take(self, n: int) -> memoryview:
        end = self._pos + n
        if end > len(self._data):
            raise RecordingError("truncated CDR message")
        view = self._data[self._pos : end]
        self._pos = end
        return view

    def remaining(self) -> int:
        """Bytes left after the fields read so far."""
        return len(self._data) - self._pos

    def bool(self) -> bool:
        return self._take(1)[0] != 0

    def uint8(self) -> int:
        return self._take(1)[0]

    def int32(self) -> int:
        self._align(4)
        return int(_I32.unpack(self._take(4))[0])

    def uint32(self) -> int:
        self._align(4)
        return int(_U32.unpack(self._take(4))[0])

    def float32s(self, n: int) -> tuple[float, ...]:
        self._align(4)
        return struct.unpack(f"<{n}f", self._take(4 * n))

    def float64(self) -> float:
        self._align(8)
        return float(_F64.unpack(self._take(8))[0])

    def float64s(self, n: int) -> tuple[float, ...]:
        if n == 0:
            return ()
        self._align(8)
        return struct.unpack(f"<{n}d", self._take(8 * n))

    def _count(self) -> int:
        n = self.uint32()
        if n > len(self._data):
            raise RecordingError("corrupt CDR message (sequence longer than the message)")
        return n

    def float64_seq(self) -> tuple[float, ...]:
        return self.float64s(self._count())

    def string(self) -> str:
        n = self._count()
        if n == 0:
            return ""
        raw = self._take(n)
        try:
            return bytes(raw[:-1]).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise RecordingError(f"corrupt CDR string: {exc}") from None

    def string_seq(self) -> list[str]:
        return [self.string() for _ in range(self._count())]

    def time(self) -> int:
        self._align(4)
        sec, nanosec = TIME_STRUCT.unpack(self._take(8))
        return int(sec) * 1_000_000_000 + int(nanosec)

    def header(self) -> tuple[int, str]:
        t_ns = self.time()
        return t_ns, self.string()


class CdrLayout:
    """A message whose strings and sequence lengths are fixed, compiled to one ``struct.Struct``.

    Build it like a :class:`CdrWriter` (``writer`` writes the constant fields: frame and joint
    names, counts, zero fields) and call :meth:`slot` where numbers go each time. :meth:`compile`
    turns every run of constant bytes (the encapsulation header and alignment padding included)
    into an ``Ns`` field: the whole message is then one ``Struct.pack(c0, v…, c1, v…, …)`` call,
    with the constants (:attr:`consts`, in order) between the values of each slot.
    """

    __slots__ = ("_slots", "writer")

    def __init__(self) -> None:
        self.writer = CdrWriter()
        self._slots: list[tuple[int, int, str]] = []

    def slot(self, code: str, count: int = 1) -> None:
        """``count`` values of the struct ``code`` (``d``, ``f``, ``?``, ``B``), aligned to their
        size; ``"time"``: a builtin_interfaces/Time (int32 s, uint32 ns, two values)."""
        if code == "time":
            size, align, fmt = 8, 4, "iI"
        else:
            one = struct.calcsize("<" + code)
            size, align, fmt = one * count, one, f"{count}{code}"
        offset = self.writer.reserve(align, size)
        self._slots.append((offset, size, fmt))

    def compile(self) -> tuple[struct.Struct, tuple[bytes, ...]]:
        """(the struct of the whole message, its constant runs in order)."""
        template = self.writer.data()
        fmt = ["<"]
        consts: list[bytes] = []
        pos = 0
        for offset, size, code in self._slots:
            if offset > pos:
                fmt.append(f"{offset - pos}s")
                consts.append(template[pos:offset])
            fmt.append(code)
            pos = offset + size
        if pos < len(template):
            fmt.append(f"{len(template) - pos}s")
            consts.append(template[pos:])
        packer = struct.Struct("".join(fmt))
        if packer.size != len(template):  # cannot happen: the offsets come from the writer
            raise RecordingError("CDR layout does not match its template")
        return packer, tuple(consts)
