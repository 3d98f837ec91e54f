"""A program run as a drive of the control loop (how the page runs a program): the loop's robot
follows the program behind the supervisor, an operator stop ends it, and the controller has the
robot again afterwards; the ghost preview is the same executor on a simulated robot."""

from __future__ import annotations

import numpy as np
import pytest
from program_helpers import DESC, Q_A, Q_C, move

from teachapp.control.params import ControllerParams
from teachapp.errors import RobotError
from teachapp.kinematics.mobile_manipulator import ArmKinematics
from teachapp.program.drive import program_drive_factory
from teachapp.program.model import GripperStep, Program
from teachapp.program.run import RunOptions
from teachapp.recording.records import EventRecord, TickRecord, WaypointRecord
from teachapp.robot.sim import SimPart, SimulatedChimera
from teachapp.runtime.drive import DriveSlot
from teachapp.runtime.loop import ControlLoop
from teachapp.safety.config import SafetyConfig
from teachapp.safety.supervisor import SafetySupervisor
from teachapp.webapp.program_panel import preview_poses

PARAMS = ControllerParams()
PROGRAM = Program(
    name="two", robot=DESC, steps=[move(Q_A, "a"), GripperStep(action="close"), move(Q_C, "c")]
)
FAST = RunOptions(speed=1.0, first_move_scale=1.0, dwell_s=0.1)


class Probe:
    """A sink of the loop: what the page and a recording would get."""

    def __init__(self) -> None:
        self.ticks: list[TickRecord] = []
        self.events: list[EventRecord] = []
        self.waypoints: list[WaypointRecord] = []

    def log_tick(self, tick: TickRecord) -> None:
        self.ticks.append(tick)

    def log_event(self, event: EventRecord) -> None:
        self.events.append(event)

    def log_waypoint(self, waypoint: WaypointRecord) -> None:
        self.waypoints.append(waypoint)


def a_loop(part: SimPart | None = None) -> tuple[ControlLoop, SimulatedChimera, Probe]:
    sim = SimulatedChimera(DESC, q0_rad=Q_C.copy(), part=part)
    probe = Probe()
    supervisor = SafetySupervisor(DESC, SafetyConfig(), sim.period_s)
    loop = ControlLoop(DESC, PARAMS, sim, sinks=[probe], supervisor=supervisor)
    loop.start()
    for _ in range(5):
        loop.tick()
    return loop, sim, probe


def test_the_loop_runs_the_program_then_the_controller_has_the_robot_again() -> None:
    """The run moves the robot; afterwards the controller has it, with the payload of the
    gripper the run left closed: the 2 kg part it picked up at the first move's target, whose
    weight is not read as a push (the part mass declared)."""
    p_a = ArmKinematics(DESC).update(Q_A).p_ee_base_m  # the base stays at the origin
    loop, sim, probe = a_loop(SimPart(mass_kg=2.0, position_world_m=tuple(p_a)))  # type: ignore[arg-type]
    loop.set_part_mass(2.0)
    assert loop.held_mass_kg == 0.0  # the gripper is open
    loop.start_drive(DriveSlot(loop, program_drive_factory(PROGRAM, FAST, PARAMS)))
    with pytest.raises(RobotError, match="running already"):
        loop.start_drive(DriveSlot(loop, program_drive_factory(PROGRAM, FAST, PARAMS)))
    n_before = len(probe.ticks)
    reached_a = False
    for _ in range(40_000):  # at most 80 s of robot time
        loop.tick()
        q = np.asarray(sim.read_state().q_rad)
        reached_a = reached_a or float(np.max(np.abs(q - Q_A))) < 0.01
        if loop.drive is None:
            break
    state = loop.drive_state
    assert state is not None and state.finished and state.status == "finished"
    assert reached_a, "the robot never reached the first move's target"
    assert float(np.max(np.abs(np.asarray(sim.read_state().q_rad) - Q_C))) < 0.01
    assert sim.read_state().gripper_closed and sim.holding_part and loop.held_mass_kg == 2.0
    assert len(probe.ticks) > n_before + 100  # the run's ticks reached the loop's sinks
    assert any(e.kind == "program" and "finished" in e.text for e in probe.events)
    tick = loop.tick()  # the controller again: no hand, no motion (the part's weight removed)
    assert np.allclose(tick.qd_cmd_rad_s, 0.0, atol=1e-6)


def test_an_operator_stop_ends_the_run() -> None:
    loop, sim, _ = a_loop()
    loop.start_drive(DriveSlot(loop, program_drive_factory(PROGRAM, FAST, PARAMS)))
    for _ in range(300):
        loop.tick()
    moving = float(np.max(np.abs(sim.read_state().qd_rad_s)))
    assert moving > 1e-3
    loop.halt()
    assert loop.drive is None and loop.drive_state is not None
    assert loop.drive_state.status == "stopped"
    for _ in range(5):
        loop.tick()
    assert np.allclose(sim.read_state().qd_rad_s, 0.0, atol=1e-9)


def test_the_preview_ends_where_the_run_ends() -> None:
    """The ghost's poses: from the start pose, through the first move's target, to the last."""
    poses = preview_poses(PROGRAM, DESC, Q_C, (0.0, 0.0, 0.0), FAST, PARAMS)
    qs = np.array([q for q, _ in poses])
    assert np.allclose(qs[0], Q_C, atol=0.05)
    assert float(np.min(np.max(np.abs(qs - Q_A), axis=1))) < 0.01
    assert np.allclose(qs[-1], Q_C, atol=0.01)
