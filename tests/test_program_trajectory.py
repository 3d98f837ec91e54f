"""The time law of the waypoint program: trapezoids, joint lines, unicycle base moves."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teachapp.errors import InvalidInputError
from teachapp.kinematics.arm_models import get_arm_model
from teachapp.program.profiles import Trapezoid
from teachapp.program.trajectory import (
    BASE_DRIVE_EPS_M,
    ProgramLimits,
    base_moves,
    base_phases,
    base_pose_along,
    plan_program,
    wrap_angle,
)

ARM = get_arm_model("chimera-ur10")
Q0 = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
positive = st.floats(0.05, 5.0)


@settings(max_examples=60, deadline=None)
@given(distance=st.floats(0.0, 10.0), v=positive, a=positive)
def test_trapezoid_meets_its_limits_and_ends(distance: float, v: float, a: float) -> None:
    """s(0) = 0, s(T) = D, |ṡ| ≤ V, |s̈| ≤ A (finite differences), ṡ continuous, and T is the
    closed-form minimum time."""
    p = Trapezoid.fastest(distance, v, a)
    t_min = distance / v + v / a if distance >= v * v / a else 2 * math.sqrt(distance / a)
    assert math.isclose(p.duration_s, t_min, rel_tol=1e-12, abs_tol=1e-15)
    ts = np.linspace(0.0, p.duration_s, 2001)
    s = np.array([p.position(t) for t in ts])
    sd = np.array([p.velocity(t) for t in ts])
    assert s[0] == 0.0 and math.isclose(s[-1], distance, rel_tol=1e-12, abs_tol=1e-15)
    assert np.all(np.abs(sd) <= v * (1 + 1e-12))
    if p.duration_s > 0:
        dt = ts[1] - ts[0]
        assert np.all(np.abs(np.diff(sd)) <= a * dt * (1 + 1e-9) + 1e-12)  # |s̈| ≤ A, ṡ continuous
        # position is the integral of the velocity (trapezoid rule, exact up to dt²)
        integral = np.concatenate(([0.0], np.cumsum(0.5 * (sd[1:] + sd[:-1]) * dt)))
        assert np.max(np.abs(integral - s)) <= 2 * a * dt * dt + 1e-12  # error only at the kinks


@settings(max_examples=40, deadline=None)
@given(distance=st.floats(0.01, 5.0), v=positive, a=positive, extra=st.floats(0.0, 5.0))
def test_stretched_trapezoid_takes_the_asked_time(
    distance: float, v: float, a: float, extra: float
) -> None:
    """A stretched profile ends at D exactly at the longer duration, with the same acceleration
    and a lower peak speed."""
    p = Trapezoid.fastest(distance, v, a)
    q = p.stretched(p.duration_s + extra)
    assert math.isclose(q.duration_s, p.duration_s + extra, rel_tol=1e-12)
    assert math.isclose(q.position(q.duration_s), distance, rel_tol=1e-12)
    assert math.isclose(q.position(q.duration_s - 1e-9), distance, rel_tol=1e-6)
    assert q.v_peak <= p.v_peak * (1 + 1e-12) and q.accel == p.accel
    mid = 0.5 * q.duration_s
    assert math.isclose(q.position(mid), 0.5 * distance, rel_tol=1e-9)  # symmetric


def test_joint_line_respects_every_joint_limit() -> None:
    """On a planned move every joint stays within its speed and acceleration limit, the leading
    joint reaches its limit, and all joints move on the straight line (start and stop together)."""
    limits = ProgramLimits.for_arm(ARM)
    q1 = Q0 + np.array([1.2, 0.3, -0.4, 0.2, 0.6, 2.0])
    plan = plan_program(ARM, Q0, np.zeros(3), [q1], [np.zeros(3)], limits)
    dt = 1e-3
    ts = np.arange(0.0, plan.segments[0].move_s + dt, dt)
    q = np.array([plan.reference(t)[0] for t in ts])
    qd = np.diff(q, axis=0) / dt
    qdd = np.diff(qd, axis=0) / dt
    assert np.all(np.abs(qd) <= np.array(limits.qd_max_rad_s) * (1 + 1e-6))
    assert np.all(np.abs(qdd) <= np.array(limits.qdd_max_rad_s2) * (1 + 1e-3) + 1e-6)
    lead = int(np.argmax(np.abs(q1 - Q0) / np.array(limits.qd_max_rad_s)))
    assert np.max(np.abs(qd[:, lead])) >= 0.99 * limits.qd_max_rad_s[lead]
    frac = (q - Q0) / (q1 - Q0)  # the same path fraction for every joint at every instant
    assert np.allclose(frac, frac[:, :1], atol=1e-9)
    assert np.allclose(q[-1], q1, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    start=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-10, 10)),
    goal=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-10, 10)),
)
def test_base_move_reaches_the_goal_within_limits(
    start: tuple[float, float, float], goal: tuple[float, float, float]
) -> None:
    """Turn–drive–turn ends at the goal position and heading (mod 2π), each turn is the shortest
    (≤ π/2 before driving, ≤ π after), and speeds stay within the base limits; the path is
    non-holonomic (no sideways motion)."""
    limits = ProgramLimits.for_arm(ARM)
    phases = base_phases(np.array(start), np.array(goal), limits)
    total = sum(p.profile.duration_s for p in phases)
    end = base_pose_along(np.array(start), phases, total + 1.0)
    dist = math.hypot(goal[0] - start[0], goal[1] - start[1])
    # moves shorter than BASE_DRIVE_EPS_M are a pure turn: the offset (< 0.1 mm) stays
    tol = dist + 1e-12 if dist < BASE_DRIVE_EPS_M else 1e-9
    assert math.hypot(end[0] - goal[0], end[1] - goal[1]) <= tol
    assert abs(wrap_angle(end[2] - goal[2])) < 1e-9
    turns = [p for p in phases if p.kind == "turn"]
    if len(phases) == 3:
        assert turns[0].profile.distance <= math.pi / 2 + 1e-12
    assert all(t.profile.distance <= math.pi + 1e-12 for t in turns)
    for p in phases:
        vmax = limits.base_v_max_m_s if p.kind == "drive" else limits.base_omega_max_rad_s
        assert p.profile.v_peak <= vmax * (1 + 1e-12)
    ts = np.linspace(0.0, total, 400)
    poses = np.array([base_pose_along(np.array(start), phases, t) for t in ts])
    vel = np.diff(poses[:, :2], axis=0)
    heading = poses[:-1, 2]
    sideways = -np.sin(heading) * vel[:, 0] + np.cos(heading) * vel[:, 1]
    assert np.max(np.abs(sideways)) < 1e-3 * max(np.max(np.abs(vel)), 1e-12) + 1e-9


def test_singular_joint_line_is_refused() -> None:
    """A joint move whose straight line crosses sin q5 = 0 is refused with a clear message."""
    q1 = Q0.copy()
    q1[4] = +1.57  # q5 from −1.57 to +1.57 passes 0: the wrist singularity
    with pytest.raises(InvalidInputError, match="wrist"):
        plan_program(ARM, Q0, np.zeros(3), [q1], [np.zeros(3)], ProgramLimits.for_arm(ARM))


def test_speed_scale_is_validated() -> None:
    with pytest.raises(InvalidInputError, match="speed scale"):
        ProgramLimits.for_arm(ARM, speed_scale=0.0)


def test_a_base_moves_only_beyond_a_millimetre_or_a_milliradian_across_pi() -> None:
    """One rule for executor, ``run --robot ur`` and URScript: a turn across ±π is short."""
    assert not base_moves((1.0, 2.0, math.pi - 1e-4), (1.0005, 2.0, -math.pi + 1e-4))
    assert base_moves((1.0, 2.0, math.pi - 1e-3), (1.0, 2.0, -math.pi + 1e-3))
    assert base_moves((0.0, 0.0, 0.0), (0.0008, 0.0008, 0.0))  # 1.13 mm
    assert not base_moves(np.array([0.0, 0.0, 0.0]), (0.0007, 0.0007, 0.0))  # 0.99 mm
