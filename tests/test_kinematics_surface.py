"""The shoulder-singularity surface in half-tangent space (paper Eq. 4–5, Figure 1)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teachapp.kinematics.arm_models import ARM_MODELS, MODEL_NAMES
from teachapp.kinematics.dh import jacobian_geometric_m
from teachapp.kinematics.singularity import shoulder_metric_m
from teachapp.kinematics.surface import (
    half_tangent_bracket,
    shoulder_surface_v2,
    shoulder_surface_v4,
)

half_tangent = st.floats(-20.0, 20.0, allow_nan=False)
models = st.sampled_from(MODEL_NAMES)


def _eq4_bracket(a2: float, a3: float, d5: float, v2: float, v3: float, v4: float) -> float:
    """The shoulder bracket of Eq. 4, transcribed here from the paper."""
    return (
        (v4**2 + 1) * (v3**2 + 1) * (v2 - 1) * (v2 + 1) * a2
        - (v4**2 + 1) * (v2 * v3 + v2 + v3 - 1) * (v2 * v3 - v2 - v3 - 1) * a3
        - 2 * (v2 * v3 + v2 * v4 + v3 * v4 - 1) * (v2 * v3 * v4 - v2 - v3 - v4) * d5
    )


def _q(v2: float, v3: float, v4: float, q1: float = 0.4, q5: float = 1.1) -> np.ndarray:
    return np.array([q1, 2 * math.atan(v2), 2 * math.atan(v3), 2 * math.atan(v4), q5, -0.3])


@settings(max_examples=150)
@given(name=models, v2=half_tangent, v3=half_tangent, v4=half_tangent)
def test_eq4_bracket_is_minus_s_times_positive_factors(
    name: str, v2: float, v3: float, v4: float
) -> None:
    """With UR-signed a2, a3 (< 0) and d5, Eq. 4's bracket is −(1+v2²)(1+v3²)(1+v4²) · S
    (CONTROL_SPEC §2.2), and the module's transcription agrees with this one."""
    arm = ARM_MODELS[name]
    s = shoulder_metric_m(arm, _q(v2, v3, v4))
    factor = (1 + v2**2) * (1 + v3**2) * (1 + v4**2)
    bracket = _eq4_bracket(arm.a2, arm.a3, arm.d5, v2, v3, v4)
    assert bracket == pytest.approx(-factor * s, rel=1e-9, abs=1e-9 * factor)
    assert half_tangent_bracket(arm, v2, v3, v4) == pytest.approx(bracket, rel=1e-12, abs=1e-12)


def test_printed_eq5_is_the_mirrored_convention() -> None:
    """Eq. 5 as printed (positive 0.6127, 0.5716, 0.2314 = 2·d5) equals (1+v2²)(1+v3²)(1+v4²)·S
    of chimera-ur10 at the negated joint angles: the paper's mirrored convention is q → −q."""
    arm = ARM_MODELS["chimera-ur10"]
    rng = np.random.default_rng(5)
    for v2, v3, v4 in rng.uniform(-3, 3, size=(50, 3)):
        eq5 = (
            0.6127 * (v4**2 + 1) * (v3**2 + 1) * (v2 - 1) * (v2 + 1)
            - 0.5716 * (v4**2 + 1) * (v2 * v3 + v2 + v3 - 1) * (v2 * v3 - v2 - v3 - 1)
            - 0.2314 * (v2 * v3 + v2 * v4 + v3 * v4 - 1) * (v2 * v3 * v4 - v2 - v3 - v4)
        )
        factor = (1 + v2**2) * (1 + v3**2) * (1 + v4**2)
        s_mirrored = shoulder_metric_m(arm, -_q(v2, v3, v4))
        assert eq5 == pytest.approx(factor * s_mirrored, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_surface_points_are_singular_poses(name: str) -> None:
    """Every point of both sheets v4(v2, v3) and v2(v3, v4) is a zero of Eq. 4's bracket and a
    pose where the numeric flange Jacobian is singular (σ_min < 1e-9)."""
    arm = ARM_MODELS[name]
    grid = np.linspace(-3, 3, 31)
    a, b = np.meshgrid(grid, grid)
    points = []
    for v4 in shoulder_surface_v4(arm, a, b):
        ok = np.isfinite(v4)
        points += list(zip(a[ok], b[ok], v4[ok], strict=True))
    for v2 in shoulder_surface_v2(arm, a, b):
        ok = np.isfinite(v2)
        points += list(zip(v2[ok], a[ok], b[ok], strict=True))
    assert len(points) > 1000
    for v2, v3, v4 in points[::7]:
        factor = (1 + v2**2) * (1 + v3**2) * (1 + v4**2)
        assert abs(_eq4_bracket(arm.a2, arm.a3, arm.d5, v2, v3, v4)) < 1e-12 * factor
        sv = np.linalg.svd(jacobian_geometric_m(arm, _q(v2, v3, v4)), compute_uv=False)
        assert sv[-1] < 1e-9


@settings(max_examples=100)
@given(name=models, v2=half_tangent, v3=half_tangent)
def test_v4_has_two_roots_exactly_where_p56_can_reach_the_cylinder(
    name: str, v2: float, v3: float
) -> None:
    """S = 0 has real roots v4 iff |a2 cos q2 + a3 cos(q2+q3)| ≤ d5: checked against a dense
    scan of S over q4 ∈ (−π, π) for a sign change."""
    arm = ARM_MODELS[name]
    q2, q3 = 2 * math.atan(v2), 2 * math.atan(v3)
    big_a = arm.a2 * math.cos(q2) + arm.a3 * math.cos(q2 + q3)
    if abs(abs(big_a) - arm.d5) < 1e-6:
        return  # tangent case: numerically ambiguous
    q4 = np.linspace(-math.pi, math.pi, 4001)
    s = big_a + arm.d5 * np.sin(q2 + q3 + q4)
    has_zero = bool(np.any(np.sign(s[:-1]) != np.sign(s[1:])))
    v4_a, v4_b = shoulder_surface_v4(arm, np.array(v2), np.array(v3))
    assert bool(np.isfinite(v4_a) or np.isfinite(v4_b)) == has_zero
