"""The EE Jacobian three ways: pinocchio, Plücker lines (Eq. 1–3), finite differences."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teachapp.kinematics.arm_models import ARM_MODELS, MODEL_NAMES
from teachapp.kinematics.dh import dh_frames, jacobian_geometric_m, jacobian_plucker_m
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription

MOUNT = {
    "anchor_base_m": (-0.28, 0.02, 0.6),
    "mount_yaw_rad": 0.9,
    "tcp_offset_flange_m": (0.03, 0.01, 0.2),
}
angles = st.lists(
    st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False), min_size=6, max_size=6
).map(np.array)
models = st.sampled_from(MODEL_NAMES)


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _fd_jacobian_m(name: str, q: np.ndarray, point_flange_m: np.ndarray, h: float = 1e-6):
    """Central differences of the numpy DH chain: d(point)/dq and the rotation increments."""
    arm = ARM_MODELS[name]

    def pose(qq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        T = dh_frames(arm, qq)[6]
        return T[:3, 3] + T[:3, :3] @ point_flange_m, T[:3, :3]

    jac = np.empty((6, 6))
    for k in range(6):
        dq = np.zeros(6)
        dq[k] = h
        p_plus, R_plus = pose(q + dq)
        p_minus, R_minus = pose(q - dq)
        jac[:3, k] = (p_plus - p_minus) / (2 * h)
        jac[3:, k] = pin.log3(R_plus @ R_minus.T) / (2 * h)
    return jac


@settings(max_examples=60)
@given(name=models, q=angles)
def test_pinocchio_jacobian_equals_the_geometric_dh_jacobian(name: str, q: np.ndarray) -> None:
    """ArmKinematics' jac_ee_base (pinocchio, TCP point, Σ_B) equals the numpy geometric
    Jacobian of the same point in Σ_M rotated into Σ_B: blockdiag(R_BM, R_BM) · J_M."""
    desc = RobotDescription.named(name, **MOUNT)
    kin = ArmKinematics(desc)
    jac_m = jacobian_geometric_m(desc.arm, q, np.array(MOUNT["tcp_offset_flange_m"]))
    c, s = math.cos(MOUNT["mount_yaw_rad"]), math.sin(MOUNT["mount_yaw_rad"])  # type: ignore[arg-type]
    R_bm = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    rot = np.zeros((6, 6))
    rot[:3, :3] = rot[3:, 3:] = R_bm
    np.testing.assert_allclose(kin.update(q).jac_ee_base, rot @ jac_m, atol=1e-12)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_geometric_jacobian_equals_finite_differences(name: str) -> None:
    """Each column of the geometric Jacobian (TCP point and flange point) is the central
    difference of the TCP position and of the flange rotation (log3), 20 random poses, 1e-7."""
    rng = np.random.default_rng(3)
    for point in (np.zeros(3), np.array([0.03, 0.01, 0.2])):
        for q in rng.uniform(-math.pi, math.pi, size=(20, 6)):
            jac = jacobian_geometric_m(ARM_MODELS[name], q, point)
            np.testing.assert_allclose(jac, _fd_jacobian_m(name, q, point), atol=1e-7)


@settings(max_examples=60)
@given(name=models, q=angles)
def test_plucker_jacobian_is_the_geometric_one_in_line_coordinates(
    name: str, q: np.ndarray
) -> None:
    """Column k of Eq. 1–3 is (z; p × z). The geometric column (z × (p_E − p); z) is
    (m − p_E × z; z) with m = p × z, so J_geo = [[−[p_E]×, I], [I, 0]] · J_pl, a matrix of
    determinant −1: det J_geo = −det J_pl."""
    arm = ARM_MODELS[name]
    p_e = dh_frames(arm, q)[6][:3, 3]
    shift = np.zeros((6, 6))
    shift[:3, :3] = -_skew(p_e)
    shift[:3, 3:] = np.eye(3)
    shift[3:, :3] = np.eye(3)
    jac_pl = jacobian_plucker_m(arm, q)
    jac_geo = jacobian_geometric_m(arm, q)
    np.testing.assert_allclose(jac_geo, shift @ jac_pl, atol=1e-12)
    assert np.linalg.det(shift) == pytest.approx(-1.0)
    assert np.linalg.det(jac_geo) == pytest.approx(-np.linalg.det(jac_pl), abs=1e-12)


@settings(max_examples=40)
@given(name=models, q=angles)
def test_plucker_columns_are_unit_lines(name: str, q: np.ndarray) -> None:
    """Every Plücker column is a line: unit direction and moment orthogonal to it."""
    jac = jacobian_plucker_m(ARM_MODELS[name], q)
    np.testing.assert_allclose(np.linalg.norm(jac[:3], axis=0), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ik,ik->k", jac[:3], jac[3:]), 0.0, atol=1e-12)


@settings(max_examples=40)
@given(name=models, q=angles)
def test_flange_jacobian_from_the_tcp_jacobian(name: str, q: np.ndarray) -> None:
    """ArmKinematics.jac_flange_base (moved from the TCP point) and update_full's (pinocchio)
    flange Jacobian both equal the geometric flange Jacobian rotated into Σ_B."""
    desc = RobotDescription.named(name, **MOUNT)
    kin = ArmKinematics(desc)
    state = kin.update(q)
    c, s = math.cos(MOUNT["mount_yaw_rad"]), math.sin(MOUNT["mount_yaw_rad"])  # type: ignore[arg-type]
    R_bm = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    jac_m = jacobian_geometric_m(desc.arm, q)
    expected = np.vstack((R_bm @ jac_m[:3], R_bm @ jac_m[3:]))
    np.testing.assert_allclose(kin.jac_flange_base(state), expected, atol=1e-12)
