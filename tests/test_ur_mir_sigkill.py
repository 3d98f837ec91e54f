"""SIGKILL of teachapp mid-motion (``serve --robot ur --mir-host``) on both emulators: the arm
is stopped by the RTDE watchdog within its period, the base by the MiR emulator's own rule (no
TwistStamped for 0.5 s: zero command). Both numbers are the emulators' rules and measurements
(docs/hardware.md, docs/hardware-mir.md), not claims about a real UR or MiR.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import rtde_receive

from teachapp.robot.mir.base import MirBase
from tests.test_robot_mir import Emulator as MirEmulator
from tests.ur_emulator_helpers import REPO, ur_emulator

# Robot emulators and control loops with real-time deadlines (the UR's 40 ms watchdog): `make
# test` runs these modules alone, one test at a time, after the parallel phase.
pytestmark = pytest.mark.realtime

WATCHDOG_HZ = 25.0  # [Hz] URSetup's default
EMULATOR_STEP_S = 0.002  # [s] the UR emulator checks its watchdog once per 500 Hz step


@pytest.mark.strict_timing
def test_sigkill_mid_motion_stops_the_arm_by_watchdog_and_the_base_by_its_timeout(
    tmp_path: Path,
) -> None:
    """A 40 N pull beyond r_o drives the base; teachapp's processes are SIGKILLed while the
    base moves: the UR emulator's watchdog fires with the register at most 1/25 s (+ one
    emulator step) old and the arm comes to rest; the MiR emulator reports its 0.5 s command
    timeout and its odometry comes to rest."""
    mir = MirEmulator()
    try:
        with ur_emulator(
            "--clock", "program", "--hand-wrench=-40,0,0,0,0,0@2-60", strict_watchdog=True
        ) as emu:
            proc = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "teachapp",
                    "serve",
                    "--port",
                    "0",
                    "--recordings",
                    str(tmp_path),
                    "--no-zero-bias",
                    "--robot",
                    "ur",
                    "--ur-host",
                    emu.host,
                    "--mir-host",
                    "127.0.0.1",
                    "--mir-port",
                    str(mir.port),
                ],
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
                cwd=REPO,
                env={**os.environ, "PYTHONPATH": str(REPO)},
                start_new_session=True,  # its own process group: teachapp's processes only
            )
            out: list[str] = []
            threading.Thread(target=lambda: out.extend(proc.stdout or []), daemon=True).start()
            watcher = MirBase("127.0.0.1", mir.port, command=False, connect_timeout_s=10.0)
            watcher.connect()
            try:
                deadline = time.monotonic() + 90.0
                while abs(watcher.read().v_m_s) < 0.05:
                    assert proc.poll() is None, "".join(out)
                    assert time.monotonic() < deadline, "".join(out)
                    time.sleep(0.02)
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(10.0)
                assert emu.wait_for("watchdog: ", timeout_s=5.0), emu.log()
                assert mir.proc.poll() is None
                deadline = time.monotonic() + 30.0
                while "no TwistStamped for 0.5 s" not in mir.output():
                    assert time.monotonic() < deadline, mir.output()
                    time.sleep(0.02)
                deadline = time.monotonic() + 30.0
                while abs(watcher.read().v_m_s) > 1e-6:
                    assert time.monotonic() < deadline, watcher.read()
                    time.sleep(0.02)
            finally:
                watcher.disconnect()
                if proc.poll() is None:
                    os.killpg(proc.pid, signal.SIGKILL)
            rx = rtde_receive.RTDEReceiveInterface(emu.host, 500.0, ["actual_qd"])
            try:
                time.sleep(0.3)  # the emulator decelerates at 10 rad/s² after a program stop
                assert max(abs(v) for v in rx.getActualQd()) == 0.0
            finally:
                rx.disconnect()
        line = next(x for x in emu.lines if "watchdog: " in x)
        age_s = float(re.search(r"not updated for ([0-9.]+) s", line)[1])  # type: ignore[index]
        assert age_s <= 1.0 / WATCHDOG_HZ + EMULATOR_STEP_S + 1e-3, line
        assert emu.count("program 'rtde_control' stopped: RTDE watchdog") == 1
    finally:
        mir.close()
