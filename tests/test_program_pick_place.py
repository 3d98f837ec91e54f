"""Pick and place end to end: simulate → program → URScript → run → the run's recording; and
the payload change while teaching.

One scripted demonstration per module (``teachapp simulate pick-place``). Oracles: the
scenario's script (two gripper actions, between which poses), URScript parsed back with
regular expressions, the run's recording read back, the simulated part's position.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from teachapp.cli.main import main
from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription
from teachapp.program.execute import record_run
from teachapp.program.model import GripperStep, MoveStep, load_program
from teachapp.program.run import ProgramRun, RunOptions, RunStatus, taught_tcp_world
from teachapp.recording.reader import load_recording
from teachapp.recording.records import ActionKind
from teachapp.recording.writer import DemoRecorder
from teachapp.robot.operator import SpringHand
from teachapp.robot.sim import SimPart, SimulatedChimera, start_pose_behind
from teachapp.runtime.loop import ControlLoop
from teachapp.scenarios.definitions import PICK_PLACE_PART_KG
from teachapp.scenarios.runner import run_scenario

DESC = RobotDescription()
MOVE = re.compile(r"^  (movej|movel)\((.*)\)$")


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The scripted demonstration as `teachapp simulate pick-place` records it (its metadata),
    ticks kept at 100 Hz to keep the test short (waypoints and events are all kept)."""
    path = tmp_path_factory.mktemp("pick") / "pick.mcap"
    rec = DemoRecorder.create(
        path,
        description=DESC,
        params=ControllerParams(),
        task="pick-place",
        metadata={"scenario": "pick-place", "part_mass_kg": repr(PICK_PLACE_PART_KG)},
        rate_hz=100.0,
        fsync=False,
        blocking=True,
    )
    try:
        run_scenario("pick-place", sinks=[rec], desc=DESC)
    finally:
        rec.close()
    return path


@pytest.fixture(scope="module")
def program_path(demo: Path) -> Path:
    out = demo.with_name("pick.program.json")
    assert main(["export", str(demo), "--format", "program", "--out", str(out)]) == 0
    return out


def test_the_recording_carries_both_gripper_actions(demo: Path) -> None:
    """The demonstration's waypoints: approach, grip (close), lift, carry, release (open),
    retreat, the base moved between lift and release; the gripper state is in every tick."""
    rec = load_recording(demo)
    wps = rec.standing_waypoints()
    assert [w.action.kind for w in wps] == [
        ActionKind.NONE,
        ActionKind.GRIPPER_CLOSE,
        ActionKind.NONE,
        ActionKind.NONE,
        ActionKind.GRIPPER_OPEN,
        ActionKind.NONE,
    ]
    assert np.linalg.norm(wps[3].base_pose_world[:2] - wps[2].base_pose_world[:2]) > 0.1
    closed = [t.gripper_closed for t in rec.ticks]
    assert closed[0] is False and closed[-1] is False and any(closed)
    assert rec.metadata["teachapp.session"]["format_version"] == "3"


def test_program_has_the_steps_and_both_actions_in_order(program_path: Path) -> None:
    prog = load_program(program_path)
    assert [s.kind for s in prog.steps] == [
        "move",
        "move",
        "gripper",
        "move",
        "move",
        "move",
        "gripper",
        "move",
    ]
    grips = [s for s in prog.steps if isinstance(s, GripperStep)]
    assert [g.action for g in grips] == ["close", "open"]
    assert prog.part_mass_kg == PICK_PLACE_PART_KG


def parse(text: str) -> tuple[str, list[str]]:
    """(program name, the body's statements without comments); asserts the wrapper."""
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    head = re.match(r"^def (\w+)\(\):$", lines[0])
    assert head, lines[0]
    end = lines.index("end")
    return head.group(1), lines[1:end] + lines[end:]


def test_urscript_parsed_back(program_path: Path, tmp_path: Path) -> None:
    """PolyScope: wrapper, the call as last line; socket: no call. One move per move step;
    `r` on every blended move but the ones before an action (and the last); the tool output
    between the grip and the lift moves, and between the release and retreat moves; the
    payload set to the part mass on close, back to 0 on open."""
    prog = load_program(program_path)
    script = tmp_path / "pick.script"
    argv = ["export", str(program_path), "--format", "urscript", "--out", str(script)]
    assert main([*argv, "--blend", "0.01"]) == 0
    name, body = parse(script.read_text())
    assert body[-2:] == ["end", f"{name}()"]
    moves = [i for i, ln in enumerate(body) if MOVE.match(ln)]
    assert len(moves) == len(prog.moves())
    out_lines = [i for i, ln in enumerate(body) if ln.startswith("  set_tool_digital_out(")]
    assert len(out_lines) == 2
    assert moves[1] < out_lines[0] < moves[2]  # after "grip", before "lift"
    assert moves[4] < out_lines[1] < moves[5]  # after "release", before "retreat"
    assert body[out_lines[0]] == "  set_tool_digital_out(0, True)"
    assert body[out_lines[0] + 2] == f"  set_payload({PICK_PLACE_PART_KG:g})"
    assert body[out_lines[1]] == "  set_tool_digital_out(0, False)"
    assert body[out_lines[1] + 2] == "  set_payload(0)"
    blended = ["r=0.01" in body[i] for i in moves]
    assert blended == [True, False, True, True, False, False]  # before an action, last: none
    assert body[0].startswith("  set_tcp(p[") and body[1] == "  set_payload(0)"
    sock = tmp_path / "pick-socket.script"
    assert main([*argv[:-1], str(sock), "--load", "socket"]) == 0
    _, body = parse(sock.read_text())
    assert body[-1] == "end"


def test_run_on_the_simulator(program_path: Path, tmp_path: Path) -> None:
    """The run (the executor `teachapp run` uses, on a simulator with the part at the grip
    pose): every arrival within 0.01 rad and 2 mm of the taught TCP (in the world); the run's
    recording has a waypoint per move and action, the gripper closed while carrying and open
    at the end; the part picked up, carried with the base and left at the place pose."""
    prog = load_program(program_path)
    moves = [s for s in prog.steps if isinstance(s, MoveStep)]
    p_grip, _ = taught_tcp_world(prog, moves[1])
    sim = SimulatedChimera(
        DESC,
        q0_rad=start_pose_behind(DESC),
        part=SimPart(
            mass_kg=2.0, position_world_m=(float(p_grip[0]), float(p_grip[1]), float(p_grip[2]))
        ),
    )
    sim.connect()
    report = record_run(
        prog, sim, tmp_path / "run.mcap", options=RunOptions(), note="test", metadata={}
    )
    assert report.run.status is RunStatus.FINISHED and report.recording is not None
    assert all(a.within(0.01, 2e-3) for a in report.arrivals)
    rec = load_recording(report.recording)
    arrived = [w for w in rec.waypoints if w.action.kind is ActionKind.NONE]
    assert len(arrived) == len(moves)
    kin = ArmKinematics(DESC)
    for wp, mv in zip(arrived, moves, strict=True):  # the oracle: the recorded measured poses
        assert np.max(np.abs(wp.q_rad - np.array(mv.q_rad))) < 0.01
        x, y, th = wp.base_pose_world
        p_base = kin.update(wp.q_rad).p_ee_base_m
        c, s = np.cos(th), np.sin(th)
        p_world = np.array(
            [x + c * p_base[0] - s * p_base[1], y + s * p_base[0] + c * p_base[1], p_base[2]]
        )
        want, _ = taught_tcp_world(prog, mv)
        assert np.linalg.norm(p_world - want) < 2e-3
    t_close, t_open = (w.t_ns for w in rec.waypoints if w.action.kind is not ActionKind.NONE)
    carrying = [t.gripper_closed for t in rec.ticks if t_close < t.t_ns < t_open]
    assert carrying and all(carrying)
    assert rec.ticks[-1].gripper_closed is False
    part = sim.part_position_world()
    p_place, _ = taught_tcp_world(prog, moves[4])
    assert part is not None and np.linalg.norm(part - p_place) < 2e-3


def test_single_step_waits_and_stop_ends(program_path: Path) -> None:
    """--step: after the first step the run waits (and stays still) until next_step; stop()
    ends it STOPPED."""
    prog = load_program(program_path)
    sim = SimulatedChimera(DESC, q0_rad=start_pose_behind(DESC))
    sim.connect()
    run = ProgramRun(prog, sim, RunOptions(single_step=True))
    run.start()
    while run.status is RunStatus.RUNNING:
        run.tick()
    assert run.status is RunStatus.WAITING_FOR_STEP and run.current_step == 0
    q_wait = sim.read_state().q_rad
    for _ in range(200):
        run.tick()
    assert run.status is RunStatus.WAITING_FOR_STEP
    assert np.max(np.abs(sim.read_state().q_rad - q_wait)) < 1e-6
    run.next_step()
    run.tick()
    assert run.status is RunStatus.RUNNING and run.current_step == 1
    run.stop()
    assert run.tick() is RunStatus.STOPPED


@pytest.mark.parametrize("declared", [True, False])
def test_released_arm_after_a_grasp(declared: bool) -> None:
    """G closes on the 2 kg part at the TCP; the worker lets go. With the part mass declared the
    arm stays within 1 mm over 2 s; without it, the part's weight is read as a push down and
    the admittance sinks more than 2 cm (the loop asks for a re-tare instead)."""
    q0 = start_pose_behind(DESC)
    p0 = ArmKinematics(DESC).update(q0).p_ee_base_m
    part = SimPart(mass_kg=2.0, position_world_m=(float(p0[0]), float(p0[1]), float(p0[2])))
    sim = SimulatedChimera(DESC, q0_rad=q0, part=part)
    loop = ControlLoop(DESC, ControllerParams(), sim)
    loop.start()
    if declared:
        loop.set_part_mass(2.0)
    loop.tick()
    wp = loop.toggle_gripper("grip")
    assert wp.action.kind is ActionKind.GRIPPER_CLOSE and sim.holding_part
    sim.set_operator(SpringHand())  # a hand that holds nothing: released
    z0 = sim.tcp_pose_world()[0][2]
    for _ in range(round(2.0 / sim.period_s)):
        loop.tick()
    drift = abs(sim.tcp_pose_world()[0][2] - z0)
    if declared:
        assert drift < 1e-3
    else:
        assert drift > 0.02
        assert any(
            e.kind == "gripper" and "zero the FT sensor" in e.text for e in loop.recent_events
        )
    loop.close()
