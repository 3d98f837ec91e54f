"""Scalar trapezoidal velocity profiles: the time law of every move of a waypoint program.

A move of length D ≥ 0 with speed limit V and acceleration limit A, from rest to rest::

    D ≥ V²/A (reaches V):   T = D/V + V/A,    accelerate for t_a = V/A, cruise, decelerate
    D < V²/A (triangle):    T = 2 √(D/A),      peak speed √(D·A)

This is the time-optimal rest-to-rest law under |ṡ| ≤ V, |s̈| ≤ A (bang-coast-bang). A profile
can be stretched to a longer duration T' ≥ T by lowering its cruise speed with the same A
(``stretched``): the peak speed v solves D = v (T' − v/A), v = (A T' − √(A² T'² − 4 A D)) / 2.
The velocity is continuous, the acceleration piecewise constant (like a UR ``movej``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from teachapp.errors import InvalidInputError


@dataclass(frozen=True)
class Trapezoid:
    """s(t) from 0 to ``distance`` over ``duration_s`` (rest to rest)."""

    distance: float
    """D ≥ 0 (units of s: rad, m or a path fraction)."""
    v_peak: float
    """Cruise (or peak) speed [units/s]."""
    accel: float
    """|s̈| during the ramps [units/s²]."""
    t_ramp_s: float
    """Duration of each ramp [s]."""
    duration_s: float
    """Total duration T [s]."""

    @staticmethod
    def fastest(distance: float, v_max: float, a_max: float) -> Trapezoid:
        """The time-optimal profile of a move of length ``distance`` under the two limits."""
        if not (math.isfinite(distance) and distance >= 0.0):
            raise InvalidInputError(f"a move length must be finite and ≥ 0, not {distance}")
        if not (v_max > 0.0 and a_max > 0.0 and math.isfinite(v_max) and math.isfinite(a_max)):
            raise InvalidInputError(
                f"speed and acceleration limits must be > 0, not {v_max}, {a_max}"
            )
        if distance == 0.0:
            return Trapezoid(0.0, 0.0, a_max, 0.0, 0.0)
        if distance >= v_max * v_max / a_max:
            t_ramp = v_max / a_max
            return Trapezoid(distance, v_max, a_max, t_ramp, distance / v_max + t_ramp)
        v_peak = math.sqrt(distance * a_max)
        t_ramp = v_peak / a_max
        return Trapezoid(distance, v_peak, a_max, t_ramp, 2.0 * t_ramp)

    def stretched(self, duration_s: float) -> Trapezoid:
        """The same move with the same acceleration, taking ``duration_s`` ≥ this duration."""
        if duration_s <= self.duration_s or self.distance == 0.0:
            return self if self.distance else Trapezoid(0.0, 0.0, self.accel, 0.0, duration_s)
        a, d, t = self.accel, self.distance, duration_s
        v = 0.5 * (a * t - math.sqrt(max(a * a * t * t - 4.0 * a * d, 0.0)))
        return Trapezoid(d, v, a, v / a, t)

    def position(self, t_s: float) -> float:
        """s(t), clamped to [0, D] outside [0, T]."""
        if t_s <= 0.0 or self.distance == 0.0:
            return 0.0
        if t_s >= self.duration_s:
            return self.distance
        a, v, tr, tt = self.accel, self.v_peak, self.t_ramp_s, self.duration_s
        if t_s < tr:
            return 0.5 * a * t_s * t_s
        if t_s <= tt - tr:
            return 0.5 * a * tr * tr + v * (t_s - tr)
        rest = tt - t_s
        return self.distance - 0.5 * a * rest * rest

    def velocity(self, t_s: float) -> float:
        """ṡ(t) (0 outside [0, T])."""
        if t_s <= 0.0 or t_s >= self.duration_s or self.distance == 0.0:
            return 0.0
        tr, tt = self.t_ramp_s, self.duration_s
        if t_s < tr:
            return self.accel * t_s
        if t_s <= tt - tr:
            return self.v_peak
        return self.accel * (tt - t_s)
