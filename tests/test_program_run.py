"""The executor's base step: a base that stops short, the arm re-based on where it stopped,
and the stated tolerance beyond which the run stops."""

from __future__ import annotations

import numpy as np
import pytest
from test_program_model import DESC, Q_A, move

from teachapp.kinematics.mobile_manipulator import ArmKinematics, T_world_base
from teachapp.program.model import BasePose, Program
from teachapp.program.run import (
    BASE_TOLERANCE_M,
    ProgramRun,
    RunOptions,
    RunStatus,
    run_to_end,
    taught_tcp_world,
)
from teachapp.robot.backend import RobotCommand, WrappedBackend
from teachapp.robot.sim import SimulatedChimera


class DeadBandBase(WrappedBackend):
    """The simulator with a base that ignores forward commands below ``v_min`` [m/s]: under
    the executor's feedback (v = k_x e_x near the goal) it stops about v_min / k_x short, as a
    real base stops a few centimetres off."""

    def __init__(self, inner: SimulatedChimera, v_min_m_s: float) -> None:
        super().__init__(inner)
        self.v_min = v_min_m_s

    def send_command(self, command: RobotCommand) -> RobotCommand:
        v = command.base_v_m_s if abs(command.base_v_m_s) >= self.v_min else 0.0
        return self.inner.send_command(RobotCommand(command.qd_rad_s, v, command.base_omega_rad_s))


def program() -> Program:
    q_b = (Q_A[0] + 0.3, *Q_A[1:])
    far = move(q_b).model_copy(
        update={"base_pose_world": BasePose(x_m=0.6, y_m=0.0, theta_rad=0.0)}
    )
    return Program(name="drive", robot=DESC, steps=[move(Q_A), far])


@pytest.mark.parametrize("v_min", [0.1, 0.4])
def test_the_arm_is_rebased_on_the_base_pose_reached(v_min: float) -> None:
    """The base stops short (by v_min / 5 1/s: 2 cm, or 8 cm). Within the 5 cm tolerance the run
    finishes with the TCP within 2 mm of the taught TCP in the world although the base is off;
    beyond it the run stops FAILED and says how far the base is."""
    prog = program()
    backend = DeadBandBase(SimulatedChimera(DESC, q0_rad=np.array(Q_A)), v_min)
    backend.connect()
    report = run_to_end(ProgramRun(prog, backend, RunOptions()))
    state = backend.read_state()
    base_error = abs(0.6 - state.base_pose_world[0])
    if v_min / 5.0 < BASE_TOLERANCE_M:
        assert report.status is RunStatus.FINISHED
        assert 0.01 < base_error < BASE_TOLERANCE_M
        p_base = ArmKinematics(DESC).update(state.q_rad).p_ee_base_m
        p_world = (T_world_base(state.base_pose_world) @ np.append(p_base, 1.0))[:3]
        want, _ = taught_tcp_world(prog, prog.moves()[1][1])
        assert np.linalg.norm(p_world - want) < 2e-3
    else:
        assert report.status is RunStatus.FAILED
        assert "the base stopped" in report.failure and base_error > BASE_TOLERANCE_M
