"""Reference kinematics from the DH table in plain numpy (``CONTROL_SPEC.md`` §2, Eq. 1–3).

These are the slow, obviously-correct forms: every DH frame, the Jacobian from Plücker lines and
the geometric Jacobian. The control loop uses
:class:`teachapp.kinematics.mobile_manipulator.ArmKinematics` (pinocchio); the tests
cross-check the two.

All results are in the arm base frame Σ_M (DH frame 0).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from teachapp.kinematics.arm_models import ArmModel

Array = NDArray[np.float64]


def dh_transform(q_rad: float, d_m: float, a_m: float, alpha_rad: float) -> Array:
    """T_{i-1,i} = Rz(q) · Tz(d) · Tx(a) · Rx(α), a 4×4 homogeneous transform."""
    cq, sq = np.cos(q_rad), np.sin(q_rad)
    ca, sa = np.cos(alpha_rad), np.sin(alpha_rad)
    return np.array(
        [
            [cq, -sq * ca, sq * sa, a_m * cq],
            [sq, cq * ca, -cq * sa, a_m * sq],
            [0.0, sa, ca, d_m],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_frames(arm: ArmModel, q_rad: Array) -> list[Array]:
    """T_M_k for k = 0..6: every DH frame in Σ_M (frame 0 is the identity, frame 6 the flange)."""
    q = np.asarray(q_rad, dtype=float).reshape(6)
    frames = [np.eye(4)]
    for i in range(6):
        frames.append(frames[-1] @ dh_transform(q[i], arm.d_m[i], arm.a_m[i], arm.alpha_rad[i]))
    return frames


def jacobian_plucker_m(arm: ArmModel, q_rad: Array) -> Array:
    """J ∈ R^{6×6} whose column k is the Plücker line of joint axis k in Σ_M (Eq. 1–3).

    Column k = (z_{k−1}; p_{k−1} × z_{k−1}): direction first, then moment, with z and p the
    axis direction and origin of DH frame k−1. Same determinant as the geometric Jacobian up to
    sign (a row-block swap and a unimodular shift of the reference point).
    """
    frames = dh_frames(arm, q_rad)
    jac = np.empty((6, 6))
    for k in range(6):
        z = frames[k][:3, 2]
        p = frames[k][:3, 3]
        jac[:3, k] = z
        jac[3:, k] = np.cross(p, z)
    return jac


def jacobian_geometric_m(arm: ArmModel, q_rad: Array, point_flange_m: Array | None = None) -> Array:
    """Geometric Jacobian of a point on the flange, in Σ_M, linear rows first.

    Column k = (z_{k−1} × (p_E − p_{k−1}); z_{k−1}) with p_E the flange origin (DH frame 6) or,
    when ``point_flange_m`` is given, that point expressed in the flange frame [m].
    """
    frames = dh_frames(arm, q_rad)
    p_e = frames[6][:3, 3].copy()
    if point_flange_m is not None:
        p_e = p_e + frames[6][:3, :3] @ np.asarray(point_flange_m, dtype=float)
    jac = np.empty((6, 6))
    for k in range(6):
        z = frames[k][:3, 2]
        p = frames[k][:3, 3]
        jac[:3, k] = np.cross(z, p_e - p)
        jac[3:, k] = z
    return jac
