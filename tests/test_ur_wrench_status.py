"""The UR backend's pure parts: the wrench conversion at the boundary (against the simulator's
sensor model) and the reading of UR's safety status, robot mode and runtime state."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teachapp.kinematics.mobile_manipulator import (
    ArmKinematics,
    MountConfig,
    RobotDescription,
    T_base_arm,
)
from teachapp.robot.backend import RobotCommand, RobotCondition
from teachapp.robot.operator import WrenchProfileHand
from teachapp.robot.sim import SimulatedChimera
from teachapp.robot.ur.status import ur_status
from teachapp.robot.ur.wrench import wrench_sensor_from_tcp_force

finite = st.floats(-1.0, 1.0, allow_nan=False)
vec3 = st.tuples(finite, finite, finite)


@settings(max_examples=25)
@given(
    q=st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6),
    yaw=st.floats(-3.1, 3.1),
    tcp=vec3,
    sensor=vec3,
    rpy=vec3,
    wrench=st.lists(st.floats(-50.0, 50.0), min_size=6, max_size=6),
)
def test_tcp_force_reads_as_the_simulators_sensor(
    q: list[float],
    yaw: float,
    tcp: tuple[float, float, float],
    sensor: tuple[float, float, float],
    rpy: tuple[float, float, float],
    wrench: list[float],
) -> None:
    """A wrench on the tool, given as UR's actual_TCP_force (Σ_M, at the TCP), converts to the
    Σ_S reading the simulator's sensor model produces for the same wrench at the same pose
    (any mount yaw, TCP offset, sensor offset and sensor orientation)."""
    mount = MountConfig(
        mount_yaw_rad=yaw,
        tcp_offset_flange_m=tuple(0.2 * v for v in tcp),
        sensor_offset_flange_m=tuple(0.1 * v for v in sensor),
        sensor_rpy_flange_rad=rpy,
    )
    desc = RobotDescription.named("ur10e", **mount.model_dump())
    w_base = np.array(wrench)  # base pose at the origin: Σ_W = Σ_B
    hand = WrenchProfileHand(w_base, start_s=0.0, ramp_s=0.0, hold_s=1e9)
    sim = SimulatedChimera(desc, q0_rad=np.array(q), operator=hand)
    sim.connect()
    sim.send_command(RobotCommand.zero())  # one period: the hand acts from t > 0
    expected = sim.read_state().wrench_sensor

    R_base_arm = np.array(T_base_arm(desc.mount).rotation)
    w_arm = np.concatenate([R_base_arm.T @ w_base[:3], R_base_arm.T @ w_base[3:]])
    kin = ArmKinematics(desc).update(np.array(q))
    got = wrench_sensor_from_tcp_force(w_arm, kin, R_base_arm)
    np.testing.assert_allclose(got, expected, atol=1e-9)


NORMAL = 1


@pytest.mark.parametrize(
    ("bits", "mode", "runtime", "scaling", "condition"),
    [
        (NORMAL, 7, 2, 1.0, RobotCondition.OK),
        (1 << 2, 7, 1, 1.0, RobotCondition.PROTECTIVE_STOP),
        (1 << 4, 7, 1, 1.0, RobotCondition.SAFEGUARD_STOP),
        (1 << 5, 7, 1, 1.0, RobotCondition.EMERGENCY_STOP),
        ((1 << 6) | (1 << 7), 3, 1, 1.0, RobotCondition.EMERGENCY_STOP),
        ((1 << 2) | (1 << 7), 7, 1, 1.0, RobotCondition.EMERGENCY_STOP),  # the worse one wins
        (1 << 9, 7, 1, 1.0, RobotCondition.FAULT),
        (1 << 8, 7, 1, 1.0, RobotCondition.FAULT),
        (NORMAL, 5, 1, 1.0, RobotCondition.FAULT),  # IDLE: brakes not released
        (NORMAL | (1 << 1), 7, 2, 1.0, RobotCondition.REDUCED_MODE),
        (NORMAL, 7, 1, 1.0, RobotCondition.PROGRAM_STOPPED),
        (NORMAL, 7, 2, 0.5, RobotCondition.SPEED_SLIDER),
    ],
)
def test_ur_status_names_each_state(
    bits: int, mode: int, runtime: int, scaling: float, condition: RobotCondition
) -> None:
    """Each UR state that must halt teaching is named; only a normal, running, playing robot
    at the speed scaling teaching started with is OK."""
    status = ur_status(bits, mode, runtime, scaling, 1.0)
    assert status.condition is condition
    assert status.ok == (condition is RobotCondition.OK)
    assert status.ok or status.text


def test_ur_status_without_program_for_robot_check() -> None:
    """robot-check runs no program: a stopped program is OK there, a protective stop is not."""
    assert ur_status(NORMAL, 7, 1, 1.0, 1.0, need_program=False).ok
    assert not ur_status(1 << 2, 7, 1, 1.0, 1.0, need_program=False).ok
