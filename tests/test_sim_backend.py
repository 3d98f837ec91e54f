"""The simulated CHIMERA: integration, limits, protective stops and the simulated FT sensor."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from teachapp.errors import InvalidInputError, RobotError
from teachapp.kinematics.mobile_manipulator import (
    FRAME_SENSOR,
    FRAME_TCP,
    RobotDescription,
    build_mobile_model,
    q_mobile,
)
from teachapp.robot.backend import RobotCommand
from teachapp.robot.sim import SimConfig, SimulatedChimera, start_pose_behind

DESC = RobotDescription.named("chimera-ur10")
Q0 = np.array([0.3, -1.9, 1.9, -1.57, -1.57, 0.0])


class ConstantHand:
    def __init__(self, wrench_world: np.ndarray) -> None:
        self.wrench = wrench_world

    def wrench_world(self, t_s: float, p: np.ndarray, R: np.ndarray) -> np.ndarray:
        return self.wrench


def make_sim(desc: RobotDescription = DESC, **kw: object) -> SimulatedChimera:
    sim = SimulatedChimera(desc, q0_rad=Q0, **kw)  # type: ignore[arg-type]
    sim.connect()
    return sim


def test_read_before_connect_is_a_robot_error() -> None:
    """A backend refuses to work before connect()."""
    sim = SimulatedChimera(DESC, q0_rad=Q0)
    with pytest.raises(RobotError):
        sim.read_state()


def test_joint_rates_integrate_and_the_clock_advances_one_period_per_command() -> None:
    """q(t) = q0 + q̇ t for constant rates; t advances by 1/rate per send_command."""
    sim = make_sim()
    qd = np.array([0.1, -0.2, 0.3, 0.0, 0.05, -0.4])
    for _ in range(250):
        applied = sim.send_command(RobotCommand(qd_rad_s=qd))
    state = sim.read_state()
    np.testing.assert_allclose(applied.qd_rad_s, qd)
    np.testing.assert_allclose(state.q_rad, Q0 + qd * 0.5, atol=1e-12)
    assert state.t_ns == 250 * 2_000_000


def test_base_follows_the_unicycle_arc_exactly() -> None:
    """Constant (v, ω) drives the base on a circle of radius v/ω (closed form), θ = ω t."""
    sim = make_sim()
    v, w, n = 0.4, 0.5, 1000  # [m/s], [rad/s], 2 s
    for _ in range(n):
        sim.send_command(RobotCommand(base_v_m_s=v, base_omega_rad_s=w))
    x, y, th = sim.read_state().base_pose_world
    t = n / 500.0
    assert th == pytest.approx(w * t)
    assert x == pytest.approx(v / w * math.sin(w * t), abs=1e-12)
    assert y == pytest.approx(v / w * (1 - math.cos(w * t)), abs=1e-12)


def test_joint_speed_over_the_limit_raises_a_latching_protective_stop() -> None:
    """Over qd_max: stop, nothing applied, and nothing moves until reset_protective_stop()."""
    sim = make_sim()
    limit = DESC.arm.qd_max_rad_s[2]
    qd = np.zeros(6)
    qd[2] = 1.01 * limit
    applied = sim.send_command(RobotCommand(qd_rad_s=qd, base_v_m_s=0.3))
    state = sim.read_state()
    assert state.protective_stop and "joint 3" in state.stop_reason
    assert np.all(applied.qd_rad_s == 0.0) and applied.base_v_m_s == 0.0
    q_stop = state.q_rad.copy()
    ok = np.full(6, 0.1)
    for _ in range(10):
        applied = sim.send_command(RobotCommand(qd_rad_s=ok, base_v_m_s=0.2))
    assert np.all(applied.qd_rad_s == 0.0)
    np.testing.assert_array_equal(sim.read_state().q_rad, q_stop)
    sim.reset_protective_stop()
    assert not sim.read_state().protective_stop
    sim.send_command(RobotCommand(qd_rad_s=ok))
    np.testing.assert_allclose(sim.read_state().q_rad, q_stop + ok * 0.002)


def test_a_speed_at_the_limit_is_accepted() -> None:
    """Exactly the limit is allowed (only 'over' stops)."""
    sim = make_sim()
    sim.send_command(RobotCommand(qd_rad_s=np.array(DESC.arm.qd_max_rad_s)))
    assert not sim.read_state().protective_stop


def test_non_finite_command_raises_a_protective_stop() -> None:
    """NaN in a command stops the robot instead of moving it."""
    sim = make_sim()
    applied = sim.send_command(RobotCommand(base_omega_rad_s=float("nan")))
    assert sim.read_state().protective_stop and applied.base_omega_rad_s == 0.0


def test_approaching_a_singularity_raises_a_protective_stop_and_leaving_is_allowed() -> None:
    """Driving q5 toward 0 stops below |sin q5| = 0.01; after reset, moving away is possible."""
    q = Q0.copy()
    q[4] = -0.05
    sim = SimulatedChimera(DESC, q0_rad=q)
    sim.connect()
    qd = np.zeros(6)
    qd[4] = 1.0  # toward 0
    for _ in range(100):
        sim.send_command(RobotCommand(qd_rad_s=qd))
        if sim.read_state().protective_stop:
            break
    state = sim.read_state()
    assert state.protective_stop and "wrist" in state.stop_reason
    assert abs(math.sin(state.q_rad[4])) < 0.01
    sim.reset_protective_stop()
    sim.send_command(RobotCommand(qd_rad_s=-qd))
    assert not sim.read_state().protective_stop


def test_joint_position_limits_are_never_passed() -> None:
    """A joint driven into its limit stops at it, exactly."""
    arm = DESC.arm.model_copy(update={"q_max_rad": [3.0, 3.0, 3.0, 3.0, 3.0, 0.1]})
    desc = RobotDescription(arm=arm, mount=DESC.mount)
    sim = make_sim(desc)
    qd = np.zeros(6)
    qd[5] = 1.0
    for _ in range(200):
        sim.send_command(RobotCommand(qd_rad_s=qd))
    assert sim.read_state().q_rad[5] == pytest.approx(0.1)
    assert not sim.read_state().protective_stop


def test_base_speed_is_clamped_to_the_mir_limits() -> None:
    """The base clamps ẋ and θ̇ to its limits (a MiR does not stop, it saturates)."""
    sim = make_sim(config=SimConfig(base_v_max_m_s=1.0, base_omega_max_rad_s=0.8))
    applied = sim.send_command(RobotCommand(base_v_m_s=3.0, base_omega_rad_s=-2.0))
    assert (applied.base_v_m_s, applied.base_omega_rad_s) == (1.0, -0.8)


def test_ft_sensor_reports_the_operator_wrench_in_the_sensor_frame() -> None:
    """The reading equals the world wrench at the TCP moved to the sensor (pinocchio oracle)."""
    desc = RobotDescription.named(
        "ur10",
        tcp_offset_flange_m=(0.0, 0.03, 0.12),
        sensor_offset_flange_m=(0.0, 0.0, 0.03),
        sensor_rpy_flange_rad=(0.0, 0.3, -1.1),
    )
    base_pose = np.array([1.0, -2.0, 0.7])
    wrench_world = np.array([3.0, -4.0, 5.0, 0.2, -0.1, 0.3])  # at the TCP, about the TCP
    sim = SimulatedChimera(
        desc, q0_rad=Q0, base_pose0_world=base_pose, operator=ConstantHand(wrench_world)
    )
    sim.connect()
    state = sim.read_state()
    model = build_mobile_model(desc)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q_mobile(base_pose, Q0))
    oMtcp = data.oMf[model.getFrameId(FRAME_TCP)]
    oMs = data.oMf[model.getFrameId(FRAME_SENSOR)]
    f, tau = wrench_world[:3], wrench_world[3:]
    at_world_origin = pin.Force(f, tau + np.cross(oMtcp.translation, f))
    expected = oMs.actInv(at_world_origin).vector
    np.testing.assert_allclose(state.wrench_sensor, expected, atol=1e-12)
    p_tcp, _ = sim.tcp_pose_world()
    np.testing.assert_allclose(p_tcp, oMtcp.translation, atol=1e-12)


def test_each_period_is_a_new_ft_sample_with_a_new_sequence_number() -> None:
    """wrench_seq increments once per period and not on repeated reads."""
    sim = make_sim()
    s0 = sim.read_state().wrench_seq
    assert sim.read_state().wrench_seq == s0
    sim.send_command(RobotCommand())
    sim.send_command(RobotCommand())
    assert sim.read_state().wrench_seq == s0 + 2


def test_start_pose_puts_the_ee_behind_the_arm_base_on_the_axis() -> None:
    """start_pose_behind: β = π (EE on −x_B behind O_M), r ≈ 0.52 m on chimera-ur10 (§4)."""
    from teachapp.kinematics.mobile_manipulator import ArmKinematics

    q = start_pose_behind(DESC)
    u = ArmKinematics(DESC).update(q).p_ee_arm_m
    assert abs(u[1]) < 1e-12 and u[0] < 0.0
    assert math.hypot(u[0], u[1]) == pytest.approx(0.52, abs=0.01)


def test_reset_rejects_poses_outside_the_limits() -> None:
    """A start pose outside the joint limits is invalid input."""
    with pytest.raises(InvalidInputError):
        SimulatedChimera(DESC, q0_rad=np.array([7.0, 0, 0, 0, 0, 0]))
