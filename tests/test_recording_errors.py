"""Bad inputs: empty, non-MCAP, foreign, corrupt and truncated files give a RecordingError with a
clear message (and exit code 2 with one line from the CLI), never a traceback."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.writer import Writer as McapWriter

from teachapp.cli.main import main
from teachapp.control.params import ControllerParams
from teachapp.errors import RecordingError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.info import recording_info
from teachapp.recording.reader import load_recording
from teachapp.recording.recover import recover
from teachapp.recording.synthetic import synthetic_tick
from teachapp.recording.writer import DemoRecorder


@pytest.fixture(scope="module")
def good_bytes(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    path = tmp_path_factory.mktemp("good") / "good.mcap"
    with DemoRecorder.create(
        path,
        description=RobotDescription.named(),
        params=ControllerParams(),
        fsync=False,
        chunk_bytes=8 * 1024,
    ) as rec:
        for i in range(600):
            rec.log_tick(synthetic_tick(i))
    return path.read_bytes()


def _foreign_mcap() -> bytes:
    buf = io.BytesIO()
    w = McapWriter(buf)
    w.start(profile="", library="someone-else")
    schema = w.register_schema("Foo", "jsonschema", b"{}")
    channel = w.register_channel("/camera", "json", schema)
    w.add_message(channel, log_time=1, data=b'{"a": 1}', publish_time=1)
    w.finish()
    return buf.getvalue()


CASES = {
    "empty": (lambda good: b"", "empty"),
    "text": (lambda good: b"hello, this is not a recording\n" * 10, "not an MCAP file"),
    "magic_only": (lambda good: good[:8], "truncated"),
    "foreign": (lambda good: _foreign_mcap(), "not a teachapp recording"),
    "truncated": (lambda good: good[: len(good) // 2], "truncated"),
    "garbage_after_magic": (lambda good: good[:8] + bytes(range(256)) * 4, "truncated or corrupt"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_files_raise_recording_error(tmp_path: Path, good_bytes: bytes, case: str) -> None:
    """load_recording and recording_info raise RecordingError naming the problem."""
    make, expected = CASES[case]
    path = tmp_path / f"{case}.mcap"
    path.write_bytes(make(good_bytes))
    with pytest.raises(RecordingError, match=expected):
        load_recording(path)
    if case != "truncated":  # info scans a truncated file and reports it unfinished
        with pytest.raises(RecordingError):
            recording_info(path)


def test_missing_file_and_directory(tmp_path: Path) -> None:
    """A missing path or a directory is a RecordingError that says so."""
    with pytest.raises(RecordingError, match="does not exist"):
        load_recording(tmp_path / "nope.mcap")
    with pytest.raises(RecordingError, match="directory"):
        load_recording(tmp_path)


def test_corrupt_chunk_is_detected(tmp_path: Path, good_bytes: bytes) -> None:
    """Flipping bytes inside a chunk fails its CRC (or its decompression): RecordingError."""
    data = bytearray(good_bytes)
    middle = len(data) // 2
    for k in range(64):
        data[middle + k] ^= 0xFF
    path = tmp_path / "flipped.mcap"
    path.write_bytes(bytes(data))
    with pytest.raises(RecordingError):
        load_recording(path)


@settings(max_examples=25, deadline=None)
@given(cut=st.floats(0.0, 1.0), flips=st.lists(st.integers(0, 10**9), max_size=4))
def test_any_damage_is_a_recording_error_or_a_clean_read(
    tmp_path_factory: pytest.TempPathFactory, good_bytes: bytes, cut: float, flips: list[int]
) -> None:
    """Whatever is cut or flipped: reading succeeds or raises RecordingError, nothing else."""
    data = bytearray(good_bytes[: int(len(good_bytes) * cut)])
    for f in flips:
        if data:
            data[f % len(data)] ^= 0x5A
    path = tmp_path_factory.mktemp("dmg") / "x.mcap"
    path.write_bytes(bytes(data))
    for fn in (load_recording, recording_info, recover):
        try:
            fn(path)
        except RecordingError:
            pass


@pytest.mark.parametrize("command", ["info", "export"])
def test_cli_exits_2_with_one_line(tmp_path: Path, command: str) -> None:
    """`teachapp info|export` on a non-MCAP file: exit code 2, one line on stderr, no traceback."""
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    args = [command, str(bad)] + (["--format", "json"] if command == "export" else [])
    result = subprocess.run(
        [sys.executable, "-m", "teachapp", *args], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "not an MCAP file" in lines[0]
    assert main([command, str(tmp_path / "missing.mcap"), *args[2:]]) == 2
