"""A linear move as joint angles: the TCP on a straight line in Σ_M, the orientation slerped.

The TCP pose at path parameter s ∈ [0, 1] between poses (p_a, R_a) and (p_b, R_b) in Σ_M::

    p(s) = p_a + s (p_b − p_a),    R(s) = R_a · exp3(s · log3(R_aᵀ R_b))

(what UR's ``movel`` follows). Its joint angles come from Newton steps on the TCP Jacobian
J_ee in Σ_B (linear then angular), started from the previous sample's solution::

    Δq = J⁺ [p(s) − p(q);  log3(R(s) R(q)ᵀ)]   (both in Σ_B)

so the branch (elbow up/down, wrist flip) of the start is kept along the line. A sample whose
residual stays above ``IK_TOL_M`` is an unreachable pose (a singularity on the line, or out of
reach): :class:`LinearPath` says where.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from teachapp.geometry.rotation import matrix_from_quat_xyzw
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription, T_base_arm

Array = NDArray[np.float64]

IK_TOL_M = 1e-6  # [m] and [rad]: residual of a solved sample
IK_ITERATIONS = 30
PATH_STEP_M = 0.005  # [m] TCP spacing of the samples (and 0.02 rad of orientation)
PATH_STEP_RAD = 0.02  # [rad]


@dataclass(frozen=True)
class LinearPath:
    """Joint samples along a linear move."""

    s: Array
    """Path parameter of each sample ∈ [0, 1], shape (n,)."""
    q_rad: Array
    """Joint angles of each sample [rad], shape (n, 6)."""
    length_m: float
    """Length of the TCP line [m]."""
    angle_rad: float
    """Rotation angle of the orientation change [rad]."""
    reached: bool
    """Every sample solved within IK_TOL_M (and the last sample is the taught joint target
    when one is given, up to the branch: see ``end_joint_gap_rad``)."""
    first_unreached_s: float | None
    """Where the first unsolved sample is (None if all solved)."""


def tcp_pose_arm(kin: ArmKinematics, desc: RobotDescription, q_rad: Array) -> tuple[Array, Array]:
    """(TCP position [m], rotation matrix) in Σ_M at ``q_rad`` from teachapp's model."""
    T = T_base_arm(desc.mount)
    R_ba = np.array(T.rotation)
    state = kin.update(np.asarray(q_rad, float))
    p = R_ba.T @ (state.p_ee_base_m - np.array(T.translation))
    return p, R_ba.T @ state.R_base_ee


def solve_pose(
    kin: ArmKinematics,
    desc: RobotDescription,
    q_seed_rad: Array,
    position_arm_m: Array,
    R_arm: Array,
) -> tuple[Array, bool]:
    """Joint angles that put the TCP at (position, orientation) in Σ_M, by Newton steps from
    ``q_seed_rad`` (the module docstring's Δq); (q, solved within IK_TOL_M)."""
    T = T_base_arm(desc.mount)
    R_ba = np.array(T.rotation)
    p_target_base = R_ba @ np.asarray(position_arm_m, float) + np.array(T.translation)
    R_target_base = R_ba @ np.asarray(R_arm, float)
    q = np.asarray(q_seed_rad, float).copy()
    for _ in range(IK_ITERATIONS):
        state = kin.update(q)
        err = np.concatenate(
            [
                p_target_base - state.p_ee_base_m,
                np.array(pin.log3(R_target_base @ state.R_base_ee.T)),
            ]
        )
        if float(np.max(np.abs(err))) < IK_TOL_M:
            return q, True
        dq = np.linalg.lstsq(state.jac_ee_base, err, rcond=1e-6)[0]
        step = float(np.max(np.abs(dq)))
        if step > 0.2:  # [rad] a Newton step this large is leaving the branch
            dq *= 0.2 / step
        q = q + dq
    return q, False


def linear_path(
    desc: RobotDescription,
    q_start_rad: Array,
    position_to_arm_m: Array,
    quat_to_arm_xyzw: Array,
    *,
    kin: ArmKinematics | None = None,
    min_samples: int = 2,
) -> LinearPath:
    """Sample the linear move from the TCP pose at ``q_start_rad`` to the given pose (Σ_M)."""
    kin = kin or ArmKinematics(desc)
    q = np.asarray(q_start_rad, float).copy()
    p_a, R_a = tcp_pose_arm(kin, desc, q)
    p_b = np.asarray(position_to_arm_m, float)
    R_b = matrix_from_quat_xyzw(np.asarray(quat_to_arm_xyzw, float))
    w_ab = np.array(pin.log3(R_a.T @ R_b))
    length = float(np.linalg.norm(p_b - p_a))
    angle = float(np.linalg.norm(w_ab))
    n = max(min_samples, int(np.ceil(max(length / PATH_STEP_M, angle / PATH_STEP_RAD))) + 1)
    s_all = np.linspace(0.0, 1.0, n)
    qs = np.empty((n, 6))
    qs[0] = q
    first_bad: float | None = None
    for k in range(1, n):
        s = float(s_all[k])
        q, ok = solve_pose(kin, desc, q, p_a + s * (p_b - p_a), R_a @ np.array(pin.exp3(s * w_ab)))
        if not ok and first_bad is None:
            first_bad = s
        qs[k] = q
    return LinearPath(s_all, qs, length, angle, first_bad is None, first_bad)
