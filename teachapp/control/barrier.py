"""Guards that hold: a barrier guard profile, and a shoulder guard on the metric S.

**The barrier profile.** The paper's guards are linear springs (``"linear"``,
:func:`teachapp.control.guards.linear_profile`): magnitude = k · depth, at most k · width at the
singularity itself. An operator force F along the guard's direction therefore settles at

    depth* = F / k            (linear; the paper's elbow: |q3|* = t3 − F / k3)

and any F ≥ k · width reaches the singularity: F = k3 · t3 = 30 N/rad × 1.2 rad = 36 N defeats
the elbow guard of Table 1, k5 · 0.6 rad = 0.6 N·m (as τ5) the wrist guard.

The barrier keeps the paper's slope at the threshold but grows without bound at a minimum
distance d_min = ``BARRIER_MIN_FRACTION`` × width from the singularity. With the room
W = width − d_min::

    magnitude = k · depth · W / (W − depth)       for 0 ≤ depth < W
    depth*    = F · W / (k W + F)                 (equilibrium under a constant F)
    distance* = width − depth* = d_min + k W² / (k W + F)  > d_min   for every finite F

so no bounded force reaches d_min; dmagnitude/ddepth = k at depth = 0 (the guard engages as
softly as the paper's). The magnitude is capped at ``BARRIER_CAP_FACTOR`` × k × width so a
numerically huge value never enters the controller; the cap (3600 N for the elbow, 60 N·m as τ5
for the wrist with Table 1 gains) lies beyond the FT sensor range of the safety supervisor
(500 N / 50 N·m), so an operator force that the supervisor accepts cannot reach it.

The profile has the signature of :data:`teachapp.control.guards.GuardProfile`,
``profile(depth, width, gain) -> magnitude``, so it is selected like the linear one
(``ControllerParams.guard_profile = "barrier"``).

**The shoulder guard** (``CONTROL_SPEC.md`` §2.2, §3.8). S is the signed distance [m] of P56
(the wrist centre) from the cylinder x² + y² = d4² about axis 1: ρ² = d4² + S² with ρ the
horizontal distance of P56 from axis 1. |S| grows with ρ, so a force that moves P56 straight
away from axis 1, horizontally, moves the arm away from the shoulder singularity::

    f̃_S = profile(t_S − |S|, t_S, k_S) · e_ρ     if |S| < t_S, else 0;   τ̃_S = 0
    e_ρ = (P56 − O_M)_xy / |(P56 − O_M)_xy|      (horizontal, in Σ_B)

With the barrier profile the arm cannot come closer than d_min = ``BARRIER_MIN_FRACTION`` · t_S
to the shoulder singularity, which is what lets the inner circle r_i shrink (``docs/safety.md``
measures the workspace this gives back, :mod:`teachapp.safety.workspace`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

BARRIER_MIN_FRACTION = 0.1
"""d_min / width: the barrier's wall sits at 10 % of the guard's width from the singularity [-]
(elbow, Table 1: 0.12 rad; wrist: 0.06 rad; shoulder with t_S = 0.15 m: 0.015 m)."""
BARRIER_CAP_FACTOR = 100.0
"""Cap of the barrier's magnitude in units of k · width [-]."""

SHOULDER_THRESHOLD_M = 0.15
"""Default shoulder guard threshold t_S: engages when |S| < 0.15 m [m]."""
SHOULDER_GAIN_N_M = 300.0
"""Default shoulder guard gain k_S [N/m] (the paper's push spring k_push)."""


def barrier_profile(depth: float, width: float, gain: float) -> float:
    """Barrier guard magnitude (module docstring) [N or N·m].

    ``depth`` ≥ 0: how far past the threshold, toward the singularity [rad or m];
    ``width`` > 0: threshold-to-singularity distance [rad or m]; ``gain`` ≥ 0: k.
    Returns 0 for depth ≤ 0, the cap at and beyond the wall.
    """
    if depth <= 0.0 or gain <= 0.0:
        return 0.0
    cap = BARRIER_CAP_FACTOR * gain * width
    room = (1.0 - BARRIER_MIN_FRACTION) * width
    if depth >= room:
        return cap
    return min(gain * depth * room / (room - depth), cap)


def barrier_equilibrium_distance(force: float, width: float, gain: float) -> float:
    """Distance from the singularity where the barrier balances a constant ``force``.

    d_min + k W² / (k W + F), for F ≥ 0 below the cap (above it: d_min, the wall).
    """
    d_min = BARRIER_MIN_FRACTION * width
    room = width - d_min
    if force >= BARRIER_CAP_FACTOR * gain * width:
        return d_min
    return d_min + gain * room * room / (gain * room + max(force, 0.0))


def linear_equilibrium_distance(force: float, width: float, gain: float) -> float:
    """Distance from the singularity where the paper's linear guard balances ``force``:
    width − F / k, and 0 (the singularity) for F ≥ k · width (the guard is defeated)."""
    return max(width - max(force, 0.0) / gain, 0.0)


def linear_defeat_force(width: float, gain: float) -> float:
    """The smallest constant force that drives the linear guard into its singularity: k · width."""
    return gain * width


def shoulder_guard_force(
    shoulder_m: float,
    p56_x_m: float,
    p56_y_m: float,
    o_m_x_m: float,
    o_m_y_m: float,
    t_shoulder_m: float,
    k_shoulder_n_m: float,
    profile: Callable[[float, float, float], float],
) -> tuple[float, float, float, bool]:
    """(f̃_x, f̃_y, f̃_z [N] in Σ_B, active) of the shoulder guard (module docstring).

    ``shoulder_m`` = S [m]; (p56_x, p56_y) and (o_m_x, o_m_y) are P56 and the arm base O_M in
    Σ_B [m] (axis 1 is vertical through O_M for a level mount); ``profile`` a guard profile
    ``(depth, width, gain) -> magnitude``. f̃_z = 0: the force is horizontal.
    """
    depth = t_shoulder_m - abs(shoulder_m)
    if depth <= 0.0:
        return 0.0, 0.0, 0.0, False
    ex, ey = p56_x_m - o_m_x_m, p56_y_m - o_m_y_m
    norm = math.hypot(ex, ey)
    if norm == 0.0:  # P56 on axis 1: impossible for d4 > 0 (ρ ≥ d4); no direction to push
        return 0.0, 0.0, 0.0, True
    magnitude = profile(depth, t_shoulder_m, k_shoulder_n_m)
    return magnitude * ex / norm, magnitude * ey / norm, 0.0, True
