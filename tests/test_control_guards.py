"""The guard laws (Eq. 11-21 as corrected in CONTROL_SPEC.md §3.6-3.7) and zone/spring pieces."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teachapp.control.guards import (
    GUARD_PROFILES,
    elbow_guard_force,
    get_profile,
    linear_profile,
    wrist_guard_torque,
)
from teachapp.control.projection import project_to_base
from teachapp.control.spring import spring_force
from teachapp.control.zones import zone_of

LO, HI, K5 = -2.45, -0.6, 1.0  # Table 1


@settings(max_examples=200)
@given(st.floats(-3 * math.pi, 3 * math.pi, allow_nan=False))
def test_wrist_torque_pushes_q5_into_its_band_and_is_zero_inside(q5: float) -> None:
    """τ5 is zero inside the band (mirrored for q5 > 0), else of the sign that leads back in."""
    tau, active = wrist_guard_torque(q5, LO, HI, K5, linear_profile)
    w = math.remainder(q5, 2 * math.pi)
    lo, hi = (LO, HI) if w < 0 else (-HI, -LO)
    if lo <= w <= hi:
        assert tau == 0.0 and not active
    else:
        assert active
        target = lo if w < lo else hi
        assert tau == pytest.approx(-K5 * (w - target))  # spring toward the nearest edge
        assert math.copysign(1.0, tau) == math.copysign(1.0, target - w)


def test_wrist_torque_is_antisymmetric_in_q5() -> None:
    """The mirrored band makes τ5(−q5) = −τ5(q5)."""
    for q5 in np.linspace(0.01, math.pi - 0.01, 50):
        a, _ = wrist_guard_torque(q5, LO, HI, K5, linear_profile)
        b, _ = wrist_guard_torque(-q5, LO, HI, K5, linear_profile)
        assert a == pytest.approx(-b)


@settings(max_examples=100)
@given(
    st.floats(-math.pi, math.pi, allow_nan=False),
    st.lists(st.floats(-1.5, 1.5, allow_nan=False), min_size=3, max_size=3),
)
def test_elbow_force_points_to_the_arm_base_with_linear_magnitude(
    q3: float, u: list[float]
) -> None:
    """f̃_q3 = −e_OE k3 (t3 − |q3|) when |q3| < t3, else 0 (Eq. 11 in UR's convention)."""
    ux, uy, uz = u
    n = math.sqrt(ux * ux + uy * uy + uz * uz)
    fx, fy, fz, active = elbow_guard_force(q3, ux, uy, uz, 1.2, 30.0, linear_profile)
    if abs(q3) >= 1.2 or n == 0.0:
        assert (fx, fy, fz) == (0.0, 0.0, 0.0)
        assert active == (abs(q3) < 1.2)
        return
    assert active
    mag = 30.0 * (1.2 - abs(q3))
    np.testing.assert_allclose([fx, fy, fz], -mag * np.array(u) / n, atol=1e-12)


def test_guard_profiles_are_selectable_by_name() -> None:
    """The registry holds 'linear' (the paper); an unknown name is an error naming valid ones."""
    assert GUARD_PROFILES["linear"] is linear_profile
    assert linear_profile(0.3, 1.2, 30.0) == pytest.approx(9.0)
    with pytest.raises(ValueError, match="linear"):
        get_profile("nope")


@settings(max_examples=100)
@given(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0))
def test_zones_and_springs_follow_the_two_circles(ux: float, uy: float) -> None:
    """mode from r against r_i/r_o; spring −k (r − r_border) e_r outside the ring (Eq. 10)."""
    mode, r, beta = zone_of(ux, uy, 0.48, 0.8)
    assert r == pytest.approx(math.hypot(ux, uy))
    expected = "pull" if r > 0.8 else "push" if r < 0.48 else "ur"
    assert mode == expected
    fx, fy = spring_force(mode, r, math.cos(beta), math.sin(beta), 0.48, 0.8, 140.0, 300.0)
    border, k = (0.8, 140.0) if mode == "pull" else (0.48, 300.0)
    if mode == "ur":
        assert (fx, fy) == (0.0, 0.0)
    else:
        np.testing.assert_allclose(
            [fx, fy], -k * (r - border) * np.array([math.cos(beta), math.sin(beta)]), atol=1e-12
        )


@settings(max_examples=100)
@given(
    st.floats(-math.pi, math.pi),
    st.floats(-40.0, 40.0),
    st.floats(-40.0, 40.0),
    st.sampled_from(["ur", "pull", "push"]),
)
def test_projection_is_the_radial_force_at_the_hitch(
    beta: float, fx: float, fy: float, mode: str
) -> None:
    """F_mir, τ_mir are the x-force and z-torque of f_r e_r at AP, only in the allowed direction."""
    ap = np.array([-0.28, 0.05, 0.6])
    e_r = np.array([math.cos(beta), math.sin(beta), 0.0])
    f_r, f_mir, tau_mir = project_to_base(fx, fy, e_r[0], e_r[1], mode, ap[0], ap[1])
    assert f_r == pytest.approx(fx * e_r[0] + fy * e_r[1])
    allowed = (mode == "pull" and f_r > 0) or (mode == "push" and f_r < 0)
    if not allowed:
        assert (f_mir, tau_mir) == (0.0, 0.0)
        return
    radial = f_r * e_r
    assert f_mir == pytest.approx(radial[0])
    assert tau_mir == pytest.approx(float(np.cross(ap, radial)[2]), abs=1e-12)
