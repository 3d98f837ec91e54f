"""Batched appends of MCAP Message records into the open chunk of an mcap ``Writer``.

The recorder writes the six messages of a tick at once (:class:`TickAppender`), either as
records packed ready-made (:class:`TickRecordsLayout`, made by
:class:`~teachapp.recording.tick_encoding.TickEncoder`) or as (channel, data) pairs. The file
is byte for byte the one mcap's ``Writer.add_message`` writes, message by message.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import chain
from typing import Any

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import Writer as McapWriter

try:  # the chunk builder of mcap's writer (see TickAppender); its module is not public
    from mcap._chunk_builder import ChunkBuilder
except ImportError:  # pragma: no cover - another mcap
    ChunkBuilder = None  # type: ignore[assignment,misc]

MCAP_OPCODE_MESSAGE = 0x05
"""Opcode of an MCAP Message record."""
MESSAGE_RECORD_HEAD = struct.Struct("<BQH")  # opcode, record length, channel id
MESSAGE_RECORD_FIXED = 2 + 4 + 8 + 8  # [B] record length of a Message without its data
_MESSAGE_HEADER = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, times


@dataclass(frozen=True, slots=True)
class TickRecordsLayout:
    """The layout of the six MCAP Message records of one tick (for one (mode, fault))."""

    packer: struct.Struct
    channels: tuple[int, ...]
    """Channel id of each record."""
    heads: tuple[bytes, ...]
    """opcode, record length and channel of each record."""
    state_consts: tuple[bytes, ...]
    offsets: tuple[int, ...]
    """Start of each record in the packed bytes [B]."""
    sizes: tuple[int, ...]
    """Size of each message (the record's data) [B]."""

    def payloads(self, blob: bytes) -> tuple[bytes, ...]:
        """The messages (the records' data) of packed bytes."""
        head = MESSAGE_RECORD_HEAD.size + 20
        return tuple(
            blob[o + head : o + head + n] for o, n in zip(self.offsets, self.sizes, strict=True)
        )


class _PackedMessageIndex(MessageIndex):
    """mcap's MessageIndex record written with one ``struct.pack`` (same bytes; mcap's own
    writes two calls per message when the chunk closes)."""

    def write(self, stream: RecordBuilder) -> None:
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(len(self.records) * 16)
        stream.write(struct.pack(f"<{2 * len(self.records)}Q", *chain.from_iterable(self.records)))
        stream.finish_record()


class TickAppender:
    """Adds the messages of one tick to an mcap ``Writer`` in one go: what ``add_message``
    does per message (the Message record into the open chunk, the chunk's message index, the
    file statistics, closing a full chunk), for all of them at once.

    The file is byte for byte the one ``add_message`` writes (tests compare them). mcap's
    writer has no public call for this: the appender uses its chunk builder and statistics and
    checks their shape first; with another mcap, or without chunking, :attr:`fast` is False
    and every message goes through ``add_message``. A tick whose messages would cross the chunk
    size also goes message by message (the chunk then closes where mcap closes it).
    :meth:`add_records` takes the records ready-made (:meth:`TickEncoder.encode_records`).
    """

    def __init__(self, writer: McapWriter) -> None:
        self._writer = writer
        chunk = getattr(writer, "_Writer__chunk_builder", None)
        stats = getattr(writer, "_Writer__statistics", None)
        chunk_size = getattr(writer, "_Writer__chunk_size", None)
        finalize = getattr(writer, "_Writer__maybe_finalize_chunk", None)
        self.fast = (
            ChunkBuilder is not None
            and isinstance(chunk, ChunkBuilder)
            and isinstance(getattr(chunk, "record_writer", None), RecordBuilder)
            and isinstance(getattr(chunk, "message_indices", None), dict)
            and isinstance(getattr(chunk, "num_messages", None), int)
            and isinstance(getattr(stats, "channel_message_counts", None), dict)
            and isinstance(getattr(stats, "message_count", None), int)
            and isinstance(chunk_size, int)
            and callable(finalize)
        )
        self._chunk: Any = chunk
        self._stats: Any = stats
        self._chunk_size = chunk_size if isinstance(chunk_size, int) else 0
        self._finalize: Any = finalize

    def add_records(self, t_ns: int, sequence: int, blob: bytes, layout: TickRecordsLayout) -> None:
        """Add the six Message records of :meth:`TickEncoder.encode_records` (``blob``, made
        for this writer's channel ids with ``sequence`` and log time ``t_ns`` [ns])."""
        if self.fast:
            start = self._chunk.count
            limit = self._chunk_size
            for offset in layout.offsets[1:]:
                if start + offset > limit:  # add_message would close the chunk in the tick
                    break
            else:
                offsets = [start + offset for offset in layout.offsets]
                self._append(t_ns, layout.channels, offsets, blob)
                return
        self.add(t_ns, sequence, tuple(zip(layout.channels, layout.payloads(blob), strict=True)))

    def add(self, t_ns: int, sequence: int, messages: Sequence[tuple[int, bytes]]) -> None:
        """Add (channel id, data) messages, all with log and publish time ``t_ns`` [ns]."""
        if self.fast:
            end = self._chunk.count
            parts: list[bytes] = []
            offsets: list[int] = []
            pack = _MESSAGE_HEADER.pack
            for channel, data in messages:
                if end > self._chunk_size:  # add_message would close the chunk here
                    break
                offsets.append(end)
                length = MESSAGE_RECORD_FIXED + len(data)
                parts.append(pack(MCAP_OPCODE_MESSAGE, length, channel, sequence, t_ns, t_ns))
                parts.append(data)
                end += 9 + MESSAGE_RECORD_FIXED + len(data)
            else:
                channels = [channel for channel, _ in messages]
                self._append(t_ns, channels, offsets, b"".join(parts))
                return
        add = self._writer.add_message
        for channel, data in messages:
            add(channel, log_time=t_ns, data=data, publish_time=t_ns, sequence=sequence)
        if self.fast:  # indices mcap opened in a new chunk: write them with one pack too
            indices = self._chunk.message_indices
            for channel, _ in messages:
                index = indices.get(channel)
                if index is not None and type(index) is MessageIndex:
                    indices[channel] = _PackedMessageIndex(index.channel_id, index.records)

    def _append(
        self, t_ns: int, channels: Sequence[int], offsets: Sequence[int], blob: bytes
    ) -> None:
        """Messages of ``channels`` whose records start at ``offsets`` of the chunk: their
        records (``blob``), their index entries, the statistics; the chunk closes if full."""
        chunk, stats = self._chunk, self._stats
        if stats.message_count == 0:
            stats.message_start_time = t_ns
        else:
            stats.message_start_time = min(t_ns, stats.message_start_time)
        stats.message_end_time = max(t_ns, stats.message_end_time)
        if chunk.num_messages == 0:
            chunk.message_start_time = t_ns
        else:
            chunk.message_start_time = min(chunk.message_start_time, t_ns)
        chunk.message_end_time = max(chunk.message_end_time, t_ns)
        counts = stats.channel_message_counts
        indices = chunk.message_indices
        for channel, offset in zip(channels, offsets, strict=True):
            counts[channel] += 1
            index = indices.get(channel)
            if not index:
                index = indices[channel] = _PackedMessageIndex(channel_id=channel, records=[])
            index.records.append((t_ns, offset))
        stats.message_count += len(channels)
        chunk.num_messages += len(channels)
        chunk.record_writer.write(blob)
        self._finalize()
