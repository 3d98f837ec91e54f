"""Guards that hold: the barrier profile against the paper's linear one, in closed form and in
closed-loop simulation (SimulatedChimera + ControlLoop + SafetySupervisor at 500 Hz).

Oracles: the closed-form equilibria (linear: |q3|* = t3 − F/k3; barrier:
d_min + k W² / (k W + F)), the defeat force k3 · t3, and the simulator's own singularity stop.
The operator force passes the supervisor's 2 N dead band, so the force the guard sees is F − 2 N.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teachapp.bench import holding
from teachapp.control.barrier import (
    BARRIER_CAP_FACTOR,
    BARRIER_MIN_FRACTION,
    barrier_equilibrium_distance,
    barrier_profile,
    linear_defeat_force,
    linear_equilibrium_distance,
    shoulder_guard_force,
)
from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription
from teachapp.safety.config import SafetyConfig

DEAD_BAND_N = SafetyConfig().dead_band_force_n
T3 = ControllerParams().t_elbow_rad  # 1.2 rad
K3 = ControllerParams().k_elbow_n_rad  # 30 N/rad
NO_KEEPOUT = SafetyConfig(elbow_keepout_rad=0.0, wrist_keepout_rad=0.0)
"""The supervisor without its elbow and wrist keep-outs: what holds is the guard alone."""


# --- the profile in closed form -------------------------------------------------------------
@settings(max_examples=200)
@given(depth=st.floats(0.0, 3.0), width=st.floats(0.05, 3.0), gain=st.floats(0.01, 1000.0))
def test_barrier_dominates_linear_and_is_monotone(depth: float, width: float, gain: float):
    """barrier(δ) ≥ linear(δ) = k δ (never softer than the paper), non-decreasing in δ, and
    capped at BARRIER_CAP_FACTOR · k · width."""
    b = barrier_profile(depth, width, gain)
    assert b >= min(gain * depth, BARRIER_CAP_FACTOR * gain * width) - 1e-9
    assert barrier_profile(depth * 1.01 + 1e-9, width, gain) >= b
    assert b <= BARRIER_CAP_FACTOR * gain * width * (1 + 1e-12)


@settings(max_examples=200)
@given(force=st.floats(0.0, 3000.0), width=st.floats(0.1, 3.0), gain=st.floats(0.1, 100.0))
def test_barrier_equilibrium_closed_form(force: float, width: float, gain: float):
    """The closed-form equilibrium distance x* solves barrier(width − x*) = F and lies beyond
    d_min = BARRIER_MIN_FRACTION · width for every force below the cap."""
    if force >= BARRIER_CAP_FACTOR * gain * width:
        return
    x = barrier_equilibrium_distance(force, width, gain)
    assert x > BARRIER_MIN_FRACTION * width
    assert barrier_profile(width - x, width, gain) == pytest.approx(force, rel=1e-7, abs=1e-9)


def test_barrier_engages_with_the_paper_slope() -> None:
    """At the threshold the barrier's slope is k (finite difference), like the linear guard."""
    eps = 1e-7
    assert barrier_profile(eps, T3, K3) / eps == pytest.approx(K3, rel=1e-5)


def test_linear_defeat_force_is_k3_t3() -> None:
    """The linear guard's equilibrium |q3| = t3 − F/k3 reaches 0 exactly at F = k3 t3 = 36 N."""
    f = linear_defeat_force(T3, K3)
    assert f == pytest.approx(36.0)
    assert linear_equilibrium_distance(f * (1 - 1e-9), T3, K3) > 0.0
    assert linear_equilibrium_distance(f, T3, K3) == 0.0


# --- closed loop (teachapp.bench.holding: sim + loop + supervisor at 500 Hz) ---------------
@pytest.mark.parametrize("force_n", [20.0, 30.0, 37.0])
def test_linear_elbow_settles_at_the_closed_form(force_n: float) -> None:
    """Linear guard, pull F below k3 t3: the elbow settles at |q3| = t3 − (F − dead band)/k3
    (the paper's equilibrium) within 1 mrad, and the base has not moved."""
    res = holding.elbow_pull("linear", force_n, 6.0, NO_KEEPOUT)
    assert not res.protective_stop
    expected = linear_equilibrium_distance(force_n - DEAD_BAND_N, T3, K3)
    assert res.final_distance == pytest.approx(expected, abs=1e-3)
    assert res.base_moved_m == 0.0


def test_linear_elbow_is_defeated_above_k3_t3() -> None:
    """Linear guard, pull 3 N above k3 t3 + dead band: the elbow runs into its singularity and
    the simulated UR raises its protective stop (the speed limits of the supervisor hold, the
    spring does not)."""
    force = linear_defeat_force(T3, K3) + DEAD_BAND_N + 3.0
    res = holding.elbow_pull("linear", force, 10.0, NO_KEEPOUT)
    assert res.protective_stop and "elbow" in res.stop_reason
    assert res.min_distance < 0.01


def test_barrier_elbow_holds_a_150_n_pull_for_10_s() -> None:
    """Barrier guard, 150 N pull along e_OE held 10 s: |q3| never below d_min = 0.12 rad (the
    supervisor's elbow keep-out is off: the guard alone holds), no protective stop, and the
    elbow settles at the closed-form equilibrium within 2 mrad."""
    res = holding.elbow_pull("barrier", 150.0, 10.0, NO_KEEPOUT)
    assert not res.protective_stop
    assert res.min_distance > BARRIER_MIN_FRACTION * T3
    expected = barrier_equilibrium_distance(150.0 - DEAD_BAND_N, T3, K3)
    assert res.final_distance == pytest.approx(expected, abs=2e-3)


WRIST_MIN_RAD = 0.05
"""The stated minimum distance of q5 from its singularity under the 20 N·m twist [rad]."""


def test_linear_wrist_is_defeated_by_a_20_nm_twist() -> None:
    """Linear guard (k5 = 1 N·m/rad), 20 N·m about the joint-5 axis: q5 reaches its singularity
    and the simulated UR stops."""
    res = holding.wrist_twist("linear", 20.0, 10.0, NO_KEEPOUT)
    assert res.protective_stop and "wrist" in res.stop_reason
    assert res.min_distance < 0.01


def test_barrier_wrist_holds_a_20_nm_twist_for_10_s() -> None:
    """Barrier guard, 20 N·m about the joint-5 axis held 10 s: q5 never comes within
    0.05 rad of 0 or ±π (wrist keep-out of the supervisor off) and no protective stop fires
    (the supervisor's shoulder keep-out stays on: the twist also drags the arm toward the
    shoulder singularity, which the wrist guard does not cover)."""
    res = holding.wrist_twist("barrier", 20.0, 10.0, SafetyConfig(wrist_keepout_rad=0.0))
    assert not res.protective_stop
    assert res.min_distance > WRIST_MIN_RAD


# --- shoulder guard -------------------------------------------------------------------------
@settings(max_examples=60)
@given(
    q1=st.floats(-3.0, 3.0),
    q2=st.floats(-3.0, 0.0),
    q3=st.floats(0.3, 2.8),
    q4=st.floats(-3.0, 3.0),
    q5=st.floats(-2.4, -0.7),
    q6=st.floats(-3.0, 3.0),
)
def test_shoulder_guard_pushes_away_from_the_shoulder_singularity(q1, q2, q3, q4, q5, q6):
    """Wherever it is active, the shoulder guard's force alone, through the admittance
    (ẋ = B_v⁻¹ f, no rotation) and q̇ = J⁻¹ ẋ, increases |S|: d|S|/dt > 0 (finite difference
    of the closed-form S along q̇). It never pushes toward the singularity."""
    desc = RobotDescription.named()
    kin = ArmKinematics(desc)
    q = np.array([q1, q2, q3, q4, q5, q6])
    state = kin.update(q)
    shoulder = state.shoulder_m
    o_m = np.array(desc.mount.anchor_base_m)
    p56 = state.p56_base_m
    fx, fy, fz, active = shoulder_guard_force(
        shoulder, p56[0], p56[1], o_m[0], o_m[1], 0.15, 300.0, barrier_profile
    )
    if not active or abs(shoulder) < 1e-4:
        return
    jac = state.jac_ee_base.copy()
    if abs(np.linalg.det(jac)) < 1e-6:
        return
    twist = np.array([fx, fy, fz, 0.0, 0.0, 0.0]) / 40.0  # B_v = 40 N·s/m
    qd = np.linalg.solve(jac, twist)
    h = 1e-6 / max(1.0, float(np.abs(qd).max()))
    s_next = kin.update(q + h * qd).shoulder_m
    assert abs(s_next) > abs(shoulder)


def test_shoulder_guard_holds_without_the_inner_circle() -> None:
    """Shoulder guard (t_S = 0.15 m, k_S = 300 N/m), EE pushed toward axis 1 with no inner
    circle, 10 s: the linear profile settles at |S| = t_S − F/k_S for 30 N and is defeated by
    100 N (> k_S t_S = 45 N: |S| → 0); the barrier holds 100 N and 300 N beyond its wall
    d_min = 0.015 m and settles at its closed form within 1 mm."""
    from teachapp.control.guards import linear_profile

    _, final = holding.shoulder_push(linear_profile, 30.0)
    assert final == pytest.approx(linear_equilibrium_distance(30.0, 0.15, 300.0), abs=1e-3)
    s_min, _ = holding.shoulder_push(linear_profile, 100.0)
    assert s_min < 0.005
    for force in (100.0, 300.0):
        s_min, final = holding.shoulder_push(barrier_profile, force)
        assert s_min > BARRIER_MIN_FRACTION * 0.15
        assert final == pytest.approx(barrier_equilibrium_distance(force, 0.15, 300.0), abs=1e-3)


@pytest.mark.parametrize(
    ("run", "profile", "load"),
    [
        (holding.elbow_pull, "linear", 500.0),
        (holding.elbow_pull, "barrier", 500.0),
        (holding.wrist_twist, "linear", 50.0),
        (holding.wrist_twist, "barrier", 50.0),
    ],
)
def test_keepouts_hold_loads_at_the_sensor_range(run, profile: str, load: float) -> None:
    """With the supervisor's defaults (keep-outs on), a 500 N elbow pull or a 50 N·m wrist twist
    (the sensor range) held 10 s never brings the joint closer than its keep-out (0.05 rad) and
    never trips the simulated UR's protective stop, whatever the guard profile."""
    res = run(profile, load, 10.0)
    assert not res.protective_stop
    cfg = SafetyConfig()
    keepout = cfg.elbow_keepout_rad if run is holding.elbow_pull else cfg.wrist_keepout_rad
    assert res.min_distance >= keepout - 1e-6
