"""``teachapp serve`` when the recordings' storage fails mid-session: it does not exit.

A real teaching server (viser on a loopback port, the control process at 500 Hz, the simulated
robot pulled by the hand) records while its recordings folder is removed, or while the disk
fills up (ENOSPC, injected in the control process at the recording's file object). Each time:
the robot is halted (it holds still although the hand pulls again), the page is told, the
``.part`` recovers to a recording with the waypoints marked before the fault, and a second
recording works.
"""

from __future__ import annotations

import errno
import functools
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from webapp_helpers import FakeClient, tick_after, wait_ticks

from teachapp.errors import RecordingError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.reader import load_recording
from teachapp.recording.recover import recover
from teachapp.robot.sim import SimulatedChimera
from teachapp.safety.access import AccessToken
from teachapp.webapp.serve import TeachServer, start_teach_server

TOKEN = "storage-token"
PAGE = 7


class FillingDisk:
    """The recording's file object on a disk that fills up once ``trigger`` exists: that
    write gets half its bytes in, then ENOSPC; every later one ENOSPC."""

    def __init__(self, raw: Any, trigger: Path) -> None:
        self._raw = raw
        self._trigger = trigger
        self._full = False

    def write(self, data: Any) -> int:
        if self._full:
            raise OSError(errno.ENOSPC, "No space left on device")
        if self._trigger.exists():
            self._full = True
            self._raw.write(bytes(data[: len(data) // 2]))
            raise OSError(errno.ENOSPC, "No space left on device")
        return int(self._raw.write(data))

    def __getattr__(self, name: str) -> Any:
        return getattr(self._raw, name)


def robot_with_a_filling_disk(trigger: Path, desc: RobotDescription) -> SimulatedChimera:
    """The backend factory (runs in the control process): the simulated robot, and every
    recording file opened from then on is a :class:`FillingDisk`."""
    from teachapp.recording import part_file

    def small_disk_open(file: Any, mode: str = "r", *args: Any, **kwargs: Any) -> Any:
        f = open(file, mode, *args, **kwargs)
        return FillingDisk(f, trigger) if "w" in mode else f

    part_file.open = small_disk_open  # type: ignore[attr-defined]
    return SimulatedChimera(desc)


def wait_for(condition: Any, what: str, timeout_s: float = 30.0) -> None:
    t_end = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > t_end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def holds_waypoints(part: Path, labels: list[str], scratch: Path) -> bool:
    """A copy of the ``.part`` as it is now recovers to a recording with these waypoints."""
    copy = scratch / f"copy-{time.monotonic_ns()}.mcap.part"
    try:
        shutil.copyfile(part, copy)
        return [w.label for w in load_recording(recover(copy)).waypoints] == labels
    except (OSError, RecordingError):
        return False


def pull(ts: TeachServer, dy_m: float = 0.05) -> None:
    """The hand pulls the tool ``dy_m`` sideways from where it is."""
    tick = ts.session.last_tick()
    target = np.array(tick.tcp_position_world_m) + np.array([0.0, dy_m, 0.0])
    ts.session.set_hand_target(target, np.array(tick.tcp_quat_world_xyzw))


def record_then_fail(
    ts: TeachServer, page: FakeClient, scratch: Path, fault: Any
) -> tuple[Path, Any]:
    """Record with two waypoints while the hand pulls, wait until they are in the ``.part``,
    cause ``fault()``; returns (the .part, the recording_failed event) once the page was told."""
    assert ts.app.take_control(PAGE, TOKEN, page)
    path = ts.session.start_recording("faulty")
    part = path.with_name(path.name + ".part")
    wait_ticks(ts, 50)
    ts.session.mark_waypoint("first")
    pull(ts)
    wait_ticks(ts, 100)
    moving = tick_after(ts)
    assert float(np.max(np.abs(moving.qd_rad_s))) > 1e-3  # the robot follows the hand
    ts.session.mark_waypoint("second")
    wait_for(lambda: holds_waypoints(part, ["first", "second"], scratch), "the waypoints")
    fault()
    wait_for(lambda: "Recording stopped" in page.toasts, "the page to be told")
    events = [e for e in ts.session.recent_events if e.kind == "recording_failed"]
    assert len(events) == 1
    return part, events[0]


def assert_halted_and_recording_again(ts: TeachServer, part_name: str) -> None:
    """The hand pulls again without grabbing: the robot stays halted (zero speed, base and
    joints) although the measured force is not zero; the server records again."""
    assert ts.session.recording_path is None
    assert ts.session.halted
    pull(ts, 0.08)
    wait_ticks(ts, 50)
    path = ts.session.start_recording("after the fault")
    assert path.name != part_name
    wait_ticks(ts, 100)
    final = ts.session.stop_recording()
    assert final is not None
    after = load_recording(final)
    assert len(after.ticks) > 50
    assert max(float(np.linalg.norm(t.wrench_ext_base[:3])) for t in after.ticks) > 1.0
    for t in after.ticks:
        assert float(np.max(np.abs(t.qd_rad_s))) == 0.0
        assert float(np.max(np.abs(t.base_twist_base))) == 0.0


@pytest.fixture()
def page() -> FakeClient:
    return FakeClient(PAGE)


def serve(
    rec_dir: Path, page: FakeClient, monkeypatch: pytest.MonkeyPatch, factory: Any = None
) -> TeachServer:
    ts = start_teach_server(
        port=0, recordings_dir=rec_dir, token=AccessToken(TOKEN), backend_factory=factory
    )
    monkeypatch.setattr(ts.server, "get_clients", lambda: {PAGE: page})  # the open page
    return ts


def test_serve_survives_a_vanished_recordings_folder(
    tmp_path: Path, page: FakeClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The recordings folder is removed mid-recording: the robot halts, the page gets a
    "Recording stopped" notice naming the ``.part`` and ``teachapp recover``, the folder is
    made again with the ``.part``, which recovers with both waypoints; the server records
    again."""
    rec_dir = tmp_path / "recordings"
    ts = serve(rec_dir, page, monkeypatch)
    try:
        part, event = record_then_fail(ts, page, tmp_path, lambda: shutil.rmtree(rec_dir))
        body = page.toast_bodies[page.toasts.index("Recording stopped")]
        assert "vanished" in body and part.name in body and "teachapp recover" in body
        assert event.text == body
        assert_halted_and_recording_again(ts, part.name)
        assert ts.session.error is None
    finally:
        ts.close()
    recovered = load_recording(recover(part))
    assert [w.label for w in recovered.waypoints] == ["first", "second"]


def test_serve_survives_a_full_disk(
    tmp_path: Path, page: FakeClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The disk fills up (ENOSPC) mid-recording: the robot halts, the page is told "No space
    left on device" and where the ``.part`` is, which recovers with both waypoints; once
    there is room again the server records again."""
    trigger = tmp_path / "disk-full"
    factory = functools.partial(robot_with_a_filling_disk, trigger)
    rec_dir = tmp_path / "recordings"
    ts = serve(rec_dir, page, monkeypatch, factory)
    try:
        part, event = record_then_fail(ts, page, tmp_path, trigger.touch)
        assert "No space left on device" in event.text and part.name in event.text
        trigger.unlink()  # room again
        assert_halted_and_recording_again(ts, part.name)
        assert ts.session.error is None
    finally:
        ts.close()
    recovered = load_recording(recover(part))
    assert [w.label for w in recovered.waypoints] == ["first", "second"]
