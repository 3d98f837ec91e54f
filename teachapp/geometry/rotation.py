"""Rotations and unit quaternions: every conversion once, on plain floats.

Usage::

    from teachapp.geometry.rotation import quat_xyzw_from_matrix, xyzw_to_wxyz

    quat_xyzw = quat_xyzw_from_matrix(R_world_tcp)      # records, ROS, pinocchio order
    server.scene.add_frame("/tcp", wxyz=xyzw_to_wxyz(quat_xyzw))   # viser order

Orders (``docs/CONVENTIONS.md``): teachapp's arrays and records, pinocchio's
``Quaternion.coeffs()`` and ROS messages are (x, y, z, w); viser is (w, x, y, z). Every name
here says its order, and every function takes and returns plain tuples of floats: at this size
they cost a fraction of numpy's small arrays, and the 500 Hz loop calls
:func:`quat_xyzw_from_matrix` and :func:`quat_xyzw_multiply` every tick.

For a quaternion q = (v, w) with v = (x, y, z), the rotation it stands for is
R(q) = (w² − |v|²) I + 2 v vᵀ + 2 w [v]×, and the Hamilton product composes rotations,
R(a ⊗ b) = R(a) R(b). q and −q are the same rotation.

Rotation vectors (axis · angle, URScript's and a waypoint's ``tcp_rotvec_arm_rad``) are
pinocchio's ``pin.exp3`` / ``pin.log3``; they are not rewritten here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
QuatXyzw = tuple[float, float, float, float]
"""Unit quaternion (x, y, z, w): teachapp, pinocchio ``coeffs()``, ROS."""
QuatWxyz = tuple[float, float, float, float]
"""Unit quaternion (w, x, y, z): viser's ``wxyz``."""
Vector = Sequence[float] | NDArray[np.floating]
"""A quaternion or a 3-vector given as a sequence of floats or an array."""
Matrix3 = Sequence[Sequence[float]] | NDArray[np.floating]
"""A 3×3 rotation matrix: nested lists of floats (fastest) or an array."""


def xyzw_to_wxyz(quat_xyzw: Vector) -> QuatWxyz:
    """(x, y, z, w) → (w, x, y, z): pinocchio/ROS order to viser order."""
    x, y, z, w = quat_xyzw
    return (float(w), float(x), float(y), float(z))


def wxyz_to_xyzw(quat_wxyz: Vector) -> QuatXyzw:
    """(w, x, y, z) → (x, y, z, w): viser order to pinocchio/ROS order."""
    w, x, y, z = quat_wxyz
    return (float(x), float(y), float(z), float(w))


def quat_xyzw_from_matrix(R: Matrix3) -> QuatXyzw:
    """Unit quaternion (x, y, z, w) of a rotation matrix, w ≥ 0 when the trace is positive.

    Eigen's (and so ``pin.Quaternion(R)``'s) algorithm on plain floats: from the trace when it
    is positive, else from the largest diagonal entry (Shepperd). ``pin.Quaternion(R)`` itself
    costs more and, with pin 4.1, leaks 80 B per call (``docs/safety.md``).
    """
    if isinstance(R, np.ndarray):
        R = R.tolist()
    trace = R[0][0] + R[1][1] + R[2][2]
    if trace > 0.0:
        t = math.sqrt(trace + 1.0)
        w = 0.5 * t
        t = 0.5 / t
        return ((R[2][1] - R[1][2]) * t, (R[0][2] - R[2][0]) * t, (R[1][0] - R[0][1]) * t, w)
    i = 0
    if R[1][1] > R[0][0]:
        i = 1
    if R[2][2] > R[i][i]:
        i = 2
    j = (i + 1) % 3
    k = (j + 1) % 3
    t = math.sqrt(R[i][i] - R[j][j] - R[k][k] + 1.0)
    q = [0.0, 0.0, 0.0]
    q[i] = 0.5 * t
    t = 0.5 / t
    q[j] = (R[j][i] + R[i][j]) * t
    q[k] = (R[k][i] + R[i][k]) * t
    return (q[0], q[1], q[2], (R[k][j] - R[j][k]) * t)


def quat_wxyz_from_matrix(R: Matrix3) -> QuatWxyz:
    """Unit quaternion (w, x, y, z) of a rotation matrix (:func:`quat_xyzw_from_matrix`)."""
    return xyzw_to_wxyz(quat_xyzw_from_matrix(R))


def matrix_from_quat_xyzw(quat_xyzw: Vector) -> Array:
    """The 3×3 rotation matrix R(q) of a unit quaternion (x, y, z, w) (module docstring)."""
    x, y, z, w = (float(v) for v in quat_xyzw)
    return np.array(
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ]
    )


def quat_xyzw_multiply(a: Vector, b: Vector) -> QuatXyzw:
    """Hamilton product a ⊗ b of quaternions (x, y, z, w): the rotation R(a) R(b)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quat_wxyz_multiply(a: Vector, b: Vector) -> QuatWxyz:
    """Hamilton product a ⊗ b of quaternions (w, x, y, z) (:func:`quat_xyzw_multiply`)."""
    return xyzw_to_wxyz(quat_xyzw_multiply(wxyz_to_xyzw(a), wxyz_to_xyzw(b)))


def quat_xyzw_conjugate(quat_xyzw: Vector) -> QuatXyzw:
    """(−x, −y, −z, w): the inverse rotation of a unit quaternion."""
    x, y, z, w = quat_xyzw
    return (-float(x), -float(y), -float(z), float(w))


def quat_xyzw_about_axis(axis: Vector, angle_rad: float) -> QuatXyzw:
    """Quaternion (x, y, z, w) of a rotation by ``angle_rad`` about the unit vector ``axis``."""
    s = math.sin(0.5 * angle_rad)
    return (float(axis[0]) * s, float(axis[1]) * s, float(axis[2]) * s, math.cos(0.5 * angle_rad))


def quat_xyzw_about_z(theta_rad: float) -> QuatXyzw:
    """Quaternion (x, y, z, w) of a rotation by θ [rad] about z."""
    return (0.0, 0.0, math.sin(0.5 * theta_rad), math.cos(0.5 * theta_rad))


def quat_xyzw_turned_about_z(theta_rad: float, quat_xyzw: Vector) -> QuatXyzw:
    """q_z(θ) ⊗ q for a quaternion q (x, y, z, w): the rotation R(q) followed by Rz(θ).

    The product with :func:`quat_xyzw_about_z` written out (half the multiplications of
    :func:`quat_xyzw_multiply`): the control loop turns the TCP orientation from Σ_B into Σ_W
    with it every tick.
    """
    x, y, z, w = quat_xyzw
    c, s = math.cos(0.5 * theta_rad), math.sin(0.5 * theta_rad)
    return (c * x - s * y, c * y + s * x, c * z + s * w, c * w - s * z)


def quat_wxyz_about_z(theta_rad: float) -> QuatWxyz:
    """Quaternion (w, x, y, z) of a rotation by θ [rad] about z."""
    return xyzw_to_wxyz(quat_xyzw_about_z(theta_rad))


def yaw_of_quat_xyzw(quat_xyzw: Vector) -> float:
    """Heading θ ∈ (−π, π] [rad] of a quaternion (x, y, z, w): the angle of R(q)'s x axis about z.

    Exact for a rotation about z (a base pose); for any other rotation it is the yaw of its
    roll-pitch-yaw angles.
    """
    x, y, z, w = quat_xyzw
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quat_xyzw_from_rpy(roll_rad: float, pitch_rad: float, yaw_rad: float) -> QuatXyzw:
    """Quaternion (x, y, z, w) of fixed-axis roll-pitch-yaw, R = Rz(yaw) · Ry(pitch) · Rx(roll).

    URDF ``<origin rpy=…>`` and pinocchio's ``pin.rpy.rpyToMatrix`` use this convention.
    """
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def matrix_about_z(theta_rad: float) -> Array:
    """The 3×3 rotation Rz(θ) by θ [rad] about z."""
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
