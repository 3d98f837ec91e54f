"""teachapp.geometry.rotation against pinocchio (an independent implementation: Eigen's
quaternions, ``exp3``, ``rpyToMatrix``) and the algebraic laws of unit quaternions."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from teachapp.geometry.rotation import (
    matrix_about_z,
    matrix_from_quat_xyzw,
    quat_wxyz_about_z,
    quat_wxyz_from_matrix,
    quat_wxyz_multiply,
    quat_xyzw_about_axis,
    quat_xyzw_about_z,
    quat_xyzw_conjugate,
    quat_xyzw_from_matrix,
    quat_xyzw_from_rpy,
    quat_xyzw_multiply,
    quat_xyzw_turned_about_z,
    wxyz_to_xyzw,
    xyzw_to_wxyz,
    yaw_of_quat_xyzw,
)

component = st.floats(-1.0, 1.0, allow_nan=False)
angle = st.floats(-3 * math.pi, 3 * math.pi, allow_nan=False)


@st.composite
def unit_quats_xyzw(draw: st.DrawFn) -> np.ndarray:
    """A unit quaternion (x, y, z, w), either sign of w."""
    q = np.array([draw(component) for _ in range(4)])
    assume(np.linalg.norm(q) > 1e-3)
    return q / np.linalg.norm(q)


@st.composite
def unit_axes(draw: st.DrawFn) -> np.ndarray:
    a = np.array([draw(component) for _ in range(3)])
    assume(np.linalg.norm(a) > 1e-3)
    return a / np.linalg.norm(a)


def _pin_matrix_xyzw(q: np.ndarray | tuple[float, ...]) -> np.ndarray:
    """R(q) by Eigen (pin.Quaternion's constructor takes w first)."""
    x, y, z, w = (float(v) for v in q)
    return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()


def _same_rotation(a: tuple[float, ...] | np.ndarray, b: tuple[float, ...] | np.ndarray) -> bool:
    """q and −q are the same rotation."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return min(np.abs(a - b).max(), np.abs(a + b).max()) < 1e-12


def test_quaternion_of_a_matrix_is_pinocchios() -> None:
    """quat_xyzw_from_matrix equals pinocchio's ``Quaternion(R).coeffs()`` within 1e-15, sign
    included, on random rotations and near half turns (every branch of the algorithm)."""
    rng = np.random.default_rng(7)
    for k in range(4000):
        if k % 3 == 0:
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            R = pin.exp3(axis * (math.pi - abs(rng.normal(0.0, 0.2))))
        else:
            R = pin.exp3(rng.normal(0.0, 2.0, 3))
        want = pin.Quaternion(R).coeffs()
        np.testing.assert_allclose(quat_xyzw_from_matrix(R.tolist()), want, atol=1e-15, rtol=0)
        np.testing.assert_allclose(quat_xyzw_from_matrix(R), want, atol=1e-15, rtol=0)
        np.testing.assert_allclose(
            quat_wxyz_from_matrix(R), [want[3], want[0], want[1], want[2]], atol=1e-15, rtol=0
        )


@settings(max_examples=200)
@given(q=unit_quats_xyzw())
def test_matrix_of_a_quaternion_is_pinocchios_and_round_trips(q: np.ndarray) -> None:
    """R(q) equals Eigen's rotation matrix of q; matrix → quaternion → matrix gives R back and
    quaternion → matrix → quaternion gives ±q."""
    R = matrix_from_quat_xyzw(q)
    np.testing.assert_allclose(R, _pin_matrix_xyzw(q), atol=1e-14)
    np.testing.assert_allclose(matrix_from_quat_xyzw(quat_xyzw_from_matrix(R)), R, atol=1e-14)
    assert _same_rotation(quat_xyzw_from_matrix(R), q)


@settings(max_examples=200)
@given(a=unit_quats_xyzw(), b=unit_quats_xyzw(), c=unit_quats_xyzw())
def test_hamilton_product_composes_rotations_and_is_associative(
    a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> None:
    """R(a ⊗ b) = R(a) R(b) (Eigen's matrices), (a ⊗ b) ⊗ c = a ⊗ (b ⊗ c), the product of
    unit quaternions is a unit quaternion, and the same holds in viser's (w, x, y, z) order."""
    ab = quat_xyzw_multiply(a, b)
    np.testing.assert_allclose(
        _pin_matrix_xyzw(ab), _pin_matrix_xyzw(a) @ _pin_matrix_xyzw(b), atol=1e-14
    )
    assert np.linalg.norm(ab) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(
        quat_xyzw_multiply(ab, c), quat_xyzw_multiply(a, quat_xyzw_multiply(b, c)), atol=1e-14
    )
    ab_wxyz = quat_wxyz_multiply(xyzw_to_wxyz(a), xyzw_to_wxyz(b))
    w, x, y, z = ab_wxyz
    np.testing.assert_allclose(
        pin.Quaternion(w, x, y, z).toRotationMatrix(),
        _pin_matrix_xyzw(a) @ _pin_matrix_xyzw(b),
        atol=1e-14,
    )


@settings(max_examples=200)
@given(q=unit_quats_xyzw())
def test_conjugate_is_the_inverse(q: np.ndarray) -> None:
    """q ⊗ q* = q* ⊗ q = identity (0, 0, 0, 1), and R(q*) = R(q)ᵀ."""
    inv = quat_xyzw_conjugate(q)
    for prod in (quat_xyzw_multiply(q, inv), quat_xyzw_multiply(inv, q)):
        np.testing.assert_allclose(prod, (0.0, 0.0, 0.0, 1.0), atol=1e-14)
    np.testing.assert_allclose(matrix_from_quat_xyzw(inv), _pin_matrix_xyzw(q).T, atol=1e-14)


@settings(max_examples=100)
@given(q=unit_quats_xyzw())
def test_reordering_is_pinocchios_constructor_order_and_round_trips(q: np.ndarray) -> None:
    """xyzw_to_wxyz gives the (w, x, y, z) that ``pin.Quaternion(w, x, y, z)`` takes to stand
    for the same quaternion; wxyz_to_xyzw undoes it exactly."""
    wxyz = xyzw_to_wxyz(q)
    np.testing.assert_allclose(pin.Quaternion(*wxyz).coeffs(), q, atol=0, rtol=0)
    assert wxyz_to_xyzw(wxyz) == tuple(float(v) for v in q)


@settings(max_examples=200)
@given(roll=angle, pitch=angle, yaw=angle)
def test_roll_pitch_yaw_is_pinocchios(roll: float, pitch: float, yaw: float) -> None:
    """R(quat_xyzw_from_rpy(r, p, y)) = ``pin.rpy.rpyToMatrix(r, p, y)`` = Rz(y) Ry(p) Rx(r)."""
    q = quat_xyzw_from_rpy(roll, pitch, yaw)
    np.testing.assert_allclose(
        _pin_matrix_xyzw(q), pin.rpy.rpyToMatrix(roll, pitch, yaw), atol=1e-14
    )


@settings(max_examples=200)
@given(axis=unit_axes(), theta=angle)
def test_rotations_about_an_axis_and_z_are_pinocchios_exp3(axis: np.ndarray, theta: float) -> None:
    """The quaternion about a unit axis is ``exp3(axis · θ)``; about z in both orders and the
    matrix about z are ``exp3((0, 0, θ))``."""
    np.testing.assert_allclose(
        _pin_matrix_xyzw(quat_xyzw_about_axis(axis, theta)), pin.exp3(axis * theta), atol=1e-14
    )
    Rz = pin.exp3(np.array([0.0, 0.0, theta]))
    np.testing.assert_allclose(_pin_matrix_xyzw(quat_xyzw_about_z(theta)), Rz, atol=1e-14)
    w, x, y, z = quat_wxyz_about_z(theta)
    np.testing.assert_allclose(pin.Quaternion(w, x, y, z).toRotationMatrix(), Rz, atol=1e-14)
    np.testing.assert_allclose(matrix_about_z(theta), Rz, atol=1e-14)


@settings(max_examples=200)
@given(q=unit_quats_xyzw(), theta=angle)
def test_turning_about_z_is_rz_times_the_rotation(q: np.ndarray, theta: float) -> None:
    """R(quat_xyzw_turned_about_z(θ, q)) = exp3((0, 0, θ)) · R(q) (Eigen's matrices)."""
    Rz = pin.exp3(np.array([0.0, 0.0, theta]))
    got = quat_xyzw_turned_about_z(theta, q)
    np.testing.assert_allclose(_pin_matrix_xyzw(got), Rz @ _pin_matrix_xyzw(q), atol=1e-14)


@settings(max_examples=200)
@given(theta=angle, q=unit_quats_xyzw())
def test_yaw_is_the_heading(theta: float, q: np.ndarray) -> None:
    """The yaw of a rotation by θ about z is θ wrapped to (−π, π]; of any rotation it is the
    yaw of pinocchio's roll-pitch-yaw angles (away from pitch ±π/2, where yaw is undefined)."""
    got = yaw_of_quat_xyzw(quat_xyzw_about_z(theta))
    assert abs(math.remainder(got - theta, 2 * math.pi)) < 1e-12
    assert -math.pi <= got <= math.pi
    R = _pin_matrix_xyzw(q)
    rpy = pin.rpy.matrixToRpy(R)
    assume(abs(abs(rpy[1]) - math.pi / 2) > 1e-3)
    assert abs(math.remainder(yaw_of_quat_xyzw(q) - rpy[2], 2 * math.pi)) < 1e-9
