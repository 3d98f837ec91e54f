"""Reading only a few channels of a finished MCAP file through its message indexes.

Each chunk of a finished file is followed by one MessageIndex record per channel it holds
(log time and offset of every message of that channel inside the uncompressed chunk), and the
summary's ChunkIndex records point at them. For the sparse topics (events, waypoints) this
reads the index of the chunks that hold them, decompresses those chunks and slices the
messages out, instead of parsing every record of every chunk: ``teachapp info`` stays fast on
long recordings however many ticks they hold.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Iterator
from typing import IO

import lz4.frame
import zstandard
from mcap.opcode import Opcode
from mcap.summary import Summary

from teachapp.errors import RecordingError

_RECORD_HEAD = struct.Struct("<BQ")  # opcode, length
_INDEX_HEAD = struct.Struct("<HI")  # channel id, length of the entries [B]
_CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed size, crc
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time


def _read_exact(stream: IO[bytes], offset: int, n: int) -> bytes:
    stream.seek(offset)
    data = stream.read(n)
    if len(data) != n:
        raise RecordingError("the file ends inside an indexed record (truncated?)")
    return data


def _message_offsets(stream: IO[bytes], offset: int, channel_id: int) -> list[tuple[int, int]]:
    opcode, length = _RECORD_HEAD.unpack(_read_exact(stream, offset, _RECORD_HEAD.size))
    if opcode != Opcode.MESSAGE_INDEX:
        raise RecordingError("corrupt message index (wrong record type)")
    body = _read_exact(stream, offset + _RECORD_HEAD.size, length)
    cid, n_bytes = _INDEX_HEAD.unpack_from(body)
    if cid != channel_id or n_bytes > len(body) - _INDEX_HEAD.size:
        raise RecordingError("corrupt message index (channel or length)")
    entries = struct.unpack_from(f"<{n_bytes // 8}Q", body, _INDEX_HEAD.size)
    return list(zip(entries[0::2], entries[1::2], strict=True))


def _chunk_data(stream: IO[bytes], offset: int, length: int) -> bytes:
    raw = _read_exact(stream, offset, length)
    opcode, _ = _RECORD_HEAD.unpack_from(raw)
    if opcode != Opcode.CHUNK:
        raise RecordingError("corrupt chunk index (not pointing at a chunk)")
    pos = _RECORD_HEAD.size
    _, _, size, _ = _CHUNK_HEAD.unpack_from(raw, pos)
    pos += _CHUNK_HEAD.size
    (n_name,) = struct.unpack_from("<I", raw, pos)
    compression = raw[pos + 4 : pos + 4 + n_name].decode("ascii", "replace")
    pos += 4 + n_name
    (n_data,) = struct.unpack_from("<Q", raw, pos)
    data = raw[pos + 8 : pos + 8 + n_data]
    if compression == "":
        return data
    if compression == "zstd":
        try:
            return zstandard.decompress(data, max_output_size=size)
        except zstandard.ZstdError as exc:
            raise RecordingError(f"corrupt chunk ({exc})") from None
    if compression == "lz4":
        try:
            return bytes(lz4.frame.decompress(data))
        except RuntimeError as exc:
            raise RecordingError(f"corrupt chunk ({exc})") from None
    raise RecordingError(f"chunk compression {compression!r} is not supported here")


def iter_indexed_messages(
    stream: IO[bytes], summary: Summary, channel_ids: Iterable[int]
) -> Iterator[tuple[int, int, int, bytes]]:
    """(channel id, log time [ns], sequence, data) of the given channels, in log-time order."""
    wanted = set(channel_ids)
    found: list[tuple[int, int, int, bytes]] = []
    for chunk in summary.chunk_indexes:
        offsets = [(cid, off) for cid, off in chunk.message_index_offsets.items() if cid in wanted]
        if not offsets:
            continue
        entries = [
            (t, pos, cid) for cid, off in offsets for t, pos in _message_offsets(stream, off, cid)
        ]
        data = _chunk_data(stream, chunk.chunk_start_offset, chunk.chunk_length)
        for _, pos, cid in entries:
            opcode, length = _RECORD_HEAD.unpack_from(data, pos)
            if opcode != Opcode.MESSAGE or pos + _RECORD_HEAD.size + length > len(data):
                raise RecordingError("corrupt message index (offset not at a message)")
            start = pos + _RECORD_HEAD.size
            channel, sequence, log_time, _ = _MESSAGE_HEAD.unpack_from(data, start)
            if channel != cid:
                raise RecordingError("corrupt message index (message of another channel)")
            found.append(
                (channel, log_time, sequence, data[start + _MESSAGE_HEAD.size : start + length])
            )
    found.sort(key=lambda m: m[1])
    return iter(found)
