"""Fuzz the recording readers: random bytes, truncations and byte flips of a real recording give a
RecordingError (a TeachappError) or a valid result, never another exception.

Readers fuzzed: load_recording (full decode, strict and allow_truncated), recording_info
(summary / scan), and recover (which writes a new file). The seed recording is a real one:
DemoRecorder with synthetic ticks, events and waypoints, small chunks so that a cut lands in
many places.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from teachapp.control.params import ControllerParams
from teachapp.errors import TeachappError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.info import recording_info
from teachapp.recording.reader import load_recording
from teachapp.recording.records import EventLevel, EventRecord
from teachapp.recording.recover import recover
from teachapp.recording.synthetic import synthetic_tick, synthetic_waypoint
from teachapp.recording.writer import DemoRecorder

READERS = {
    "load_recording": load_recording,
    "load_recording(allow_truncated)": lambda path: load_recording(path, allow_truncated=True),
    "recording_info": recording_info,
}


@pytest.fixture(scope="module")
def good_bytes(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    path = tmp_path_factory.mktemp("fuzz-seed") / "seed.mcap"
    with DemoRecorder.create(
        path,
        description=RobotDescription.named(),
        params=ControllerParams(),
        fsync=False,
        chunk_bytes=4 * 1024,
        blocking=True,
    ) as rec:
        for i in range(300):
            rec.log_tick(synthetic_tick(i))
            if i % 50 == 0:
                rec.log_event(EventRecord(i * 2_000_000, EventLevel.INFO, "mode", f"event {i}"))
            if i % 100 == 0:
                rec.log_waypoint(synthetic_waypoint(i // 100, i * 2_000_000))
    return path.read_bytes()


def _only_clear_errors(path: Path) -> None:
    """Every reader either returns or raises a TeachappError with a non-empty message."""
    for name, reader in READERS.items():
        try:
            reader(path)
        except TeachappError as exc:
            assert str(exc).strip(), f"{name} raised an empty message"


_fuzz = settings(
    max_examples=40, suppress_health_check=[HealthCheck.function_scoped_fixture], deadline=None
)


@_fuzz
@given(data=st.binary(max_size=4096), suffix=st.sampled_from([".mcap", ".mcap.part", ".bin"]))
def test_random_bytes(tmp_path: Path, data: bytes, suffix: str) -> None:
    """Random bytes (with or without the MCAP magic prefix) → a clear error, never a crash."""
    path = tmp_path / f"random{suffix}"
    path.write_bytes(data)
    _only_clear_errors(path)
    path.write_bytes(b"\x89MCAP0\r\n" + data)
    _only_clear_errors(path)


@_fuzz
@given(cut=st.floats(0.0, 1.0))
def test_truncations(tmp_path: Path, good_bytes: bytes, cut: float) -> None:
    """A recording cut anywhere → each reader returns or raises a clear error."""
    path = tmp_path / "cut.mcap"
    path.write_bytes(good_bytes[: int(len(good_bytes) * cut)])
    _only_clear_errors(path)


@_fuzz
@given(flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)), min_size=1, max_size=8))
def test_byte_flips(tmp_path: Path, good_bytes: bytes, flips: list[tuple[float, int]]) -> None:
    """Up to 8 corrupted bytes anywhere in a good recording → returns or a clear error."""
    data = bytearray(good_bytes)
    for where, mask in flips:
        i = min(int(where * len(data)), len(data) - 1)
        data[i] ^= mask
    path = tmp_path / "flipped.mcap"
    path.write_bytes(bytes(data))
    _only_clear_errors(path)


@settings(
    max_examples=20, suppress_health_check=[HealthCheck.function_scoped_fixture], deadline=None
)
@given(cut=st.floats(0.05, 1.0), flip=st.one_of(st.none(), st.floats(0.0, 1.0)))
def test_recover_gives_a_readable_file_or_a_clear_error(
    tmp_path_factory: pytest.TempPathFactory, good_bytes: bytes, cut: float, flip: float | None
) -> None:
    """recover() of a cut (and maybe corrupted) recording either raises a clear error or writes
    a file that load_recording reads without error, never more ticks than the original."""
    directory = tmp_path_factory.mktemp("recover")
    data = bytearray(good_bytes[: int(len(good_bytes) * cut)])
    if flip is not None and data:
        data[min(int(flip * len(data)), len(data) - 1)] ^= 0x5A
    part = directory / "demo.mcap.part"
    part.write_bytes(bytes(data))
    try:
        out = recover(part)
    except TeachappError as exc:
        assert str(exc).strip()
        return
    rec = load_recording(out)
    assert len(rec.ticks) <= 300
