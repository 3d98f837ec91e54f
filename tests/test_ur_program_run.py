"""``teachapp run --robot ur``: a program executed on the UR controller emulator (a test double
with its own rules, docs/hardware.md) through the real ur_rtde 1.6.5 client: the moves, the
gripper as its tool output and a set-output step, read back through the real ``rtde_receive``
client and from the run's recording; a host that does not answer; what is refused before the
robot moves. Verified against the emulator only, never a real UR."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from program_helpers import move

from teachapp.cli.run_cmd import _refuse_on_ur
from teachapp.emulators.ur.arm import EmulatedArm
from teachapp.emulators.ur.config import EmulatorConfig
from teachapp.errors import InvalidInputError, RobotError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.program.execute import run_program
from teachapp.program.model import (
    GripperConfig,
    GripperStep,
    MoveStep,
    Program,
    SetOutputStep,
    save_program,
)
from teachapp.program.run import RunStatus
from teachapp.recording.reader import load_recording
from teachapp.recording.records import ActionKind, TickRecord
from teachapp.robot.backend import RobotCommand, RobotCondition, RobotState
from teachapp.robot.sim import SimulatedChimera
from teachapp.robot.ur.backend import URBackend
from teachapp.robot.ur.setup import URSetup
from tests.test_robot_mir import Emulator as MirEmulator
from tests.ur_emulator_helpers import REPO, next_host, ur_emulator

# Robot emulators and control loops with real-time deadlines (the UR's 40 ms watchdog): `make
# test` runs these modules alone, one test at a time, after the parallel phase.
pytestmark = pytest.mark.realtime

DESC = RobotDescription.named("ur10e")
Q0 = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])  # [rad] the UR emulator's start pose
Q_A = Q0 + np.array([0.15, 0.1, -0.1, 0.0, 0.0, 0.1])  # [rad]
Q_B = Q0 + np.array([-0.1, 0.05, -0.15, 0.1, 0.0, -0.1])  # [rad]
TOOL_BIT = 16  # the first tool output's bit of actual_digital_output_bits (UR's RTDE guide)
BASE = (1.5, -0.5, 0.4)  # [m, m, rad] where the fixed arm was taught in Σ_W


def _move(q: np.ndarray, label: str, base: tuple[float, float, float] = BASE) -> MoveStep:
    return move(q, label, base, DESC, speed=1.0, acceleration=2.0)


def _program() -> Program:
    """A · open · close · cabinet 5 on · B · open · cabinet 5 off · tool 0 on · A; the
    gripper is tool output 1, closed at level 0 (the other way round from the default), and
    picks a 1.5 kg part."""
    return Program(
        name="ur_pick",
        robot=DESC,
        gripper=GripperConfig(tool_output=1, close_value=False, settle_s=0.2),
        part_mass_kg=1.5,
        steps=[
            _move(Q_A, "above"),
            GripperStep(action="open"),
            GripperStep(action="close"),
            SetOutputStep(target="cabinet", index=5, value=True),
            _move(Q_B, "across"),
            GripperStep(action="open"),
            SetOutputStep(target="cabinet", index=5, value=False),
            SetOutputStep(target="tool", index=0, value=True),
            _move(Q_A, "back"),
        ],
    )


def _teachapp(*args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "teachapp", *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        timeout=timeout_s,
    )


def _runs(values: list[bool]) -> list[bool]:
    """``values`` with repeats collapsed: [T, T, F, T] → [T, F, T]."""
    return [v for i, v in enumerate(values) if i == 0 or v != values[i - 1]]


def test_run_on_the_ur_emulator_switches_the_outputs_in_order_and_arrives(tmp_path: Path) -> None:
    """The CLI run (enabling input 2 held): every move arrives within 0.01 rad / 2 mm, measured
    by the robot; the emulator switched the outputs in the program's order; the real
    rtde_receive client reads the levels the run left; the recording's gripper state is the
    robot's reported tool output 1 (level 0 = closed, so closed before the first open); the
    robot's payload includes the part while the gripper is closed."""
    program = _program()
    path = save_program(program, tmp_path / "ur_pick.program.json")
    out = tmp_path / "run.mcap"
    with ur_emulator("--inject", "input2=on@0") as emu:
        done = _teachapp(
            "run", str(path), "--robot", "ur", "--ur-host", emu.host,
            "--enable-input", "2", "--out", str(out),
        )  # fmt: skip
        assert done.returncode == 0, done.stderr + "\nemulator:\n" + emu.log()
        import rtde_receive

        rx = rtde_receive.RTDEReceiveInterface(emu.host, 500.0, ["actual_digital_output_bits"])
        try:
            bits = int(rx.getActualDigitalOutputBits())
        finally:
            rx.disconnect()
        assert emu.wait_for("the control script received stop (255)")
        assert emu.count("watchdog: ") == 0, emu.log()  # commanded until teachapp ended it
        changes = [
            line.split("] ", 1)[1]
            for line in emu.lines
            if "] digital output" in line or "] set_payload" in line
        ]
    assert changes == [
        "digital output tool 1 = 1",  # open
        "set_payload(0, [0, 0, 0])",
        "digital output tool 1 = 0",  # close: the part's mass on the robot's payload
        "set_payload(1.5, [0, 0, 0])",
        "digital output standard 5 = 1",
        "digital output tool 1 = 1",  # open
        "set_payload(0, [0, 0, 0])",
        "digital output standard 5 = 0",
        "digital output tool 0 = 1",
    ]
    assert bits == (1 << TOOL_BIT) | (1 << (TOOL_BIT + 1))
    assert done.stdout.startswith("finished: 3 moves")
    assert "tool 0..1 = 11; cabinet 0..7 = 00000000" in done.stderr

    rec = load_recording(out)
    actions = [
        (w.action.kind, w.action.output_target, w.action.output_index, w.action.output_value)
        for w in rec.waypoints
        if w.action.kind is not ActionKind.NONE
    ]
    assert actions == [
        (ActionKind.GRIPPER_OPEN, "", 0, False),
        (ActionKind.GRIPPER_CLOSE, "", 0, False),
        (ActionKind.SET_OUTPUT, "cabinet", 5, True),
        (ActionKind.GRIPPER_OPEN, "", 0, False),
        (ActionKind.SET_OUTPUT, "cabinet", 5, False),
        (ActionKind.SET_OUTPUT, "tool", 0, True),
    ]
    arrivals = [w for w in rec.waypoints if w.action.kind is ActionKind.NONE]
    moves = [m for _, m in program.moves()]
    assert [w.label for w in arrivals] == [m.label for m in moves]
    for w, m in zip(arrivals, moves, strict=True):
        assert np.abs(w.q_rad - np.array(m.q_rad)).max() < 0.01, w.label
        p_taught = np.array(m.tcp_pose.position_arm_m)
        assert np.linalg.norm(w.tcp_position_arm_m - p_taught) < 0.002, w.label
        np.testing.assert_allclose(w.base_pose_world, BASE)  # the fixed base's pose
    assert _runs([bool(t.gripper_closed) for t in rec.ticks]) == [True, False, True, False]


def test_a_host_that_does_not_answer_is_one_line_exit_2_and_no_file(tmp_path: Path) -> None:
    """No UR at the address: exit 2, one line naming it, no recording created."""
    path = save_program(_program(), tmp_path / "ur_pick.program.json")
    host = next_host()  # nothing listens there
    done = _teachapp("run", str(path), "--robot", "ur", "--ur-host", host)
    assert done.returncode == 2, done.stderr
    lines = [line for line in done.stderr.splitlines() if not line.startswith("connecting")]
    assert len(lines) == 1 and host in lines[0] and "Traceback" not in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ur_pick.program.json"]


def test_what_a_ur_cannot_run_is_refused_before_anything_moves() -> None:
    """On a fixed base a move at another base pose is refused (naming the step and
    --mir-host), with the MiR it is not; a gripper driven by URScript lines is refused."""
    moving = _program().model_copy(
        update={"steps": [*_program().steps, _move(Q_B, "elsewhere", (1.8, -0.5, 0.4))]}
    )
    with pytest.raises(InvalidInputError, match=r"step 9 moves the base \(30.0 cm.*--mir-host"):
        _refuse_on_ur(moving, fixed_base=True)
    _refuse_on_ur(moving, fixed_base=False)
    scripted = _program().model_copy(
        update={"gripper": GripperConfig(close_script="rq_close()", open_script="rq_open()")}
    )
    with pytest.raises(InvalidInputError, match="close_script"):
        _refuse_on_ur(scripted, fixed_base=True)


@pytest.mark.parametrize(
    ("target", "index", "message"),
    [
        ("tool", 2, "tool digital output 2: the UR's tool outputs are 0..1"),
        ("cabinet", 8, "cabinet digital output 8: the UR's cabinet outputs are 0..7"),
        ("cabinet", -1, "cabinet digital output -1"),
        ("standard", 0, "digital output target 'standard': one of tool, cabinet"),
    ],
)
def test_a_bad_output_is_one_clear_line(target: str, index: int, message: str) -> None:
    """The UR backend refuses an output it does not have before it talks to the robot."""
    backend = URBackend(DESC, URSetup(host="192.0.2.1", digital_outputs=True))
    with pytest.raises(InvalidInputError, match=re.escape(message)):
        backend.set_digital_output(target, index, True)
    with pytest.raises(RobotError, match="without its IO interface"):
        backend.set_digital_output("tool", 0, True)  # not connected


def test_the_emulator_switches_only_the_outputs_the_mask_selects() -> None:
    """An RTDE input package's mask selects the outputs its level sets (in-process, no
    network): the others keep their levels, and the tool has two outputs (bits 16–17)."""
    arm = EmulatedArm(EmulatorConfig(), log=lambda _: None)
    arm.write_digital_outputs({"standard_digital_output_mask": 0b1010_0001,
                               "standard_digital_output": 0b1111_1111})  # fmt: skip
    arm.write_digital_outputs({"standard_digital_output_mask": 0b0010_0000,
                               "standard_digital_output": 0})  # fmt: skip
    arm.write_digital_outputs({"tool_digital_output_mask": 0xFF, "tool_digital_output": 0xFF})
    arm.write_digital_outputs({"speed_slider_mask": 1, "speed_slider_fraction": 0.5})
    assert arm.outputs()["actual_digital_output_bits"] == 0b1000_0001 | (0b11 << TOOL_BIT)


def test_single_step_on_the_ur_holds_the_robot_while_it_waits(tmp_path: Path) -> None:
    """--step: the run waits at each step for a line typed later (0.5 s, over ten watchdog
    periods) while it keeps commanding the robot: the UR's watchdog never trips; q stops the
    run (exit 1) with the outputs of the steps done."""
    path = save_program(_program(), tmp_path / "ur_pick.program.json")
    with ur_emulator() as emu:
        proc = subprocess.Popen(
            [sys.executable, "-m", "teachapp", "run", str(path), "--robot", "ur",
             "--ur-host", emu.host, "--step", "--out", str(tmp_path / "step.mcap")],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True, cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)},
        )  # fmt: skip
        assert proc.stdin is not None and proc.stderr is not None
        prompts = 0
        err = ""
        for answer in ("\n", "q\n"):  # after step 0 (the move): next; after step 1: stop
            while True:
                chunk = proc.stderr.read(1)
                assert chunk, err
                err += chunk
                if err.count("Enter: next step") > prompts:
                    prompts += 1
                    break
            time.sleep(0.5)
            proc.stdin.write(answer)
            proc.stdin.flush()
        _, rest = proc.communicate(timeout=60)
        err += rest
        assert proc.returncode == 1, err
        assert "stopped by the operator" in err
        assert emu.wait_for("the control script received stop (255)")
        assert emu.count("watchdog: ") == 0, emu.log()
        changes = [line.split("] ", 1)[1] for line in emu.lines if "] digital output" in line]
    assert changes == ["digital output tool 1 = 1"]  # step 1 (open) ran, step 2 did not


class _EnablingInputSim(SimulatedChimera):
    """The simulator with an enabling input released during ``released_s`` (robot clock
    [s]): read as ``enable_held`` and, as the UR backend does, commanded zero meanwhile."""

    released_s = (1.0, 3.0)

    def _held(self) -> bool:
        return not self.released_s[0] <= self.t_s < self.released_s[1]

    def read_state(self) -> RobotState:
        state = super().read_state()
        state.enable_held = self._held()
        return state

    def send_command(self, command: RobotCommand) -> RobotCommand:
        return super().send_command(command if self._held() else RobotCommand.zero())


class _Ticks:
    def __init__(self) -> None:
        self.ticks: list[TickRecord] = []

    def log_tick(self, tick: TickRecord) -> None:
        self.ticks.append(tick)

    def log_event(self, event: object) -> None:
        pass

    def log_waypoint(self, waypoint: object) -> None:
        pass


def test_a_released_enabling_input_holds_the_run_where_it_was() -> None:
    """Released for 2 s in the middle of a move: the robot stands still, and held again it
    goes on at the move's own speed (0.25 rad/s, the first move's 25 %) instead of chasing a
    reference that ran on meanwhile; the move still arrives."""
    q_to = Q0 + np.array([0.8, 0.0, 0.0, 0.0, 0.0, 0.0])
    program = Program(name="reach", robot=DESC, steps=[_move(q_to, "far")])
    sim = _EnablingInputSim(DESC, q0_rad=Q0.copy(), base_pose0_world=np.array(BASE))
    sim.connect()
    sink = _Ticks()
    report = run_program(sim, program, sink=sink)
    assert report.status is RunStatus.FINISHED and report.arrivals[0].within()
    t = np.array([k.t_ns * 1e-9 for k in sink.ticks])
    qd = np.array([np.abs(k.qd_rad_s).max() for k in sink.ticks])
    assert qd[(t > 1.01) & (t < 2.99)].max() == 0.0  # held still while released
    assert 0.2 < qd[t > 3.0].max() <= 0.25 * 1.02  # the planned speed, no catch-up


def test_run_on_the_ur_and_mir_emulators_drives_the_base_between_moves(tmp_path: Path) -> None:
    """With --mir-host: the base is driven (over rosbridge, the MiR emulator's odometry) to the
    second move's base pose 0.3 m ahead, the arm re-based there; each arrival's base pose in
    the recording (the odometry) within the run's 5 cm of the taught one, the gripper's output
    switched on the UR emulator in between."""
    start = (0.0, 0.0, 0.0)
    ahead = (0.3, 0.0, 0.0)  # [m, m, rad] in the MiR's odometry frame
    program = Program(
        name="ur_mir",
        robot=DESC,
        steps=[
            _move(Q_A, "here", start),
            GripperStep(action="close"),
            _move(Q_B, "there", ahead),
            GripperStep(action="open"),
        ],
    )
    path = save_program(program, tmp_path / "ur_mir.program.json")
    out = tmp_path / "mir-run.mcap"
    mir = MirEmulator()
    try:
        with ur_emulator() as emu:
            done = _teachapp(
                "run", str(path), "--robot", "ur", "--ur-host", emu.host,
                "--mir-host", "127.0.0.1", "--mir-port", str(mir.port), "--out", str(out),
            )  # fmt: skip
            assert done.returncode == 0, done.stderr + "\nemulator:\n" + emu.log()
            changes = [line.split("] ", 1)[1] for line in emu.lines if "] digital output" in line]
    finally:
        mir.close()
    assert changes == ["digital output tool 0 = 1", "digital output tool 0 = 0"]
    rec = load_recording(out)
    arrivals = [w for w in rec.waypoints if w.action.kind is ActionKind.NONE]
    assert [w.label for w in arrivals] == ["here", "there"]
    for w, taught in zip(arrivals, (start, ahead), strict=True):
        assert np.hypot(*(w.base_pose_world[:2] - np.array(taught[:2]))) < 0.05, w.base_pose_world
    assert "base within" in done.stderr


def test_an_output_the_robot_does_not_report_latches_a_fault() -> None:
    """The emulator ignores output packages (outputs-frozen): 0.5 s after the backend set tool
    output 0 without the robot reporting it in actual_digital_output_bits, the backend halts
    (a fault naming the output), and nothing was switched."""
    with ur_emulator("--inject", "outputs-frozen@0") as emu:
        backend = URBackend(DESC, URSetup(host=emu.host, digital_outputs=True))
        backend.connect()
        try:
            backend.set_digital_output("tool", 0, True)
            t_set = time.monotonic()
            state = backend.read_state()
            while not state.protective_stop and time.monotonic() - t_set < 5.0:
                time.sleep(0.01)
                state = backend.read_state()
            waited_s = time.monotonic() - t_set
        finally:
            backend.disconnect()
        assert emu.wait_for("digital outputs frozen: tool output package ignored")
    assert state.protective_stop and state.status.condition is RobotCondition.FAULT
    assert "did not report tool output 0 = 1 within 0.5 s" in state.stop_reason
    assert 0.5 <= waited_s < 2.0
    assert backend.digital_output_bits == 0
