"""Singularities of the UR family in closed form (``CONTROL_SPEC.md`` §2.2, paper Eq. 4–5).

For every UR-family arm (α = (π/2, 0, 0, π/2, −π/2, 0), a1 = a4 = a5 = a6 = 0)::

    det J_geo = a2 · a3 · sin q3 · sin q5 · S     (geometric flange Jacobian, linear rows first)
    det J_pl  = −a2 · a3 · sin q3 · sin q5 · S    (Plücker-line Jacobian of Eq. 1–3)
    S         = a2 cos q2 + a3 cos(q2 + q3) + d5 sin(q2 + q3 + q4)        [m]

- elbow singularity:    sin q3 = 0  (arm stretched at q3 = 0, folded at q3 = ±π)
- wrist singularity:    sin q5 = 0  (axes 4 and 6 parallel)
- shoulder singularity: S = 0; with P56 the origin of DH frame 5 and ρ its horizontal distance
  from axis 1, ρ² = d4² + S², so S is the signed distance [m] of P56 from the cylinder
  x² + y² = d4² of the paper (Eq. 5, Figure 1).

Which singularity is *nearest* compares the three on one dimensionless scale:
|sin q3|, |sin q5| and |S| / (|a2| + |a3| + d5) (the largest |S| the arm can reach), each in
[0, 1] and 0 exactly at the singularity.

This module is the one definition of each of these formulas (S and its gradient, det J, the
nearest singularity, the angle of q3 or q5 from the nearest singular kπ); the kinematics, the
controller, the simulator and the safety limiter call it rather than restating them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from teachapp.kinematics.arm_models import ArmModel
from teachapp.kinematics.dh import dh_frames, jacobian_geometric_m

Array = NDArray[np.float64]
SingularityName = Literal["elbow", "wrist", "shoulder"]


def shoulder_metric_of_m(
    a2_m: float, a3_m: float, d5_m: float, q2_rad: float, q3_rad: float, q4_rad: float
) -> float:
    """S = a2 cos q2 + a3 cos(q2+q3) + d5 sin(q2+q3+q4) [m] (Eq. 4's third factor, §2.2).

    The one definition of S, on plain floats for the 500 Hz callers (which keep a2, a3, d5 as
    floats: reading them from the pydantic :class:`ArmModel` costs more than the formula).
    """
    return (
        a2_m * math.cos(q2_rad)
        + a3_m * math.cos(q2_rad + q3_rad)
        + d5_m * math.sin(q2_rad + q3_rad + q4_rad)
    )


def shoulder_metric_m(arm: ArmModel, q_rad: Sequence[float] | Array) -> float:
    """S [m] of ``arm`` at ``q_rad`` (6 angles [rad]): :func:`shoulder_metric_of_m`."""
    return shoulder_metric_of_m(
        arm.a2, arm.a3, arm.d5, float(q_rad[1]), float(q_rad[2]), float(q_rad[3])
    )


def shoulder_metric_gradient(
    a2_m: float, a3_m: float, d5_m: float, q2_rad: float, q3_rad: float, q4_rad: float
) -> tuple[float, float, float, float]:
    """(S [m], ∂S/∂q2, ∂S/∂q3, ∂S/∂q4 [m/rad]); S by :func:`shoulder_metric_of_m`.

    ∂S/∂q4 = d5 cos(q2+q3+q4),  ∂S/∂q3 = −a3 sin(q2+q3) + ∂S/∂q4,
    ∂S/∂q2 = −a2 sin q2 + ∂S/∂q3.
    """
    ds4 = d5_m * math.cos(q2_rad + q3_rad + q4_rad)
    ds3 = -a3_m * math.sin(q2_rad + q3_rad) + ds4
    ds2 = -a2_m * math.sin(q2_rad) + ds3
    return shoulder_metric_of_m(a2_m, a3_m, d5_m, q2_rad, q3_rad, q4_rad), ds2, ds3, ds4


def det_j_of_factors(
    a2_m: float, a3_m: float, sin_q3: float, sin_q5: float, shoulder_m: float
) -> float:
    """det J = a2 · a3 · sin q3 · sin q5 · S [m³] of the geometric flange Jacobian (Eq. 4).

    The one definition of the closed form, for callers that have the factors already. The
    Plücker-line Jacobian of Eq. 1–3 has the opposite sign (the spec's −a2·a3·…).
    """
    return a2_m * a3_m * sin_q3 * sin_q5 * shoulder_m


def det_j_closed_form(arm: ArmModel, q_rad: Sequence[float] | Array) -> float:
    """det J of the geometric flange Jacobian in Σ_M at ``q_rad`` [m³]: :func:`det_j_of_factors`."""
    return det_j_of_factors(
        arm.a2,
        arm.a3,
        math.sin(q_rad[2]),
        math.sin(q_rad[4]),
        shoulder_metric_m(arm, q_rad),
    )


def singular_angle_offset_rad(q_rad: float) -> float:
    """q − kπ for the nearest multiple kπ, in [−π/2, π/2] [rad].

    q3 and q5 are singular at every multiple of π (sin = 0: stretched and folded elbow, wrist
    axes 4 and 6 parallel); the magnitude is the angle left to the nearest one, the sign says
    from which side it is approached.
    """
    return math.remainder(q_rad, math.pi)


def shoulder_scale_m(arm: ArmModel) -> float:
    """|a2| + |a3| + d5 [m]: the largest |S|; normalises S for :func:`nearest_singularity`."""
    return abs(arm.a2) + abs(arm.a3) + abs(arm.d5)


def nearest_singularity(
    elbow: float, wrist: float, shoulder_m: float, shoulder_scale_m: float
) -> SingularityName:
    """The singularity with the smallest normalised distance (module docstring).

    ``elbow`` = |sin q3|, ``wrist`` = |sin q5|, ``shoulder_m`` = S [m] and ``shoulder_scale_m``
    the arm's :func:`shoulder_scale_m`; a tie goes to the first of elbow, wrist, shoulder.
    """
    shoulder = abs(shoulder_m) / shoulder_scale_m
    if elbow <= wrist and elbow <= shoulder:
        return "elbow"
    if wrist <= shoulder:
        return "wrist"
    return "shoulder"


@dataclass(slots=True)
class SingularityMeasures:
    """The singularity numbers of one control tick (:meth:`ArmKinematics.measures`)."""

    det_j: float
    """det J of the flange-point Jacobian [m³]; sign as :func:`det_j_closed_form`."""
    manipulability: float
    """√det(J Jᵀ) = |det J| [m³]."""
    sigma_min: float
    """Smallest singular value of J [mixed units, m or 1]."""
    elbow: float
    """|sin q3| [-]."""
    wrist: float
    """|sin q5| [-]."""
    shoulder_m: float
    """S [m]."""
    nearest: SingularityName
    """Which singularity is nearest on the normalised scale (module docstring)."""


@dataclass(frozen=True)
class SingularityReport:
    """Every distance a user reads to see how close the arm is to a singularity.

    Jacobian-derived numbers are those of the 6×6 geometric Jacobian of the flange point in Σ_M,
    linear rows first (the CLI contract), so two implementations can be compared.
    """

    elbow: float
    """|sin q3| [-]: 0 at the elbow singularity."""
    wrist: float
    """|sin q5| [-]: 0 at the wrist singularity."""
    shoulder: float
    """S [m], signed distance of P56 from the cylinder x² + y² = d4²: 0 at the shoulder one."""
    det_j: float
    """det J [m³] (numeric)."""
    manipulability: float
    """√det(J Jᵀ) [m³]."""
    sigma_min: float
    """Smallest singular value of J [mixed units, m or 1]."""
    nearest: SingularityName
    """Which singularity is nearest on the normalised scale."""
    p56_m: tuple[float, float, float]
    """P56, the intersection of axes 5 and 6 (DH frame 5 origin), in Σ_M [m]."""
    flange_m: tuple[float, float, float]
    """Flange origin (DH frame 6, no TCP offset) in Σ_M [m]."""

    def as_dict(self) -> dict[str, object]:
        return {
            "det_j": self.det_j,
            "elbow": self.elbow,
            "wrist": self.wrist,
            "shoulder": self.shoulder,
            "manipulability": self.manipulability,
            "sigma_min": self.sigma_min,
            "nearest": self.nearest,
            "p56": list(self.p56_m),
            "flange": list(self.flange_m),
        }


def singularity_report(arm: ArmModel, q_rad: Array) -> SingularityReport:
    """All singularity measures at ``q_rad`` (the slow, complete form; used by the CLI)."""
    q = np.asarray(q_rad, dtype=float).reshape(6)
    frames = dh_frames(arm, q)
    jac = jacobian_geometric_m(arm, q)
    sv = np.linalg.svd(jac, compute_uv=False)
    elbow = abs(math.sin(q[2]))
    wrist = abs(math.sin(q[4]))
    shoulder = shoulder_metric_m(arm, q)
    p56 = frames[5][:3, 3]
    flange = frames[6][:3, 3]
    with np.errstate(divide="ignore"):  # LAPACK's LU meets an exact 0 on some singular poses
        det_j = float(np.linalg.det(jac))
    return SingularityReport(
        elbow=elbow,
        wrist=wrist,
        shoulder=shoulder,
        det_j=det_j,
        manipulability=float(np.prod(sv)),
        sigma_min=float(sv[-1]),
        nearest=nearest_singularity(elbow, wrist, shoulder, shoulder_scale_m(arm)),
        p56_m=(float(p56[0]), float(p56[1]), float(p56[2])),
        flange_m=(float(flange[0]), float(flange[1]), float(flange[2])),
    )
