"""``serve`` with a UR on a MiR: the whole stack (control process, UR backend with the MiR base)
on both emulators, through the real ur_rtde and roslibpy clients.

The emulators are test doubles with their own rules (docs/hardware.md, docs/hardware-mir.md):
the MiR emulator moves only in ManualControl and its ``--inject EVENT@T`` counts from its first
client; the UR emulator's hand wrench window counts from its own start.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from teachapp.errors import RobotError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.reader import load_recording
from teachapp.recording.records import TickRecord
from teachapp.robot.ur.backend import ur_mir_backend
from teachapp.robot.ur.setup import URSetup
from teachapp.webapp.serve import TeachServer, start_teach_server
from tests.test_robot_mir import Emulator as MirEmulator
from tests.test_robot_mir import Observer as MirObserver
from tests.ur_emulator_helpers import REPO, ur_emulator

# Robot emulators and control loops with real-time deadlines (the UR's 40 ms watchdog): `make
# test` runs these modules alone, one test at a time, after the parallel phase.
pytestmark = pytest.mark.realtime

ENV = {**os.environ, "PYTHONPATH": str(REPO)}


NOTICE = "UR on MiR · enabling input: none (a test)"


def _serve(ur_host: str, mir_port: int, tmp_path: Path) -> TeachServer:
    return start_teach_server(
        desc=RobotDescription.named("ur10e"),
        port=0,
        recordings_dir=tmp_path,
        token=None,
        backend_factory=partial(ur_mir_backend, URSetup(host=ur_host), "127.0.0.1", mir_port),
        robot_notice=NOTICE,
    )


def _wait_tick(ts: TeachServer, done: Callable[[TickRecord], bool], timeout_s: float) -> TickRecord:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            tick = ts.session.last_tick()
        except RobotError as exc:  # the control process answers late while ur_rtde blocks
            assert time.monotonic() < deadline, f"timed out; the last call said: {exc}"
            time.sleep(0.05)
            continue
        if tick is not None and done(tick):
            return tick
        assert time.monotonic() < deadline, f"timed out; last tick {tick}"
        time.sleep(0.05)


def _stop_texts(ts: TeachServer) -> list[str]:
    return [e.text for e in ts.session.recent_events if e.kind == "protective_stop"]


def _stop_texts_once_stopped(ts: TeachServer, timeout_s: float = 30.0) -> list[str]:
    """The protective-stop texts once the stop's event reached this process (events travel on
    their own path from the control process: the stopped tick may arrive first)."""
    deadline = time.monotonic() + timeout_s
    while not (texts := _stop_texts(ts)):
        assert time.monotonic() < deadline, "no protective_stop event arrived"
        time.sleep(0.02)
    return texts


def test_pull_beyond_r_o_drives_the_base_and_a_base_pause_halts_both(tmp_path: Path) -> None:
    """A 40 N pull on the tool away from the base (UR emulator: Σ_M −x from 2 s after its
    control script started) takes the EE beyond r_o: MiR-Mode, and the MiR emulator's odometry
    moves (the base is driven over rosbridge). When the MiR leaves ManualControl (injected
    Pause), arm and base halt, the page's event names the base, P is refused while the base is
    paused, nothing resumes; the recording holds the stop with its condition."""
    mir = MirEmulator("--inject", "pause@9")
    try:
        with ur_emulator("--clock", "program", "--hand-wrench=-40,0,0,0,0,0@2-60") as emu:
            ts = _serve(emu.host, mir.port, tmp_path)
            saved = None
            try:
                first = ts.session.last_tick()
                assert first is not None and not first.protective_stop
                try:
                    ts.session.start_recording("pull")
                except RobotError:  # answered late on a loaded machine: it starts all the same
                    pass
                pose0 = np.array(first.base_pose_world)
                tick = _wait_tick(
                    ts,
                    lambda t: (
                        np.linalg.norm(np.array(t.base_pose_world)[:2] - pose0[:2]) > 0.02
                        or t.protective_stop
                    ),
                    30.0,
                )
                assert not tick.protective_stop, _stop_texts(ts)
                assert tick.r_m > 0.8 - 0.05 and tick.mode != "ur"
                tick = _wait_tick(ts, lambda t: t.protective_stop, 20.0)
                texts = _stop_texts_once_stopped(ts)
                assert "base is not ready" in texts[-1] and "Pause" in texts[-1], texts
                assert "arm is stopped too" in texts[-1]
                with pytest.raises(RobotError, match="base is not ready"):
                    ts.session.reset_protective_stop()
                time.sleep(1.0)
                later = ts.session.last_tick()
                assert later is not None and later.protective_stop
                np.testing.assert_allclose(later.qd_rad_s, np.zeros(6), atol=1e-9)
                assert abs(later.base_twist_base[0]) < 1e-3
            finally:
                saved = ts.close()
    finally:
        mir.close()
    assert saved is not None
    recorded = [e.text for e in load_recording(saved).events if e.kind == "protective_stop"]
    assert any("[base not ready]" in text and "Pause" in text for text in recorded), recorded


def test_losing_the_base_connection_halts_the_arm_and_names_the_base(tmp_path: Path) -> None:
    """The MiR emulator drops every connection (as a lost network would): the loop halts, the
    event and the page's status say the base connection was lost and the arm was stopped, the
    UR emulator's arm comes to rest, and P asks for a restart."""
    mir = MirEmulator("--inject", "drop@4")
    try:
        with ur_emulator() as emu:
            ts = _serve(emu.host, mir.port, tmp_path)
            try:
                _wait_tick(ts, lambda t: t.protective_stop, 20.0)
                texts = _stop_texts_once_stopped(ts)
                assert "connection to the base lost" in texts[-1], texts
                assert "arm is stopped too" in texts[-1]
                with pytest.raises(RobotError, match="restart teachapp"):
                    ts.session.reset_protective_stop()
                deadline = time.monotonic() + 30.0  # the page's view thread draws the stop
                while "connection to the base lost" not in ts.app.status.text.content:
                    assert time.monotonic() < deadline, ts.app.status.text.content
                    time.sleep(0.05)
                assert "PROTECTIVE STOP" in ts.app.status.text.content
                assert ts.app.status.notice is not None
                assert ts.app.status.notice.content == NOTICE
                tick = _wait_tick(ts, lambda t: float(np.abs(t.qd_rad_s).max()) < 1e-9, 30.0)
                assert tick.protective_stop
            finally:
                ts.close()
    finally:
        mir.close()


CRASHES = ("SIGSEGV", "SIGABRT")
"""The signals a crash inside a native client library ends a process with."""


def _killed(ts: TeachServer) -> str | None:
    """How the control process ended, if a signal killed it (None while it runs)."""
    error = ts.session.error or ""
    return error if "killed by" in error else None


def test_losing_the_arm_connection_stops_the_driven_base_and_names_the_arm(
    tmp_path: Path,
) -> None:
    """While a pull beyond r_o drives the base, the UR emulator drops every connection: the
    loop halts, the text names the arm and says the base was stopped too, and the base (seen by
    a second /odom client of its own) comes to rest.

    ur_rtde 1.6.5 can crash the control process after the drop (docs/hardware.md, "A lost
    connection"): the command that finds the link dead reconnects on the control thread while
    ur_rtde's own receive thread reconnects too. Then the session must say which signal ended
    the control process, and the base must come to rest all the same (the MiR's command
    timeout)."""
    mir = MirEmulator()
    try:
        observer = MirObserver(mir.port)
        try:
            with ur_emulator(
                "--clock",
                "program",
                "--hand-wrench=-40,0,0,0,0,0@2-60",
                "--inject",
                "connection-drop@7",
            ) as emu:
                ts = _serve(emu.host, mir.port, tmp_path)
                try:
                    arm_lost = f"connection to the UR arm at {emu.host} lost"
                    # Named even if the base looked lost first; the deadline is patience on a
                    # loaded machine (ur_rtde blocks ≈ 1 s reconnecting), not a claim on speed.
                    deadline = time.monotonic() + 60.0
                    while not any(arm_lost in text for text in _stop_texts(ts)) and not _killed(ts):
                        assert time.monotonic() < deadline, (_stop_texts(ts), ts.session.error)
                        time.sleep(0.05)
                    if not _killed(ts):
                        assert "the base is stopped too" in _stop_texts(ts)[-1]
                    speeds = [abs(m["twist"]["twist"]["linear"]["x"]) for m in observer.odom]
                    assert max(speeds) > 0.01, "the pull must drive the base before the drop"
                    observer.wait_at_rest()
                    killed = _killed(ts)
                    assert killed is None or any(f"by {sig})" in killed for sig in CRASHES), killed
                finally:
                    ts.close()
        finally:
            observer.close()
    finally:
        mir.close()


def _robot_check(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "teachapp", "robot-check", "--robot", "ur", *args],
        capture_output=True,
        text=True,
        env=ENV,
        cwd=REPO,
        timeout=120,
    )


def test_robot_check_reports_the_base_state_and_odometry_or_one_line() -> None:
    """robot-check --mir-host prints the MiR's state and odometry and exits 0; a MiR in an
    emergency stop is exit 2 and one line naming it; the check never drove the base."""
    with ur_emulator() as emu:
        mir = MirEmulator()
        try:
            proc = _robot_check(
                "--ur-host", emu.host, "--mir-host", "127.0.0.1", "--mir-port", str(mir.port)
            )
            assert proc.returncode == 0, proc.stderr
            assert "base state: ManualControl" in proc.stdout
            assert "base odometry: x 0.000 m, y 0.000 m" in proc.stdout
            assert "/cmd_vel" not in mir.output().replace("subscribe", "")
        finally:
            mir.close()
        mir = MirEmulator("--inject", "estop@0")
        try:
            proc = _robot_check(
                "--ur-host", emu.host, "--mir-host", "127.0.0.1", "--mir-port", str(mir.port)
            )
            assert proc.returncode == 2
            lines = proc.stderr.strip().splitlines()
            assert len(lines) == 1 and "EmergencyStop" in lines[0], proc.stderr
        finally:
            mir.close()
