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
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from teachapp.kinematics.arm_models import ArmModel
from teachapp.kinematics.dh import dh_frames, jacobian_geometric_m

Array = NDArray[np.float64]
SingularityName = Literal["elbow", "wrist", "shoulder"]


def shoulder_metric_m(arm: ArmModel, q_rad: Array) -> float:
    """S = a2 cos q2 + a3 cos(q2+q3) + d5 sin(q2+q3+q4) [m] (Eq. 4's third factor, §2.2)."""
    q2, q3, q4 = float(q_rad[1]), float(q_rad[2]), float(q_rad[3])
    return arm.a2 * math.cos(q2) + arm.a3 * math.cos(q2 + q3) + arm.d5 * math.sin(q2 + q3 + q4)


def det_j_closed_form(arm: ArmModel, q_rad: Array) -> float:
    """det J = a2 · a3 · sin q3 · sin q5 · S of the geometric flange Jacobian in Σ_M [m³].

    The Plücker-line Jacobian of Eq. 1–3 has the opposite sign (the spec's −a2·a3·…).
    """
    return arm.a2 * arm.a3 * math.sin(q_rad[2]) * math.sin(q_rad[4]) * shoulder_metric_m(arm, q_rad)


def shoulder_scale_m(arm: ArmModel) -> float:
    """|a2| + |a3| + d5 [m]: the largest |S|; normalises S for :func:`nearest_singularity`."""
    return abs(arm.a2) + abs(arm.a3) + abs(arm.d5)


def nearest_singularity(
    arm: ArmModel, elbow: float, wrist: float, shoulder_m: float
) -> SingularityName:
    """The singularity with the smallest normalised distance (module docstring)."""
    scores: dict[SingularityName, float] = {
        "elbow": abs(elbow),
        "wrist": abs(wrist),
        "shoulder": abs(shoulder_m) / shoulder_scale_m(arm),
    }
    return min(scores, key=lambda k: scores[k])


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
    return SingularityReport(
        elbow=elbow,
        wrist=wrist,
        shoulder=shoulder,
        det_j=float(np.linalg.det(jac)),
        manipulability=float(np.prod(sv)),
        sigma_min=float(sv[-1]),
        nearest=nearest_singularity(arm, elbow, wrist, shoulder),
        p56_m=(float(p56[0]), float(p56[1]), float(p56[2])),
        flange_m=(float(flange[0]), float(flange[1]), float(flange[2])),
    )
