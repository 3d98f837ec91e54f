"""Reading the records of an MCAP file in order, tolerating a truncated end.

:func:`scan` is the one place where bytes of a file become MCAP records for the reader and the
recovery tool: every complete record, in file order (chunks opened, CRCs checked), then a
:class:`ScanEnd` saying whether the file ended properly (footer and closing magic) or where and
why it stopped. A file that is not MCAP at all, or empty, raises :class:`RecordingError`.

It walks the records with ``struct`` (as mcap's ``StreamReader`` does, record by record, but
without parsing the index records, which are rebuilt anyway): a full decode of a long
recording would otherwise spend most of its time in mcap's per-field reads.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import IO, NamedTuple

import lz4.frame
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Footer, McapRecord, Message, Metadata, Schema

from teachapp.errors import RecordingError

MCAP_MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEAD = struct.Struct("<BQ")  # opcode, length
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time


class RawMessage(NamedTuple):
    """A message record of a chunk (the fields of mcap's Message, without its parsing cost)."""

    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


def chunk_records(chunk: Chunk) -> list[Schema | Channel | RawMessage]:
    """The schemas, channels and messages inside a chunk (decompressed, CRC checked).

    Walks the chunk with ``struct`` instead of mcap's per-field stream reads: a full decode
    of a recording spends most of its time here otherwise.
    """
    if chunk.compression == "zstd":
        try:
            data = zstandard.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        except zstandard.ZstdError as exc:
            raise RecordingError(f"corrupt chunk ({exc})") from None
    elif chunk.compression == "":
        data = chunk.data
    elif chunk.compression == "lz4":
        try:
            data = lz4.frame.decompress(chunk.data)
        except RuntimeError as exc:
            raise RecordingError(f"corrupt chunk ({exc})") from None
    else:
        raise RecordingError(f"chunk compression {chunk.compression!r} is not supported")
    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise RecordingError("corrupt chunk (CRC mismatch)")
    out: list[Schema | Channel | RawMessage] = []
    pos, n = 0, len(data)
    head, msg_head = _RECORD_HEAD, _MESSAGE_HEAD
    while pos < n:
        if pos + head.size > n:
            raise RecordingError("corrupt chunk (a record header is cut)")
        opcode, length = head.unpack_from(data, pos)
        pos += head.size
        end = pos + length
        if end > n:
            raise RecordingError("corrupt chunk (a record runs past its end)")
        if opcode == Opcode.MESSAGE:
            if length < msg_head.size:
                raise RecordingError("corrupt chunk (a message record is too short)")
            cid, seq, log_time, publish_time = msg_head.unpack_from(data, pos)
            out.append(
                RawMessage(cid, seq, log_time, publish_time, data[pos + msg_head.size : end])
            )
        elif opcode == Opcode.CHANNEL:
            out.append(Channel.read(ReadDataStream(BytesIO(data[pos:end]))))
        elif opcode == Opcode.SCHEMA:
            out.append(Schema.read(ReadDataStream(BytesIO(data[pos:end]))))
        pos = end
    return out


@dataclass
class ScanEnd:
    """How a scan ended."""

    complete: bool
    """The footer and the closing magic were read: the file was finished cleanly."""
    reason: str = ""
    """Why the scan stopped early ('' when complete)."""
    records: int = 0
    """Complete records read."""


def check_magic(stream: IO[bytes], path: Path) -> None:
    """Raise a clear :class:`RecordingError` for an empty or non-MCAP file."""
    try:
        head = stream.read(len(MCAP_MAGIC))
        stream.seek(0)
    except OSError as exc:  # a special file (/proc/self/mem: EIO), a failing disk
        raise RecordingError(f"cannot read {path}: {exc.strerror}") from None
    if not head:
        raise RecordingError(f"{path} is empty (0 bytes): not a recording")
    if head != MCAP_MAGIC:
        raise RecordingError(f"{path} is not an MCAP file (it does not start with the MCAP magic)")


def open_recording(path: Path) -> IO[bytes]:
    """Open a file for reading, with a :class:`RecordingError` instead of an OSError."""
    path = Path(path)
    if path.is_dir():
        raise RecordingError(f"{path} is a directory, not a recording file")
    try:
        return open(path, "rb")
    except FileNotFoundError:
        raise RecordingError(f"{path} does not exist") from None
    except OSError as exc:
        raise RecordingError(f"cannot open {path}: {exc.strerror}") from None


_SKIPPED = frozenset(
    (
        Opcode.HEADER,
        Opcode.MESSAGE_INDEX,
        Opcode.CHUNK_INDEX,
        Opcode.ATTACHMENT,
        Opcode.ATTACHMENT_INDEX,
        Opcode.STATISTICS,
        Opcode.METADATA_INDEX,
        Opcode.SUMMARY_OFFSET,
        Opcode.DATA_END,
    )
)
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, name length
_MAX_RECORD_BYTES = 1 << 30


class _Truncated(Exception):
    """The file ends inside a record."""


def _parse_chunk(body: bytes) -> Chunk:
    start, end_t, size, crc, n_name = _CHUNK_HEAD.unpack_from(body, 0)
    pos = _CHUNK_HEAD.size
    compression = body[pos : pos + n_name].decode("ascii", "replace")
    pos += n_name
    (n_data,) = struct.unpack_from("<Q", body, pos)
    pos += 8
    if pos + n_data > len(body):
        raise RecordingError("corrupt chunk (its data runs past the record)")
    return Chunk(
        compression=compression,
        data=body[pos : pos + n_data],
        message_end_time=end_t,
        message_start_time=start,
        uncompressed_crc=crc,
        uncompressed_size=size,
    )


def _top_records(stream: IO[bytes], size: int) -> Iterator[McapRecord]:
    """The top-level records after the opening magic, up to and including the footer.

    Index and summary records are skipped unread (the scan rebuilds what it needs).
    """
    head = _RECORD_HEAD
    while True:
        raw = stream.read(head.size)
        if len(raw) < head.size:
            raise _Truncated("the file ends before its footer")
        opcode, length = head.unpack(raw)
        if length > _MAX_RECORD_BYTES:
            raise RecordingError(f"corrupt record (claims {length} bytes)")
        if opcode in _SKIPPED:
            if stream.seek(length, 1) > size:
                raise _Truncated("the file ends in the middle of a record")
            continue
        body = stream.read(length)
        if len(body) < length:
            raise _Truncated("the file ends in the middle of a record")
        if opcode == Opcode.CHUNK:
            yield _parse_chunk(body)
            continue
        data = ReadDataStream(BytesIO(body))
        if opcode == Opcode.SCHEMA:
            yield Schema.read(data)
        elif opcode == Opcode.CHANNEL:
            yield Channel.read(data)
        elif opcode == Opcode.METADATA:
            yield Metadata.read(data)
        elif opcode == Opcode.MESSAGE:
            yield Message.read(data, length)
        elif opcode == Opcode.FOOTER:
            yield Footer.read(data)
            return
        # any other (unknown) record: skipped


def scan(stream: IO[bytes], path: Path, end: ScanEnd) -> Iterator[McapRecord | RawMessage]:
    """Yield every complete schema, channel, metadata and message record of the file, chunks
    opened (their messages as :class:`RawMessage`); fill ``end`` when the scan stops.

    A truncated or corrupt tail (or chunk) stops the scan (``end.complete`` False,
    ``end.reason`` set); the records before it are all yielded. The file is complete when the
    footer and the closing magic were read.
    """
    check_magic(stream, path)
    size = stream.seek(0, 2)
    stream.seek(len(MCAP_MAGIC))
    records = _top_records(stream, size)
    while True:
        try:
            record = next(records)
            inner = chunk_records(record) if isinstance(record, Chunk) else None
        except StopIteration:
            break
        except Exception as exc:
            end.complete = False
            end.reason = _describe(exc)
            return
        end.records += 1
        if inner is not None:
            yield from inner
        else:
            yield record
    if stream.read(len(MCAP_MAGIC)) == MCAP_MAGIC:
        end.complete = True
    else:
        end.complete = False
        end.reason = "the closing magic after the footer is missing"


def _describe(exc: BaseException) -> str:
    name = type(exc).__name__
    text = str(exc).strip()
    if name in ("EndOfFile", "EOFError", "_Truncated") or not text:
        if text and name == "_Truncated":
            return text
        return f"the file ends in the middle of a record ({name})"
    return f"{name}: {text}"
