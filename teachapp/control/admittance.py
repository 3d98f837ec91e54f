"""The admittance law (paper Eq. 6), rotation compensation (Eq. 8) and joint rates (§3.2, §3.4).

    ẋ_ur  = B_ur⁻¹ (w_ext + w̃_fb) − ẋ_c       EE twist relative to the base, Σ_B, (v, ω)
    q̇_mir = B_mir⁻¹ w̃_mir,  w̃_mir = (F_mir, 0, τ_mir)  →  ẋ = F_mir / b_x,  θ̇ = τ_mir / b_θ
    ẋ_c   = (θ̇ ẑ × p, 0, 0, 0)                 Eq. 8: v_c = d θ̇ (−sin β_mir, cos β_mir)
    q̇     = J⁻¹ ẋ_ur                          (the paper), or
    q̇     = Jᵀ (J Jᵀ + λ² I)⁻¹ ẋ_ur           (damped least squares, an explicit option)

p = (p_E)_xy is the EE relative to the base centre in Σ_B, d = |p|, β_mir its angle. The
compensation cancels the EE velocity that the base's rotation causes, so base rotation does not
push the hand-guided EE sideways in Σ_W; base translation is not compensated (the paper).
Optionally (not in the paper, off by default) θ̇ is also subtracted from ω_z so the EE keeps its
orientation in Σ_W while the base turns.
"""

from __future__ import annotations

import math
from typing import cast

import eigenpy
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

_ILL_CONDITIONED_GAIN = 1e8
"""|q̇|∞ / |ẋ|∞ [rad/s per m/s] above which :func:`joint_rates` asks ``np.linalg.solve``."""


def compensation_velocity(
    theta_dot_rad_s: float, p_x_m: float, p_y_m: float
) -> tuple[float, float]:
    """(v_c,x, v_c,y) [m/s] of Eq. 8: θ̇ ẑ × p for the EE at (p_x, p_y) from the base centre."""
    return -theta_dot_rad_s * p_y_m, theta_dot_rad_s * p_x_m


def joint_rates(
    jac_ee_base: Array, twist_ee_base: Array, use_dls: bool, dls_damping_sq: float
) -> tuple[Array, bool]:
    """(q̇ [rad/s], singular): joint rates for the EE twist (v [m/s], ω [rad/s]) in Σ_B.

    With the plain inverse a numerically singular J gives q̇ = 0 and ``singular = True`` (the
    caller reports it; nothing is substituted silently).

    The plain inverse is an LU factorisation with partial pivoting (Eigen's ``PartialPivLU``
    through eigenpy, which pinocchio already loads; the same algorithm as LAPACK's ``dgesv``
    behind ``np.linalg.solve``, ≈ 4 µs instead of ≈ 20 µs for a 6×6 here, agreeing to
    rounding). Near a singularity the two round differently: where LAPACK meets an exact zero
    pivot, Eigen may meet a tiny one and return q̇ ≈ 1e16 ẋ. So whenever Eigen's q̇ is not
    finite or exceeds :data:`_ILL_CONDITIONED_GAIN` times the twist (only possible for
    σ_min(J) < 1 / that gain), the step takes ``np.linalg.solve``'s answer instead: the same
    answer as always, including its verdict on a singular J.
    """
    if use_dls:
        jjt = jac_ee_base @ jac_ee_base.T
        jjt[np.diag_indices(6)] += dls_damping_sq
        qd: Array = jac_ee_base.T @ np.linalg.solve(jjt, twist_ee_base)
        return qd, False
    qd = eigenpy.PartialPivLU(jac_ee_base).solve(twist_ee_base)
    qd_list = qd.tolist()
    gain_limit = _ILL_CONDITIONED_GAIN * max(map(abs, twist_ee_base.tolist()))
    # The sum is non-finite if any entry is (max() would skip a NaN after the first entry).
    if not math.isfinite(sum(qd_list)) or max(map(abs, qd_list)) > gain_limit:
        try:
            return cast(Array, np.linalg.solve(jac_ee_base, twist_ee_base)), False
        except np.linalg.LinAlgError:
            return np.zeros(6), True
    return qd, False
