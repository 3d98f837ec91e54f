"""The recorder against a disk that stalls, fills up or loses the recordings folder.

The disk's faults are injected at the recorder's file boundary (the Python file object of the
``.part``: writes that wait, or fail with ENOSPC as a full disk does) or made for real (the
folder removed while recording); the recorder, its threads and the files are the real ones.
"""

from __future__ import annotations

import errno
import shutil
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from teachapp.control.params import ControllerParams
from teachapp.errors import RecordingError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording import part_file
from teachapp.recording.metadata import META_SUMMARY
from teachapp.recording.part_file import StorageFailure
from teachapp.recording.reader import load_recording
from teachapp.recording.records import WaypointRecord
from teachapp.recording.recover import recover
from teachapp.recording.synthetic import synthetic_tick, synthetic_waypoint
from teachapp.recording.writer import DemoRecorder

DESC = RobotDescription.named()
real_open = open


class FaultyDisk:
    """The ``.part``'s file object with a disk behind it that can stall (writes wait until
    :meth:`resume`) or fill up (:meth:`fill`: the next write gets half its bytes in, then
    ENOSPC; every later one ENOSPC)."""

    def __init__(self, raw: Any) -> None:
        self._raw = raw
        self._go = threading.Event()
        self._go.set()
        self.waiting = threading.Event()
        """A write is waiting for the stalled disk."""
        self._full = False
        self._filling = False

    def stall(self) -> None:
        self._go.clear()

    def resume(self) -> None:
        self._go.set()

    def fill(self) -> None:
        self._filling = True

    def write(self, data: Any) -> int:
        if not self._go.is_set():
            self.waiting.set()
            self._go.wait()
        if self._full:
            raise OSError(errno.ENOSPC, "No space left on device")
        if self._filling:
            self._full = True
            self._raw.write(bytes(data[: len(data) // 2]))
            raise OSError(errno.ENOSPC, "No space left on device")
        return int(self._raw.write(data))

    def __getattr__(self, name: str) -> Any:
        return getattr(self._raw, name)


@pytest.fixture()
def disks(monkeypatch: pytest.MonkeyPatch) -> list[FaultyDisk]:
    """Every ``.part`` opened from now on is written through a :class:`FaultyDisk`."""
    opened: list[FaultyDisk] = []

    def faulty_open(file: Any, mode: str = "r", *args: Any, **kwargs: Any) -> Any:
        f = real_open(file, mode, *args, **kwargs)
        if "w" in mode:
            opened.append(FaultyDisk(f))
            return opened[-1]
        return f

    monkeypatch.setattr(part_file, "open", faulty_open, raising=False)
    return opened


def waypoint(index: int, tick: int, label: str) -> WaypointRecord:
    wp = synthetic_waypoint(index, synthetic_tick(tick).t_ns)
    wp.label = label
    return wp


def wait_for(condition: Any, what: str, timeout_s: float = 30.0) -> None:
    t_end = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > t_end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


def holds_waypoints(part: Path, labels: list[str], scratch: Path) -> bool:
    """A copy of the ``.part`` as it is now recovers to a recording with these waypoints."""
    copy = scratch / f"copy-{time.monotonic_ns()}.mcap.part"
    shutil.copyfile(part, copy)
    try:
        return [w.label for w in load_recording(recover(copy)).waypoints] == labels
    except RecordingError:
        return False


def test_a_stalled_disk_never_holds_up_the_control_thread(
    tmp_path: Path, disks: list[FaultyDisk]
) -> None:
    """A disk that stops answering (the writer thread stuck in a write) while the control
    thread records 3000 ticks with a 100-tick queue: every log_tick returns (none waits for
    the writer), the ticks past the queue are dropped and counted, and once the disk answers
    again the file holds the rest, a ``queue_full`` event with the number lost, and the same
    number in its summary."""
    rec = DemoRecorder.create(
        tmp_path / "stall.mcap", description=DESC, params=ControllerParams(), fsync=False,
        queue_ticks=100, flush_period_s=0.05, blocking=False,
    )  # fmt: skip
    disk = disks[-1]
    n = 0
    disk.stall()
    while not disk.waiting.is_set():  # until the writer thread is stuck in the disk
        rec.log_tick(synthetic_tick(n))
        n += 1
        time.sleep(0.001)
    accepted_before = n - rec.dropped_ticks

    def control_thread() -> None:
        for i in range(n, n + 3000):
            rec.log_tick(synthetic_tick(i))

    producer = threading.Thread(target=control_thread)
    producer.start()
    producer.join(timeout=60.0)
    stuck = producer.is_alive()
    disk.resume()
    producer.join()
    assert not stuck, "log_tick waited for a stalled writer"
    assert rec.dropped_ticks >= 3000 - 100
    dropped = rec.dropped_ticks
    loaded = load_recording(rec.close())
    assert len(loaded.ticks) == n + 3000 - dropped >= accepted_before
    reported = [e for e in loaded.events if e.kind == "queue_full"]
    assert reported and sum(int(e.text.split(": ")[1].split()[0]) for e in reported) == dropped
    assert loaded.metadata[META_SUMMARY]["dropped_ticks"] == str(dropped)


def test_a_full_disk_stops_the_recording_keeps_the_part_and_says_so(
    tmp_path: Path, disks: list[FaultyDisk]
) -> None:
    """The disk fills up (ENOSPC) after two waypoints reached the file: ``on_failure`` is
    called once with the reason, the recorder takes nothing more (log_tick returns at once),
    close() raises a RecordingError naming ``recover``, and the ``.part`` recovers to a file
    with both waypoints and the ticks before them."""
    failures: list[StorageFailure] = []
    told = threading.Event()

    def on_failure(failure: StorageFailure) -> None:
        failures.append(failure)
        told.set()

    rec = DemoRecorder.create(
        tmp_path / "full.mcap", description=DESC, params=ControllerParams(), fsync=False,
        flush_period_s=0.05, blocking=False, on_failure=on_failure,
    )  # fmt: skip
    for i in range(200):
        rec.log_tick(synthetic_tick(i))
    rec.log_waypoint(waypoint(0, 100, "first"))
    rec.log_waypoint(waypoint(1, 199, "second"))
    part = rec.part_path
    wait_for(lambda: holds_waypoints(part, ["first", "second"], tmp_path), "the waypoints")
    disks[-1].fill()
    i = 200
    while not told.wait(0.002):
        rec.log_tick(synthetic_tick(i))
        i += 1
    assert len(failures) == 1 and failures[0].kept
    assert failures[0].reason == "No space left on device"
    assert failures[0].part_path == part and "teachapp recover" in failures[0].text
    assert rec.closed
    queued = rec.queue_length  # what was queued before the failure stays unwritten
    rec.log_tick(synthetic_tick(i))
    rec.log_waypoint(waypoint(2, i, "too late"))
    assert rec.queue_length == queued
    with pytest.raises(RecordingError, match="recover"):
        rec.close()
    recovered = load_recording(recover(part))
    assert [w.label for w in recovered.waypoints] == ["first", "second"]
    assert [t.t_ns for t in recovered.ticks[:200]] == [synthetic_tick(k).t_ns for k in range(200)]


def test_a_vanished_recordings_folder_is_made_again_with_what_was_written(
    tmp_path: Path,
) -> None:
    """The recordings folder is removed while recording (every write still succeeds, into a
    file nobody can open): the recorder notices at its next flush, makes the folder again with
    ``NAME.mcap.part`` holding everything written, and reports a storage failure; the ``.part``
    recovers to the ticks and both waypoints logged before the removal."""
    folder = tmp_path / "recordings"
    told = threading.Event()
    failures: list[StorageFailure] = []

    def on_failure(failure: StorageFailure) -> None:
        failures.append(failure)
        told.set()

    rec = DemoRecorder.create(
        folder / "gone.mcap", description=DESC, params=ControllerParams(), fsync=False,
        flush_period_s=0.05, blocking=False, on_failure=on_failure,
    )  # fmt: skip
    for i in range(300):
        rec.log_tick(synthetic_tick(i))
    rec.log_waypoint(waypoint(0, 10, "first"))
    rec.log_waypoint(waypoint(1, 299, "second"))
    wait_for(lambda: rec.ticks_written == 300 and rec.waypoints_written == 2, "the writer")
    shutil.rmtree(folder)
    assert told.wait(30.0), "the vanished folder was not noticed"
    assert len(failures) == 1 and failures[0].kept
    assert "vanished" in failures[0].reason and str(folder) in failures[0].reason
    with pytest.raises(RecordingError, match="recover"):
        rec.close()
    part = folder / "gone.mcap.part"
    recovered = load_recording(recover(part))
    assert [w.label for w in recovered.waypoints] == ["first", "second"]
    assert [t.t_ns for t in recovered.ticks] == [synthetic_tick(k).t_ns for k in range(300)]
