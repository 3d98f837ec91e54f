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

import eigenpy
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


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
    rounding). J counts as singular when its factorisation gives a non-finite q̇ for a finite
    twist (a zero pivot); a non-finite twist passes through, as with ``np.linalg.solve``.
    """
    if use_dls:
        jjt = jac_ee_base @ jac_ee_base.T
        jjt[np.diag_indices(6)] += dls_damping_sq
        qd: Array = jac_ee_base.T @ np.linalg.solve(jjt, twist_ee_base)
        return qd, False
    qd = eigenpy.PartialPivLU(jac_ee_base).solve(twist_ee_base)
    # Sums of six floats (cheaper than ndarray.sum): NaN/inf anywhere makes the sum non-finite.
    if not math.isfinite(sum(qd.tolist())) and math.isfinite(sum(twist_ee_base.tolist())):
        return np.zeros(6), True
    return qd, False
