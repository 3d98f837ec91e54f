"""Command limits (teachapp.safety.limits): speed, position and acceleration, direction kept.

Oracles: the limits themselves (box constraints), parallelism of vectors (cross products /
Cauchy-Schwarz equality), one-step Euler integration, the stopping distance v²/(2a), and the
EE velocity in Σ_W computed from the arm Jacobian and the base's rigid motion.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teachapp.kinematics.arm_models import ArmModel, get_arm_model
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription
from teachapp.safety.config import SafetyConfig
from teachapp.safety.limits import CommandLimiter, position_scale, rate_limit, speed_scale

PERIOD_S = 0.002  # [s]
finite = st.floats(-50.0, 50.0, allow_nan=False, allow_infinity=False)
u8 = st.lists(finite, min_size=8, max_size=8)
q6 = st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6)


def _parallel_same_sign(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> bool:
    """a = s b for some s ≥ 0 (Cauchy-Schwarz equality with a non-negative dot product)."""
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < 1e-12 or nb < 1e-12:
        return True
    return bool(float(a @ b) >= (1.0 - tol) * na * nb)


def _narrow_arm(half_range_rad: float = 1.0) -> ArmModel:
    """chimera-ur10 with joint limits ±half_range, so position limits matter in a test."""
    base = get_arm_model("chimera-ur10")
    return base.model_copy(
        update={"q_min_rad": [-half_range_rad] * 6, "q_max_rad": [half_range_rad] * 6}
    )


@settings(max_examples=150)
@given(u=u8)
def test_speed_scale_keeps_direction_and_box(u: list[float]) -> None:
    """speed_scale gives s ∈ (0, 1] with s·u inside the speed box and s = 1 when u already is."""
    u_max = [1.9, 1.9, 2.8, 2.8, 2.8, 2.8, 0.5, 0.5]
    s = speed_scale(u, u_max)
    assert 0.0 < s <= 1.0
    scaled = [s * x for x in u]
    assert all(abs(x) <= m * (1 + 1e-12) for x, m in zip(scaled, u_max, strict=True))
    if all(abs(x) <= m for x, m in zip(u, u_max, strict=True)):
        assert s == 1.0
    else:  # the tightest component sits exactly on its limit
        assert max(abs(x) / m for x, m in zip(scaled, u_max, strict=True)) == pytest.approx(
            1.0, rel=1e-12
        )


@settings(max_examples=150)
@given(prev=u8, target=u8)
def test_rate_limit_bounded_step_along_the_change(prev: list[float], target: list[float]) -> None:
    """|out − prev|_k ≤ a_k dt for every k, and out − prev is parallel to target − prev."""
    step = [0.01, 0.01, 0.02, 0.02, 0.02, 0.02, 0.002, 0.004]
    out = rate_limit(prev, target, step)
    d_out = np.subtract(out, prev)
    assert np.all(np.abs(d_out) <= np.array(step) * (1 + 1e-9))
    assert _parallel_same_sign(d_out, np.subtract(target, prev))
    if np.all(np.abs(np.subtract(target, prev)) <= step):
        assert np.allclose(out, target, rtol=0, atol=1e-12)


@settings(max_examples=150)
@given(
    qd=st.lists(finite, min_size=6, max_size=6),
    q=st.lists(st.floats(-1.2, 1.2), min_size=6, max_size=6),
    accel=st.floats(0.5, 50.0),
)
def test_position_scale_one_euler_step_never_crosses(
    qd: list[float], q: list[float], accel: float
) -> None:
    """After scaling, one Euler step q + s q̇ dt from inside [lo, hi] stays inside, and a joint at
    or beyond a limit never moves further out."""
    lo, hi = [-1.0] * 6, [1.0] * 6
    s = position_scale([*qd, 0.0, 0.0], q, lo, hi, [accel] * 6, PERIOD_S)
    assert 0.0 <= s <= 1.0
    for k in range(6):
        q_next = q[k] + s * qd[k] * PERIOD_S
        if lo[k] <= q[k] <= hi[k]:
            assert lo[k] - 1e-12 <= q_next <= hi[k] + 1e-12
        elif q[k] > hi[k]:
            assert q_next <= q[k] + 1e-15
        else:
            assert q_next >= q[k] - 1e-15


def test_braking_reaches_the_limit_with_zero_velocity() -> None:
    """Driving one joint at full speed into its limit stops it at the limit (not beyond), at a
    deceleration within 20 % of the acceleration limit (no jolt), with (near) zero velocity."""
    arm = _narrow_arm(1.0)
    cfg = SafetyConfig(joint_position_margin_rad=0.05)
    lim = CommandLimiter(arm, cfg, PERIOD_S)
    q = [0.0] * 6
    hi = 1.0 - 0.05
    qd_hist = []
    for _ in range(3000):
        out = lim.limit([10.0, 0, 0, 0, 0, 0, 0, 0], q)
        q[0] += out[0] * PERIOD_S
        qd_hist.append(out[0])
        assert q[0] <= hi + 1e-12
    assert abs(q[0] - hi) < 1e-4
    assert abs(qd_hist[-1]) < 1e-3
    decel = -np.diff(qd_hist) / PERIOD_S
    a = cfg.joint_accel_max_rad_s2[0]
    assert decel.max() <= 1.2 * a  # the discrete braking curve: about a, never a jolt


@settings(max_examples=40)
@given(
    commands=st.lists(u8, min_size=1, max_size=60),
    q0=st.lists(st.floats(-0.9, 0.9), min_size=6, max_size=6),
    fraction=st.floats(0.1, 1.0),
    accel=st.floats(0.5, 30.0),
    margin=st.floats(0.0, 0.3),
)
def test_closed_loop_limits_hold(
    commands: list[list[float]], q0: list[float], fraction: float, accel: float, margin: float
) -> None:
    """Closed loop (Euler integration of the output at dt), random commands and configs: every
    output is finite, inside the speed box, changes by at most a·dt unless a position limit
    forces braking, and q never leaves [q_min + margin, q_max − margin] once inside."""
    arm = _narrow_arm(1.0)
    cfg = SafetyConfig(
        joint_speed_fraction=fraction,
        joint_accel_max_rad_s2=(accel,) * 6,
        joint_position_margin_rad=margin,
    )
    lim = CommandLimiter(arm, cfg, PERIOD_S)
    lo, hi = -1.0 + margin, 1.0 - margin
    q = [min(max(x, lo), hi) for x in q0]
    u_max = np.array([fraction * v for v in arm.qd_max_rad_s] + [0.5, 0.5])
    step = np.array([accel] * 6 + [1.0, 1.0]) * PERIOD_S
    prev = np.zeros(8)
    for raw in commands * 5:
        out = np.array(lim.limit(list(raw), q))
        assert np.all(np.isfinite(out))
        assert np.all(np.abs(out) <= u_max * (1 + 1e-9))
        if lim.last_position_scale == 1.0:
            assert np.all(np.abs(out - prev) <= step * (1 + 1e-9))
        for k in range(6):
            q[k] += out[k] * PERIOD_S
            assert lo - 1e-9 <= q[k] <= hi + 1e-9
        prev = out


def _ee_velocity_world(kin: ArmKinematics, q: np.ndarray, theta: float, u: np.ndarray):
    """EE linear velocity in Σ_W: R(θ) (J_v q̇ + (ẋ, 0, 0) + θ̇ ẑ × p_E) (rigid base motion)."""
    arm_state = kin.update(q)
    v_base = arm_state.jac_ee_base[:3] @ u[:6]
    p = arm_state.p_ee_base_m
    v_base = v_base + np.array([u[6], 0.0, 0.0]) + u[7] * np.array([-p[1], p[0], 0.0])
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    omega = arm_state.jac_ee_base[3:] @ u[:6] + np.array([0.0, 0.0, u[7]])
    return np.concatenate((rot @ v_base, rot @ omega))


@settings(max_examples=60)
@given(u=u8, q=q6, theta=st.floats(-3.0, 3.0))
def test_limited_command_moves_the_ee_the_way_asked(u: list[float], q: list[float], theta: float):
    """From rest, the limited command (speed, base, acceleration) moves the EE in Σ_W along the
    same direction (linear and angular together) as the raw command: arm and base are scaled
    together, never clipped one by one."""
    desc = RobotDescription.named("chimera-ur10")
    lim = CommandLimiter(desc.arm, SafetyConfig(), PERIOD_S)
    kin = ArmKinematics(desc)
    q_arr = np.array(q)
    out = np.array(lim.limit(list(u), q))
    raw_twist = _ee_velocity_world(kin, q_arr, theta, np.array(u))
    out_twist = _ee_velocity_world(kin, q_arr, theta, out)
    assert _parallel_same_sign(out_twist, raw_twist, tol=1e-9)
    assert _parallel_same_sign(out, np.array(u), tol=1e-12)


def test_clipping_joints_independently_would_bend_the_direction() -> None:
    """Control for the test above: per-joint clipping of the same command changes the EE
    direction, so the parallelism test can fail."""
    desc = RobotDescription.named("chimera-ur10")
    kin = ArmKinematics(desc)
    q = np.array([0.3, -1.9, 1.9, -1.57, -1.57, 0.0])
    u = np.array([4.0, 0.5, -0.3, 0.2, 0.1, 0.0, 0.0, 0.0])
    clipped = np.clip(u, -1.885, 1.885)
    assert not _parallel_same_sign(
        _ee_velocity_world(kin, q, 0.0, clipped), _ee_velocity_world(kin, q, 0.0, u), tol=1e-6
    )


def test_halt_ramps_down_at_the_acceleration_limit() -> None:
    """A zero command after full speed stops every component in the same tick, after
    ⌈max_k |u_k| / (a_k dt)⌉ ticks, decreasing monotonically and keeping the direction."""
    desc = RobotDescription.named("chimera-ur10")
    cfg = SafetyConfig()
    lim = CommandLimiter(desc.arm, cfg, PERIOD_S)
    q = [0.0, -1.9, 1.9, -1.57, -1.57, 0.0]
    cruise = [1.0, -0.5, 0.3, 0.0, 0.2, 0.0, 0.3, 0.1]
    for _ in range(1000):
        out = lim.limit(cruise, q)
    assert np.allclose(out, cruise)
    a = np.array([*cfg.joint_accel_max_rad_s2, cfg.base_accel_max_m_s2, 1.0])
    expected_ticks = math.ceil(max(abs(np.array(cruise)) / (a * PERIOD_S)) - 1e-9)
    hist = [np.array(out)]
    for _ in range(expected_ticks + 5):
        hist.append(np.array(lim.limit([0.0] * 8, q)))
    norms = [float(np.linalg.norm(h)) for h in hist]
    assert all(n2 <= n1 + 1e-15 for n1, n2 in itertools.pairwise(norms))
    assert norms[expected_ticks] == 0.0 and norms[expected_ticks - 1] > 0.0
    assert all(_parallel_same_sign(h, np.array(cruise)) for h in hist)


@settings(max_examples=30)
@given(
    commands=st.lists(
        st.lists(st.floats(-5.0, 5.0), min_size=8, max_size=8), min_size=1, max_size=30
    ),
    q3=st.floats(0.06, 0.5),
    q5=st.floats(-0.5, -0.06),
    q2=st.floats(-2.5, -0.5),
)
def test_singularity_keepouts_are_never_crossed(
    commands: list[list[float]], q3: float, q5: float, q2: float
) -> None:
    """Closed loop from outside the keep-outs (random commands, Euler at dt): |q3| stays ≥ the
    elbow keep-out, q5 stays that far from 0 and ±π, and |S| (closed form) never falls below
    the shoulder keep-out once above it."""
    from teachapp.kinematics.singularity import shoulder_metric_m

    desc = RobotDescription.named("chimera-ur10")
    cfg = SafetyConfig()
    lim = CommandLimiter(desc.arm, cfg, PERIOD_S)
    q = np.array([0.0, q2, q3, -1.0, q5, 0.0])
    s0 = abs(shoulder_metric_m(desc.arm, q))
    for raw in commands * 10:
        out = lim.limit(list(raw), q.tolist())
        q = q + np.array(out[:6]) * PERIOD_S
        assert abs(q[2]) >= cfg.elbow_keepout_rad - 1e-9
        assert abs(math.remainder(q[4], math.pi)) >= cfg.wrist_keepout_rad - 1e-9
        if s0 > cfg.shoulder_keepout_m:
            # S is not linear in q: one Euler step may overshoot by O(|q̇|² dt²).
            assert abs(shoulder_metric_m(desc.arm, q)) >= cfg.shoulder_keepout_m - 1e-5
