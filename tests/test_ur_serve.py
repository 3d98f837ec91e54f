"""``teachapp serve --robot ur``: the whole serve stack (control process, page) on the UR
controller emulator through the real ur_rtde client."""

from __future__ import annotations

import time
from functools import partial
from pathlib import Path

import pytest

from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.robot.ur.backend import ur_backend
from teachapp.robot.ur.setup import URSetup
from teachapp.webapp.serve import start_teach_server
from tests.ur_emulator_helpers import ur_emulator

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


def _changes(emu: object) -> list[str]:
    """The emulator's output switches and payload settings, in order."""
    lines: list[str] = emu.lines  # type: ignore[attr-defined]
    return [
        line.split("] ", 1)[1]
        for line in lines
        if "] digital output" in line or "] set_payload" in line
    ]


def _wait_gripper(ts: object, closed: bool) -> None:
    """Until the loop's ticks read the gripper ``closed`` (the UR's reported tool output)."""
    deadline = time.monotonic() + 30.0
    while ts.session.last_tick().gripper_closed is not closed:  # type: ignore[attr-defined]
        assert time.monotonic() < deadline, f"the gripper never read closed={closed}"
        time.sleep(0.02)


def test_serve_on_the_ur_drives_the_gripper_output_and_the_payload_follows_the_part(
    tmp_path: Path,
) -> None:
    """`serve --robot ur --gripper-tool-output 0` (its URSetup): a part mass declared with the
    gripper open changes nothing on the robot; G closes it: tool output 0 goes high and the
    UR's payload includes the part; a new mass while closed is set at once; G opens it: the
    output goes low and the payload drops the part. The loop's ticks read the gripper from the
    UR's reported output, and nothing halts."""
    with ur_emulator() as emu:
        setup = URSetup(host=emu.host, digital_outputs=True, gripper_tool_output=0)
        ts = start_teach_server(
            desc=RobotDescription.named("ur10e"),
            port=0,
            recordings_dir=tmp_path,
            token=None,
            backend_factory=partial(ur_backend, setup),
        )
        try:
            ts.session.set_part_mass(1.5)
            assert _changes(emu) == []  # open: the robot's payload stays as it is
            ts.session.toggle_gripper("grip")
            _wait_gripper(ts, True)
            ts.session.set_part_mass(2.0)
            assert emu.wait_for("set_payload(2, [0, 0, 0])")
            ts.session.toggle_gripper("release")
            _wait_gripper(ts, False)
            assert emu.wait_for("set_payload(0, [0, 0, 0])")
            tick = ts.session.last_tick()
            assert not tick.protective_stop and ts.session.error is None
        finally:
            ts.close()
    # Each G switches the output over ur_rtde's IO connection and sets the payload over the
    # control script's: the emulator may take either first (a few milliseconds apart).
    changes = _changes(emu)
    assert len(changes) == 5, changes
    assert sorted(changes[:2]) == ["digital output tool 0 = 1", "set_payload(1.5, [0, 0, 0])"]
    assert changes[2] == "set_payload(2, [0, 0, 0])"  # declared again while the part is held
    assert sorted(changes[3:]) == ["digital output tool 0 = 0", "set_payload(0, [0, 0, 0])"]
