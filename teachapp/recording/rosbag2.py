"""A rosbag2 ``metadata.yaml`` beside a recording, for tools that open a bag directory.

``ros2 bag play -s mcap FILE.mcap`` and Foxglove open the bare file; some tools (``ros2 bag
info DIR``, rosbags' directory reader) want a bag directory: ``metadata.yaml`` plus the storage
file. :func:`write_rosbag2_metadata` writes one (rosbag2 metadata version 5, the format of ROS 2
Humble, which later versions read; QoS profiles as rosbag2 stores them, one YAML string per
topic) into the recording's directory. One directory holds one bag: a ``metadata.yaml``
there is never overwritten unless ``force`` is set.
"""

from __future__ import annotations

import json
from pathlib import Path

from mcap.reader import make_reader

from teachapp.errors import RecordingError
from teachapp.recording.scan import check_magic, open_recording

ROSBAG2_METADATA_VERSION = 5
METADATA_FILE = "metadata.yaml"


def _q(text: str) -> str:
    """A YAML double-quoted scalar (JSON strings are valid YAML)."""
    return json.dumps(text)


def rosbag2_metadata_yaml(mcap_path: Path) -> str:
    """The text of ``metadata.yaml`` for a finished MCAP file (from its summary)."""
    with open_recording(mcap_path) as stream:
        check_magic(stream, mcap_path)
        try:
            summary = make_reader(stream).get_summary()
        except Exception as exc:
            raise RecordingError(
                f"{mcap_path} has no readable summary ({exc}); run `teachapp recover` first"
            ) from None
    if summary is None or summary.statistics is None:
        raise RecordingError(
            f"{mcap_path} is not finished (no summary); run `teachapp recover` first"
        )
    stats = summary.statistics
    start = stats.message_start_time
    duration = max(stats.message_end_time - start, 0)
    lines = [
        "rosbag2_bagfile_information:",
        f"  version: {ROSBAG2_METADATA_VERSION}",
        "  storage_identifier: mcap",
        "  duration:",
        f"    nanoseconds: {duration}",
        "  starting_time:",
        f"    nanoseconds_since_epoch: {start}",
        f"  message_count: {stats.message_count}",
        "  topics_with_message_count:",
    ]
    for channel in summary.channels.values():
        schema = summary.schemas.get(channel.schema_id)
        lines += [
            "    - topic_metadata:",
            f"        name: {_q(channel.topic)}",
            f"        type: {_q(schema.name if schema else '')}",
            f"        serialization_format: {_q(channel.message_encoding)}",
            f"        offered_qos_profiles: {_q(channel.metadata.get('offered_qos_profiles', ''))}",
            f"      message_count: {stats.channel_message_counts.get(channel.id, 0)}",
        ]
    name = Path(mcap_path).name
    lines += [
        '  compression_format: ""',
        '  compression_mode: ""',
        "  relative_file_paths:",
        f"    - {_q(name)}",
        "  files:",
        f"    - path: {_q(name)}",
        "      starting_time:",
        f"        nanoseconds_since_epoch: {start}",
        "      duration:",
        f"        nanoseconds: {duration}",
        f"      message_count: {stats.message_count}",
    ]
    return "\n".join(lines) + "\n"


def write_rosbag2_metadata(mcap_path: Path, *, force: bool = False) -> Path:
    """Write ``metadata.yaml`` next to ``mcap_path``; returns its path.

    Raises :class:`RecordingError` if the directory already has a ``metadata.yaml`` (unless
    ``force``): move the recording into a directory of its own first.
    """
    mcap_path = Path(mcap_path)
    target = mcap_path.parent / METADATA_FILE
    text = rosbag2_metadata_yaml(mcap_path)
    if target.exists() and not force:
        raise RecordingError(
            f"{target} exists (one bag directory holds one recording); put {mcap_path.name} in a "
            "directory of its own, or pass --force to replace it"
        )
    try:
        target.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise RecordingError(f"cannot write {target}: {exc.strerror}") from None
    return target
