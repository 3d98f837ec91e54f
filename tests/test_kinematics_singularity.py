"""Singularities of the UR family: closed-form det J (Eq. 4–5), its factors and their zeros."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from teachapp.kinematics.arm_models import ARM_MODELS, MODEL_NAMES
from teachapp.kinematics.dh import dh_frames, jacobian_geometric_m, jacobian_plucker_m
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription
from teachapp.kinematics.singularity import (
    det_j_closed_form,
    nearest_singularity,
    shoulder_metric_m,
    shoulder_scale_m,
    singularity_report,
)

MOUNT = {
    "anchor_base_m": (-0.28, 0.0, 0.6),
    "mount_yaw_rad": -0.3,
    "tcp_offset_flange_m": (0.0, 0.02, 0.15),
}
angle = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)
angles = st.lists(angle, min_size=6, max_size=6).map(np.array)
models = st.sampled_from(MODEL_NAMES)


@settings(max_examples=150)
@given(name=models, q=angles)
def test_closed_form_det_equals_numeric_det(name: str, q: np.ndarray) -> None:
    """det J of the geometric flange Jacobian in Σ_M (LU, numpy) = a2·a3·sin q3·sin q5·S, and
    the Plücker Jacobian's det is its negative (CONTROL_SPEC §2.2), for every model."""
    arm = ARM_MODELS[name]
    closed = det_j_closed_form(arm, q)
    scale = abs(arm.a2 * arm.a3) * shoulder_scale_m(arm)
    assert np.linalg.det(jacobian_geometric_m(arm, q)) == pytest.approx(closed, abs=1e-13 * scale)
    assert np.linalg.det(jacobian_plucker_m(arm, q)) == pytest.approx(-closed, abs=1e-13 * scale)


@settings(max_examples=60)
@given(name=models, q=angles)
def test_tick_measures_equal_the_report_and_numeric_linear_algebra(
    name: str, q: np.ndarray
) -> None:
    """ArmKinematics.measures / update_full (Σ_B, TCP offset, mount yaw) give the numbers of
    the flange Jacobian in Σ_M: det J (numeric LU), √det(J Jᵀ), σ_min (SVD), the same as
    singularity_report; det J of the TCP-point Jacobian is the same (unimodular shift)."""
    desc = RobotDescription.named(name, **MOUNT)
    kin = ArmKinematics(desc)
    jac_m = jacobian_geometric_m(desc.arm, q)
    det = np.linalg.det(jac_m)
    manip = math.sqrt(max(np.linalg.det(jac_m @ jac_m.T), 0.0))
    sigma_min = np.linalg.svd(jac_m, compute_uv=False)[-1]
    state, full = kin.update_full(q)
    report = singularity_report(desc.arm, q)
    for m in (kin.measures(state), full, report):
        assert m.det_j == pytest.approx(det, abs=1e-12)
        assert m.manipulability == pytest.approx(manip, abs=1e-7)
        assert m.sigma_min == pytest.approx(sigma_min, abs=1e-12)
    assert np.linalg.det(state.jac_ee_base) == pytest.approx(det, abs=1e-12)
    assert full.nearest == report.nearest


def _assert_singular(name: str, q: np.ndarray, expected: str) -> None:
    arm = ARM_MODELS[name]
    report = singularity_report(arm, q)
    jac = jacobian_geometric_m(arm, q)
    assert abs(np.linalg.det(jac)) < 1e-12
    assert np.linalg.svd(jac, compute_uv=False)[-1] < 1e-9
    assert report.sigma_min < 1e-9
    assert report.nearest == expected
    kin = ArmKinematics(RobotDescription.named(name))
    assert kin.update_full(q)[1].nearest == expected


@settings(max_examples=40)
@given(name=models, q=angles, folded=st.booleans())
def test_elbow_singular_poses(name: str, q: np.ndarray, folded: bool) -> None:
    """q3 = 0 (stretched) or q3 = π (folded): det J = 0, σ_min = 0 and the nearest is elbow."""
    arm = ARM_MODELS[name]
    q[2] = math.pi if folded else 0.0
    assume(abs(math.sin(q[4])) > 1e-3 and abs(shoulder_metric_m(arm, q)) > 1e-3)
    _assert_singular(name, q, "elbow")


@settings(max_examples=40)
@given(name=models, q=angles, q5=st.sampled_from([0.0, math.pi, -math.pi]))
def test_wrist_singular_poses(name: str, q: np.ndarray, q5: float) -> None:
    """q5 = 0 or ±π (axes 4 and 6 parallel): det J = 0, σ_min = 0, nearest is wrist."""
    arm = ARM_MODELS[name]
    q[4] = q5
    assume(abs(math.sin(q[2])) > 1e-3 and abs(shoulder_metric_m(arm, q)) > 1e-3)
    _assert_singular(name, q, "wrist")


@settings(max_examples=60)
@given(
    name=models,
    q=angles,
    t=st.floats(-0.95, 0.95),
    branch=st.booleans(),
)
def test_shoulder_singular_poses_solved_for_q4(
    name: str, q: np.ndarray, t: float, branch: bool
) -> None:
    """Choose q2 so that A = a2 cos q2 + a3 cos(q2+q3) = t·d5, then solve S = 0 for q4:
    sin(q2+q3+q4) = −A/d5. At that pose det J = 0, σ_min = 0, nearest is shoulder and P56 lies
    on the cylinder x² + y² = d4² (the paper's observation, Section 2)."""
    arm = ARM_MODELS[name]
    q3 = q[2]
    # A(q2) = Re[(a2 + a3 e^{i q3}) e^{i q2}] = R cos(q2 + δ) with R e^{iδ} = a2 + a3 e^{i q3}
    z = arm.a2 + arm.a3 * complex(math.cos(q3), math.sin(q3))
    r, delta = abs(z), math.atan2(z.imag, z.real)
    assume(abs(t * arm.d5) < r)
    q[1] = math.acos(t * arm.d5 / r) - delta
    s = math.asin(-t)
    q[3] = (s if branch else math.pi - s) - q[1] - q3
    assert abs(shoulder_metric_m(arm, q)) < 1e-14
    assume(abs(math.sin(q3)) > 1e-3 and abs(math.sin(q[4])) > 1e-3)
    _assert_singular(name, q, "shoulder")
    p56 = dh_frames(arm, q)[5][:3, 3]
    assert math.hypot(p56[0], p56[1]) == pytest.approx(arm.d4, abs=1e-12)


@settings(max_examples=150)
@given(name=models, q=angles)
def test_p56_distance_from_axis_1_is_sqrt_d4_sq_plus_s_sq(name: str, q: np.ndarray) -> None:
    """ρ² = d4² + S²: the horizontal distance of P56 from axis 1, from the numpy DH chain in
    Σ_M and from ArmKinematics in Σ_B (axis 1 is the vertical through AP)."""
    arm = ARM_MODELS[name]
    s = shoulder_metric_m(arm, q)
    expected = math.sqrt(arm.d4**2 + s**2)
    p56 = dh_frames(arm, q)[5][:3, 3]
    assert math.hypot(p56[0], p56[1]) == pytest.approx(expected, abs=1e-12)
    state = ArmKinematics(RobotDescription.named(name, **MOUNT)).update(q)
    rel = state.p56_base_m - np.array(MOUNT["anchor_base_m"])
    assert math.hypot(rel[0], rel[1]) == pytest.approx(expected, abs=1e-12)
    assert state.shoulder_m == pytest.approx(s, abs=1e-15)


@settings(max_examples=100)
@given(
    name=models,
    elbow=st.floats(0, 1),
    wrist=st.floats(0, 1),
    shoulder=st.floats(-2, 2),
)
def test_nearest_is_the_smallest_normalised_distance(
    name: str, elbow: float, wrist: float, shoulder: float
) -> None:
    """nearest_singularity picks the smallest of |sin q3|, |sin q5|, |S| / (|a2|+|a3|+d5)."""
    arm = ARM_MODELS[name]
    scores = {"elbow": elbow, "wrist": wrist, "shoulder": abs(shoulder) / shoulder_scale_m(arm)}
    got = nearest_singularity(elbow, wrist, shoulder, shoulder_scale_m(arm))
    assert scores[got] == min(scores.values())


def test_shoulder_scale_is_the_largest_reachable_s() -> None:
    """|a2| + |a3| + d5 bounds |S| and is reached (q2 = 0, q3 = 0, q4 = −π/2 with UR signs):
    the normalised shoulder distance lies in [0, 1] like |sin q3| and |sin q5|."""
    for arm in ARM_MODELS.values():
        q = np.array([0.0, 0.0, 0.0, -math.pi / 2, 0.5, 0.0])
        assert abs(shoulder_metric_m(arm, q)) == pytest.approx(shoulder_scale_m(arm))
        grid = np.random.default_rng(0).uniform(-math.pi, math.pi, size=(2000, 6))
        assert max(abs(shoulder_metric_m(arm, g)) for g in grid) <= shoulder_scale_m(arm)


def test_report_positions_are_the_dh_frames() -> None:
    """singularity_report's p56 and flange are DH frame 5's and 6's origins in Σ_M, and its
    JSON dict carries every key of the CLI contract."""
    arm = ARM_MODELS["chimera-ur10"]
    q = np.array([0.3, -1.9, 1.9, -1.57, -1.57, 0.2])
    report = singularity_report(arm, q)
    frames = dh_frames(arm, q)
    np.testing.assert_allclose(report.p56_m, frames[5][:3, 3], atol=1e-15)
    np.testing.assert_allclose(report.flange_m, frames[6][:3, 3], atol=1e-15)
    keys = {"det_j", "elbow", "wrist", "shoulder", "manipulability", "sigma_min", "nearest"}
    assert keys | {"p56", "flange"} <= set(report.as_dict())
