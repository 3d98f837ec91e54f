"""Singularity guards: the elbow guard (Eq. 11–12, §3.6) and the wrist guard (Eq. 13–21, §3.7).

Each guard is a virtual spring that engages when a joint comes within a margin of its
singularity and pushes it back. The *shape* of that spring is a guard profile, selected by
``ControllerParams.guard_profile``; a profile maps the penetration into the margin to a
magnitude::

    magnitude = profile(depth, width, gain)
      depth  ≥ 0: how far past the threshold, toward the singularity   [rad]
      width  > 0: distance from the threshold to the singularity       [rad]
      gain   ≥ 0: k3 [N/rad] or k5 [N·m/rad]

``"linear"`` (the paper): gain · depth. To add a profile, add a function to
:data:`GUARD_PROFILES` and its name to ``GuardProfileName`` in :mod:`teachapp.control.params`.

Elbow guard (UR joint convention, stretched at q3 = 0)::

    f̃_q3 = −e_OE · profile(t3 − |q3|, t3, k3)   if |q3| < t3,  else 0;   τ̃_q3 = 0

with e_OE = (p_E − O_M)/|p_E − O_M| (3D), so the force points from the EE back to the arm base.
Departure: the paper prints "q3 > t3" and k3 (q3 − t3), in a joint convention it does not give;
in UR's convention the elbow is stretched at q3 = 0 and the guard must act when |q3| < t3 with
t3 = 1.2 rad read as a margin (``CONTROL_SPEC.md`` §3.6).

Wrist guard: free band [t5,lo, t5,hi] = [−2.45, −0.6] for q5 ∈ (−π, 0), mirrored to
[0.6, 2.45] for q5 ∈ (0, π) (q5 wrapped to [−π, π] first)::

    τ5 = −k5 (q5 − t5,hi)  if q5 > t5,hi;   −k5 (q5 − t5,lo)  if q5 < t5,lo;   0 otherwise
    q̇5* = τ5 / (j_v5ᵀ B_v j_v5)                 (Eq. 15–17; = τ5 / (b_v |j_v5|²))
    w̃_q5 = B_ur · J_5 · q̇5*                     (force = Eq. 15; torque along axis 5)

Departures (``CONTROL_SPEC.md`` §3.7): the printed Eq. 13 has the opposite sign (+k5 (q5 − t)),
which pushes q5 into the singularity; the printed Eq. 20 points the torque along the force,
while Section 4.5 needs it about the joint-5 axis. The form above has the magnitude of Eq. 20
and the exact property J⁻¹ B_ur⁻¹ w̃_q5 = q̇5* e5: with no operator wrench only joint 5 moves,
back toward its band. If the EE point lies on axis 5 (j_v5 = 0, impossible for a UR with
d6 > 0 and no TCP offset along the axis), the denominator falls back to J_5ᵀ B_ur J_5.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from numpy.typing import NDArray

from teachapp.control.barrier import barrier_profile

GuardProfile = Callable[[float, float, float], float]


def linear_profile(depth: float, width: float, gain: float) -> float:
    """The paper's linear virtual spring: gain · depth (Eq. 11, 13). ``width`` is unused."""
    return gain * depth


GUARD_PROFILES: dict[str, GuardProfile] = {"linear": linear_profile, "barrier": barrier_profile}
"""Guard profiles by name (``ControllerParams.guard_profile``)."""


def get_profile(name: str) -> GuardProfile:
    """The profile called ``name``; raises ValueError for an unknown one."""
    try:
        return GUARD_PROFILES[name]
    except KeyError:
        raise ValueError(
            f"unknown guard profile {name!r}; valid: {', '.join(GUARD_PROFILES)}"
        ) from None


def elbow_guard_force(
    q3_rad: float,
    u_x_m: float,
    u_y_m: float,
    u_z_m: float,
    t3_rad: float,
    k3_n_rad: float,
    profile: GuardProfile,
) -> tuple[float, float, float, bool]:
    """(f̃_x, f̃_y, f̃_z [N] in Σ_B, active) of the elbow guard (Eq. 11, corrected).

    (u_x, u_y, u_z) = p_E − O_M in Σ_B [m]; the force is along −u.
    """
    depth = t3_rad - abs(q3_rad)
    if depth <= 0.0:
        return 0.0, 0.0, 0.0, False
    norm = math.sqrt(u_x_m * u_x_m + u_y_m * u_y_m + u_z_m * u_z_m)
    if norm == 0.0:
        return 0.0, 0.0, 0.0, True
    scale = -profile(depth, t3_rad, k3_n_rad) / norm
    return scale * u_x_m, scale * u_y_m, scale * u_z_m, True


def wrist_guard_torque(
    q5_rad: float,
    t5_lo_rad: float,
    t5_hi_rad: float,
    k5_nm_rad: float,
    profile: GuardProfile,
) -> tuple[float, bool]:
    """(τ5 [N·m], active): virtual joint torque pushing q5 back into its band (Eq. 13, corrected).

    The band [t5_lo, t5_hi] ⊂ (−π, 0) is mirrored to [−t5_hi, −t5_lo] for q5 > 0.
    """
    q5 = math.remainder(q5_rad, 2.0 * math.pi)
    if q5 < 0.0:
        lo, hi = t5_lo_rad, t5_hi_rad  # singularities at −π (below lo) and 0 (above hi)
        width_lo, width_hi = math.pi + t5_lo_rad, -t5_hi_rad
    else:
        lo, hi = -t5_hi_rad, -t5_lo_rad  # singularities at 0 (below lo) and π (above hi)
        width_lo, width_hi = -t5_hi_rad, math.pi + t5_lo_rad
    if q5 > hi:
        return -profile(q5 - hi, width_hi, k5_nm_rad), True
    if q5 < lo:
        return profile(lo - q5, width_lo, k5_nm_rad), True
    return 0.0, False


def wrist_guard_wrench(
    tau5_nm: float,
    jac_ee_base: NDArray,
    b_v: tuple[float, float, float],
    b_w: tuple[float, float, float],
) -> tuple[float, float, float, float, float, float, float]:
    """(w̃_q5 (6 floats, Σ_B, torque about the EE point) [N, N·m], q̇5* [rad/s]) for τ5.

    w̃_q5 = B_ur J_5 q̇5*, q̇5* = τ5 / (j_v5ᵀ B_v j_v5) (Eq. 15–21 as corrected, module docstring).
    """
    j0, j1, j2 = float(jac_ee_base[0, 4]), float(jac_ee_base[1, 4]), float(jac_ee_base[2, 4])
    j3, j4, j5 = float(jac_ee_base[3, 4]), float(jac_ee_base[4, 4]), float(jac_ee_base[5, 4])
    f0, f1, f2 = b_v[0] * j0, b_v[1] * j1, b_v[2] * j2
    t0, t1, t2 = b_w[0] * j3, b_w[1] * j4, b_w[2] * j5
    denom = j0 * f0 + j1 * f1 + j2 * f2
    if denom < 1e-12:  # EE point on axis 5: use the full J_5ᵀ B_ur J_5 (> 0, module docstring)
        denom += j3 * t0 + j4 * t1 + j5 * t2
    qd5 = tau5_nm / denom
    return f0 * qd5, f1 * qd5, f2 * qd5, t0 * qd5, t1 * qd5, t2 * qd5, qd5
