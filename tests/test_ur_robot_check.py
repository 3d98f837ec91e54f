"""``teachapp robot-check --robot ur`` against the UR controller emulator: it reads, and leaves a
running control script alone; a failure is one line and exit code 2."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from teachapp.robot.backend import RobotCommand
from tests.test_ur_backend import connected
from tests.ur_emulator_helpers import REPO, ur_emulator

# Robot emulators and control loops with real-time deadlines (the UR's 40 ms watchdog): `make
# test` runs these modules alone, one test at a time, after the parallel phase.
pytestmark = pytest.mark.realtime


def _cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "teachapp", "robot-check", "--robot", "ur", *args]


ENV = {**os.environ, "PYTHONPATH": str(REPO)}


def _normal_priority() -> None:
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def test_robot_check_leaves_a_running_script_alone() -> None:
    """While teachapp's control script runs and is fed, robot-check prints the controller's
    state and exits 0; the script was neither stopped nor uploaded again, no program command
    reached the dashboard, and the arm is still commanded normally."""
    with ur_emulator() as emu, connected(emu) as backend:
        proc = subprocess.Popen(
            _cmd("--ur-host", emu.host),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=ENV,
            cwd=REPO,
            preexec_fn=_normal_priority,  # not the real-time priority of this feeding thread
        )
        deadline = time.monotonic() + 120.0
        while proc.poll() is None and time.monotonic() < deadline:
            backend.read_state()
            backend.send_command(RobotCommand.zero())  # the watchdog keeps being fed
            time.sleep(0.002)
        out, err = proc.communicate(timeout=10)
        assert proc.returncode == 0, err
        assert "PolyScope 5.15.0" in out and "control: remote" in out
        assert "program: PLAYING rtde_control" in out
        assert "payload: robot 0.000 kg" in out
        state = backend.read_state()
        assert state.status.ok and not state.protective_stop
        assert emu.count("program 'rtde_control' running") == 1
        assert emu.count("stopped") == 0
        requests = [line for line in emu.lines if "dashboard:" in line]
        for word in ("'stop'", "'play'", "'pause'", "'load", "power", "brake"):
            assert not any(word in line for line in requests), requests
        np.testing.assert_allclose(state.qd_rad_s, np.zeros(6), atol=1e-12)


def test_robot_check_refuses_a_cb3_in_one_line() -> None:
    """A CB3 (controller 3.15): exit 2 and one line on stderr naming the CB3."""
    with ur_emulator("--controller", "3.15") as emu:
        proc = subprocess.run(
            _cmd("--ur-host", emu.host),
            capture_output=True,
            text=True,
            env=ENV,
            cwd=REPO,
            timeout=120,
        )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "CB3" in lines[0], proc.stderr


def test_robot_check_names_a_payload_mismatch_and_an_active_stop() -> None:
    """teachapp's 1.5 kg against the robot's 0 kg: exit 2 naming both; a protective stop
    active: exit 2 naming it."""
    with ur_emulator("--inject", "protective-stop@0") as emu:
        proc = subprocess.run(
            _cmd("--ur-host", emu.host),
            capture_output=True,
            text=True,
            env=ENV,
            cwd=REPO,
            timeout=120,
        )
    assert proc.returncode == 2 and "protective stop" in proc.stderr, proc.stderr
    with ur_emulator() as emu:
        proc = subprocess.run(
            _cmd("--ur-host", emu.host, "--payload-kg", "1.5"),
            capture_output=True,
            text=True,
            env=ENV,
            cwd=REPO,
            timeout=120,
        )
    assert proc.returncode == 2
    assert "0.000 kg" in proc.stderr and "1.500 kg" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
