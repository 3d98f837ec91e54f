"""Recovery: a ``.part`` left by a crash, or a truncated file, becomes a finished recording.

The recorder closes a chunk and flushes at least twice a second, so a killed process leaves a
``NAME.mcap.part`` whose every complete record is valid. :func:`recover` copies them (schemas,
channels, metadata, messages — decoded from their chunks, re-chunked) into a new, finished file
with summary and index, adds a ``teachapp.summary`` record (``clean_close`` false,
``recovered`` true) and a ``recording`` event, and checks that the result reads back.

Names: ``NAME.mcap.part`` → ``NAME.mcap``; a truncated ``NAME.mcap`` → ``NAME.recovered.mcap``;
never overwriting (``-1``, ``-2`` … if taken). The ``.part`` is removed after a verified recovery
unless ``keep_part`` is set; a truncated ``.mcap`` is always kept.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from teachapp import __version__
from teachapp.errors import RecordingError
from teachapp.recording import messages as msg
from teachapp.recording.metadata import META_SUMMARY
from teachapp.recording.paths import PART_SUFFIX, SUFFIX, unique_path
from teachapp.recording.records import EventLevel, EventRecord
from teachapp.recording.scan import RawMessage, ScanEnd, open_recording, scan
from teachapp.recording.topics import PROFILE, TOPIC_EVENTS, TOPIC_STATE
from teachapp.recording.writer import DEFAULT_CHUNK_BYTES


def recovered_path_for(path: Path) -> Path:
    """Where :func:`recover` writes: a free name next to ``path``."""
    name = path.name
    if name.endswith(PART_SUFFIX):
        stem = name[: -len(PART_SUFFIX)]
        own = path.with_name(stem + SUFFIX)
        if not own.exists() and not own.is_symlink():  # its own .part is the file recovered
            return own
    elif name.endswith(SUFFIX):
        stem = name[: -len(SUFFIX)] + ".recovered"
    else:
        stem = name + ".recovered"
    return unique_path(path.parent, stem)


def recover(path: Path, *, out: Path | None = None, keep_part: bool = False) -> Path:
    """Write a finished copy of every complete record of ``path``; returns the new file.

    Raises :class:`RecordingError` if ``path`` is not MCAP, holds no message, or ``out`` exists.
    A file that is already complete is copied too (re-indexed); nothing is ever overwritten.
    """
    path = Path(path)
    target = Path(out) if out is not None else recovered_path_for(path)
    if target.exists():
        raise RecordingError(f"{target} exists; recovery never overwrites a file")
    tmp = target.with_name(target.name + ".recovering")
    end = ScanEnd(complete=False)
    copied = 0
    modes: dict[str, None] = {}
    last_t = 0
    first_t: int | None = None
    try:
        out_stream = open(tmp, "xb")
    except OSError as exc:
        raise RecordingError(f"cannot create {tmp}: {exc.strerror}") from None
    try:
        writer = McapWriter(
            out_stream, chunk_size=DEFAULT_CHUNK_BYTES, compression=CompressionType.ZSTD
        )
        writer.start(profile=PROFILE, library=f"teachapp/{__version__} recover")
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        channel_topics: dict[int, str] = {}
        event_channel: int | None = None
        with open_recording(path) as stream:
            for record in scan(stream, path, end):
                if isinstance(record, Schema):
                    if record.id not in schema_ids:
                        schema_ids[record.id] = writer.register_schema(
                            record.name, record.encoding, record.data
                        )
                elif isinstance(record, Channel):
                    if record.id not in channel_ids:
                        channel_ids[record.id] = writer.register_channel(
                            record.topic,
                            record.message_encoding,
                            schema_ids.get(record.schema_id, 0),
                            dict(record.metadata),
                        )
                        channel_topics[record.id] = record.topic
                        if record.topic == TOPIC_EVENTS:
                            event_channel = channel_ids[record.id]
                elif isinstance(record, Message | RawMessage):
                    new_id = channel_ids.get(record.channel_id)
                    if new_id is None:
                        continue
                    writer.add_message(
                        new_id,
                        log_time=record.log_time,
                        data=record.data,
                        publish_time=record.publish_time,
                        sequence=record.sequence,
                    )
                    copied += 1
                    last_t = max(last_t, record.log_time)
                    first_t = record.log_time if first_t is None else min(first_t, record.log_time)
                    if channel_topics[record.channel_id] == TOPIC_STATE:
                        try:
                            modes.setdefault(msg.decode_controller_mode(record.data)[1], None)
                        except RecordingError:
                            pass
                elif isinstance(record, Metadata):
                    if record.name != META_SUMMARY:
                        writer.add_metadata(record.name, dict(record.metadata))
        if copied == 0:
            raise RecordingError(
                f"{path} holds no complete message to recover ({end.reason or 'no data'})"
            )
        if event_channel is not None:
            text = f"recording recovered from {path.name}: {copied} messages" + (
                "" if end.complete else f"; the rest was lost ({end.reason})"
            )
            writer.add_message(
                event_channel,
                log_time=last_t,
                data=msg.encode_log(EventRecord(last_t, EventLevel.WARN, "recording", text)),
                publish_time=last_t,
            )
        writer.add_metadata(
            META_SUMMARY,
            {
                "clean_close": "true" if end.complete else "false",
                "recovered": "true",
                "recovered_from": path.name,
                "messages": str(copied),
                "first_t_ns": str(first_t or 0),
                "last_t_ns": str(last_t),
                "modes_visited": json.dumps(list(modes)),
                "lost_tail": end.reason,
            },
        )
        writer.finish()
        out_stream.flush()
        os.fsync(out_stream.fileno())
    except BaseException:
        out_stream.close()
        tmp.unlink(missing_ok=True)
        raise
    out_stream.close()
    try:
        os.link(tmp, target)
    except FileExistsError:
        tmp.unlink(missing_ok=True)
        raise RecordingError(
            f"{target} appeared while recovering; nothing was overwritten"
        ) from None
    except OSError:
        os.replace(tmp, target)
    else:
        tmp.unlink()
    _verify(target, copied + (1 if event_channel is not None else 0))
    if path.name.endswith(PART_SUFFIX) and not keep_part:
        path.unlink()
    return target


def _verify(target: Path, expected_messages: int) -> None:
    """The recovered file is a finished MCAP with a summary that counts every message."""
    try:
        with open(target, "rb") as stream:
            summary = make_reader(stream).get_summary()
    except Exception as exc:
        raise RecordingError(f"the recovered file {target} does not read back: {exc}") from None
    if summary is None or summary.statistics is None:
        raise RecordingError(f"the recovered file {target} has no summary")
    if summary.statistics.message_count != expected_messages:
        raise RecordingError(
            f"the recovered file {target} holds {summary.statistics.message_count} messages, "
            f"expected {expected_messages}"
        )
