"""The TCP speed limits of the command limiter: the TCP's world-frame speed and angular speed,
arm and base together, with the direction of the command kept.

Oracle: the TCP's twist is measured by central finite differences of the forward kinematics
(DH chain of the arm model, the mount as anchor + yaw, the base moved as a unicycle in Σ_W),
not through the Jacobian or any formula of the limiter.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from teachapp.kinematics.dh import dh_frames
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription
from teachapp.robot.backend import RobotCommand, RobotState
from teachapp.safety.config import SafetyConfig
from teachapp.safety.limits import CommandLimiter
from teachapp.safety.supervisor import SafetySupervisor

PERIOD_S = 0.002  # [s]
DESC = RobotDescription.named("ur10e", tcp_offset_flange_m=(0.0, 0.05, 0.15))
FAST = SafetyConfig(  # accelerations that never bind: one tick reaches the speed limit
    joint_accel_max_rad_s2=(1e7,) * 6,
    base_accel_max_m_s2=1e7,
    base_turn_accel_max_rad_s2=1e7,
    elbow_keepout_rad=0.0,
    wrist_keepout_rad=0.0,
    shoulder_keepout_m=0.0,
)


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def tcp_pose_world(q: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(p [m], R) of the TCP in Σ_W: base pose (x, y, θ), mount, DH chain, TCP offset."""
    T_m_f = dh_frames(DESC.arm, q)[6]
    p_m = T_m_f[:3, :3] @ np.array(DESC.mount.tcp_offset_flange_m) + T_m_f[:3, 3]
    R_b_m = _rz(DESC.mount.mount_yaw_rad)
    p_b = np.array(DESC.mount.anchor_base_m) + R_b_m @ p_m
    R_w_b = _rz(float(base[2]))
    p_w = np.array([base[0], base[1], 0.0]) + R_w_b @ p_b
    return p_w, R_w_b @ R_b_m @ T_m_f[:3, :3]


def tcp_twist_world_fd(q: np.ndarray, base: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """(|v| [m/s], |ω| [rad/s]) of the TCP in Σ_W under u = (q̇, ẋ, θ̇), by central differences
    of :func:`tcp_pose_world` (the base moves as a unicycle: ẋ along its heading)."""
    h = 1e-5  # [s]

    def moved(t: float) -> tuple[np.ndarray, np.ndarray]:
        # The exact unicycle arc, (v/ω)(sin θ(t) − sin θ₀, cos θ₀ − cos θ(t)), written as
        # v t (cos, sin)(θ₀ + ωt/2) · sin(ωt/2)/(ωt/2): the same, without the cancellation
        # that the difference form suffers for a tiny ω (ω = 7e-12 rad/s gave 0.79 m/s).
        half = u[7] * t / 2
        chord = 1.0 if half == 0.0 else math.sin(half) / half
        x = base[0] + u[6] * t * math.cos(base[2] + half) * chord
        y = base[1] + u[6] * t * math.sin(base[2] + half) * chord
        return tcp_pose_world(q + u[:6] * t, np.array([x, y, base[2] + u[7] * t]))

    (p1, R1), (p0, R0) = moved(h), moved(-h)
    v = (p1 - p0) / (2 * h)
    dR = R1 @ R0.T  # rotation over 2h; its angle / 2h = |ω|
    axis_sin = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / 2
    angle = math.atan2(float(np.linalg.norm(axis_sin)), (np.trace(dR) - 1.0) / 2.0)
    return float(np.linalg.norm(v)), angle / (2 * h)


JOINT = st.floats(-3.0, 3.0)
RATE = st.floats(-3.0, 3.0)


@settings(max_examples=60, deadline=None)
@given(
    q=st.lists(JOINT, min_size=6, max_size=6),
    qd=st.lists(RATE, min_size=6, max_size=6),
    v=st.floats(-1.0, 1.0),
    w=st.floats(-1.0, 1.0),
    heading=st.floats(-math.pi, math.pi),
)
# A local run drew a tiny turn rate beside a fast drive, where the oracle's arc once cancelled.
@example(q=[0.0] * 6, qd=[0.0] * 6, v=1.0, w=7.2351424996636005e-12, heading=0.25)
@example(q=[0.0] * 6, qd=[0.0] * 6, v=1.0, w=7.2351424996636005e-12, heading=1.0)
def test_limited_command_keeps_the_tcp_under_its_speed_limits_in_the_world_frame(
    q: list[float], qd: list[float], v: float, w: float, heading: float
) -> None:
    """For any configuration and command: the TCP of the limited command moves at most
    0.25 m/s and 1 rad/s in Σ_W (finite differences, arm and base together), the limited
    command is the asked one scaled by one factor (direction kept), and a command that was
    too fast is limited to exactly one of the bounds or to the joint/base box."""
    q_arr = np.array(q)
    u = np.array([*qd, v, w])
    kin = ArmKinematics(DESC).update(q_arr)
    lim = CommandLimiter(DESC.arm, FAST, PERIOD_S)
    out = np.array(lim.limit(u.tolist(), q, (kin.jac_ee_base, kin.p_ee_base_m)))
    base = np.array([0.3, -0.2, heading])
    speed, turn = tcp_twist_world_fd(q_arr, base, out)
    assert speed <= FAST.tcp_speed_max_m_s * (1 + 1e-6) + 1e-9
    assert turn <= FAST.tcp_angular_speed_max_rad_s * (1 + 1e-6) + 1e-9
    norm_u = float(np.linalg.norm(u))
    if norm_u > 1e-9:
        s = float(out @ u) / norm_u**2
        np.testing.assert_allclose(out, s * u, atol=1e-9)
        assert 0.0 <= s <= 1.0 + 1e-12
        speed_u, _ = tcp_twist_world_fd(q_arr, base, u)
        if s < 1.0 - 1e-9:  # scaled: some bound is reached exactly
            at_tcp = max(speed / FAST.tcp_speed_max_m_s, turn / FAST.tcp_angular_speed_max_rad_s)
            at_box = max(abs(out) / np.array(lim.u_max))
            assert max(at_tcp, at_box) > 1 - 1e-4
        else:
            assert speed_u <= FAST.tcp_speed_max_m_s * (1 + 1e-4)


def test_a_base_turn_alone_is_limited_by_the_speed_it_gives_the_tcp() -> None:
    """The arm still, the base turning at its own limit 0.5 rad/s: the TCP, about 0.75 m from
    the base centre, would move at ≈ 0.37 m/s in Σ_W; the limiter scales the turn so that it
    moves at 0.25 m/s (finite differences), the arm's command staying zero."""
    q = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
    kin = ArmKinematics(DESC).update(q)
    u = np.array([0, 0, 0, 0, 0, 0, 0.0, 0.5])
    speed_u, _ = tcp_twist_world_fd(q, np.zeros(3), u)
    assert speed_u > 0.35
    lim = CommandLimiter(DESC.arm, FAST, PERIOD_S)
    out = np.array(lim.limit(u.tolist(), q.tolist(), (kin.jac_ee_base, kin.p_ee_base_m)))
    speed, _ = tcp_twist_world_fd(q, np.zeros(3), out)
    assert math.isclose(speed, 0.25, rel_tol=1e-5)
    np.testing.assert_array_equal(out[:6], np.zeros(6))


def test_the_supervisor_applies_the_default_tcp_speed_limit_to_every_backend() -> None:
    """The supervisor (what every backend's loop runs) with its default config: a steady
    command that would move the TCP at ≈ 1 m/s settles, after the acceleration ramp, at
    0.25 m/s of TCP speed in Σ_W, direction kept."""
    sup = SafetySupervisor(DESC, SafetyConfig(), PERIOD_S)
    q = np.array([0.3, -1.6, 1.7, -1.57, -1.2, 0.2])
    kin = ArmKinematics(DESC).update(q)
    twist = np.array([0.6, -0.5, 0.5, 0.0, 0.0, 0.0])  # ≈ 0.92 m/s asked in Σ_B
    qd = np.linalg.solve(kin.jac_ee_base, twist)
    cmd = RobotCommand(qd_rad_s=qd, base_v_m_s=0.0, base_omega_rad_s=0.0)
    out = cmd
    for k in range(400):
        state = RobotState(
            t_ns=k * 2_000_000,
            q_rad=q,
            qd_rad_s=np.array(out.qd_rad_s),
            base_pose_world=np.zeros(3),
            base_twist_base=np.array([out.base_v_m_s, out.base_omega_rad_s]),
            wrench_sensor=np.zeros(6),
            wrench_seq=k,
        )
        assert sup.check_input(state, state.t_ns).ok
        out = sup.limit_command(cmd, state)
    u = np.array([*out.qd_rad_s, out.base_v_m_s, out.base_omega_rad_s])
    speed, _ = tcp_twist_world_fd(q, np.zeros(3), u)
    assert math.isclose(speed, 0.25, rel_tol=1e-4)
    np.testing.assert_allclose(u[:6] / np.linalg.norm(u[:6]), qd / np.linalg.norm(qd), atol=1e-9)
