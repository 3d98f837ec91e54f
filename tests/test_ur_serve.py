"""``teachapp serve --robot ur``: the whole serve stack (control process, page) on the UR
controller emulator through the real ur_rtde client."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import pytest

from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.robot.ur.backend import ur_backend
from teachapp.robot.ur.setup import URSetup
from teachapp.webapp.serve import start_teach_server
from tests.ur_emulator_helpers import REPO, ur_emulator

# Robot emulators and control loops with real-time deadlines (the UR's 40 ms watchdog): `make
# test` runs these modules alone, one test at a time, after the parallel phase.
pytestmark = pytest.mark.realtime


def test_serve_stack_drives_the_emulated_ur_and_stops_its_script_on_close(tmp_path: Path) -> None:
    """The control process builds the UR backend from the picklable factory: the script is
    uploaded, the watchdog armed by the first command, the loop runs 3 s of robot time without
    a halt (every tick fed the watchdog), and closing ends the script (255), no watchdog trip."""
    with ur_emulator() as emu:
        ts = start_teach_server(
            desc=RobotDescription.named("ur10e"),
            port=0,
            recordings_dir=tmp_path,
            token=None,
            backend_factory=partial(ur_backend, URSetup(host=emu.host)),
        )
        try:
            first = ts.session.last_tick()
            deadline = time.monotonic() + 30.0
            tick = first
            while tick.t_ns - first.t_ns < 3e9 and time.monotonic() < deadline:
                time.sleep(0.2)
                tick = ts.session.last_tick()
            assert tick.t_ns - first.t_ns >= 3e9
            assert not tick.protective_stop and ts.session.error is None
        finally:
            ts.close()
        assert emu.wait_for("the control script received stop (255)")
        assert emu.count("program 'rtde_control' running") == 1
        assert emu.count("watchdog on input_int_register_0 at 25 Hz") == 1
        assert emu.count("watchdog: ") == 0


def test_serve_robot_ur_without_host_is_one_line_and_exit_2() -> None:
    """``teachapp serve --robot ur`` without --ur-host: one line on stderr, exit 2."""
    proc = subprocess.run(
        [sys.executable, "-m", "teachapp", "serve", "--robot", "ur"],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        timeout=120,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--ur-host" in lines[0], proc.stderr
