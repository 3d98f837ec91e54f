"""Sensor and state validation: NaN / range checks, stale-data detection, bias and dead band.

Every function here is pure or holds a few numbers of state; none allocates more than its result.
All wrenches are in the force-torque sensor frame Σ_S, (force [N], torque [N·m]) linear first,
torque about the sensor origin: the dead band and the bias are applied there, before the
controller rotates the wrench into Σ_B (a rotation keeps |f| and |τ|, so a norm dead band in Σ_S
is the same dead band in Σ_B).

Fault kinds (the ``fault`` strings of :class:`teachapp.recording.records.TickRecord`):

=================  ===================================================================
``nan_wrench``     a wrench component is NaN or ±inf
``wrench_range``   a force axis beyond ``force_range_n`` or a torque axis beyond
                   ``torque_range_nm`` (the sensor saturates or is broken)
``nan_state``      a joint position or velocity, or the base pose or twist, is not finite
``bad_state``      an array of the state has the wrong shape
``stale_sensor``   the FT sample sequence number did not change for more than
                   ``stale_ticks`` ticks (dropout)
``frozen_clock``   the robot clock did not advance for more than ``stale_ticks`` ticks
=================  ===================================================================
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from teachapp.robot.backend import RobotState

Array = NDArray[np.float64]

FAULT_NAN_WRENCH = "nan_wrench"
FAULT_WRENCH_RANGE = "wrench_range"
FAULT_NAN_STATE = "nan_state"
FAULT_BAD_STATE = "bad_state"
FAULT_STALE_SENSOR = "stale_sensor"
FAULT_FROZEN_CLOCK = "frozen_clock"


def wrench_fault(wrench_sensor: Array, force_range_n: float, torque_range_nm: float) -> str:
    """'' when the 6-vector is finite and within the sensor range per axis, else the fault kind.

    The range is per axis, as FT sensors specify it (e.g. ±500 N on each of Fx, Fy, Fz).
    """
    if getattr(wrench_sensor, "shape", None) != (6,):
        return FAULT_BAD_STATE
    w = wrench_sensor.tolist()  # six Python floats: cheaper than numpy reductions at this size
    try:
        for x in w:
            if not math.isfinite(x):
                return FAULT_NAN_WRENCH
    except TypeError:  # not real numbers (complex, objects)
        return FAULT_BAD_STATE
    f_max = max(abs(w[0]), abs(w[1]), abs(w[2]))
    t_max = max(abs(w[3]), abs(w[4]), abs(w[5]))
    if f_max > force_range_n or t_max > torque_range_nm:
        return FAULT_WRENCH_RANGE
    return ""


def _vector_fault(x: object, n: int) -> str:
    if getattr(x, "shape", None) != (n,):
        return FAULT_BAD_STATE
    try:
        for v in x.tolist():  # type: ignore[attr-defined]
            if not math.isfinite(v):
                return FAULT_NAN_STATE
    except TypeError:  # not real numbers (complex, objects)
        return FAULT_BAD_STATE
    return ""


def state_fault(state: RobotState) -> str:
    """'' when joints, base pose and base twist are finite arrays of the right shape."""
    return (
        _vector_fault(state.q_rad, 6)
        or _vector_fault(state.qd_rad_s, 6)
        or _vector_fault(state.base_pose_world, 3)
        or _vector_fault(state.base_twist_base, 2)
    )


class ChangeWatch:
    """Counts consecutive ticks in which a value did not change (a sequence number, a clock).

    ``update(value)`` returns True once the value has been unchanged (or, for a clock, not
    increasing) for more than ``limit_ticks`` consecutive ticks. The first value is never stale.
    """

    __slots__ = ("_last", "_monotonic", "_unchanged", "limit_ticks")

    def __init__(self, limit_ticks: int, *, monotonic: bool = False) -> None:
        self.limit_ticks = int(limit_ticks)
        self._monotonic = monotonic
        self._last: int | None = None
        self._unchanged = 0

    def update(self, value: int) -> bool:
        last = self._last
        if last is None:
            fresh = True
        elif self._monotonic:
            fresh = value > last
        else:
            fresh = value != last
        if fresh:
            self._last = value
            self._unchanged = 0
        else:
            self._unchanged += 1
        return self._unchanged > self.limit_ticks

    @property
    def unchanged_ticks(self) -> int:
        return self._unchanged

    def reset(self) -> None:
        self._last = None
        self._unchanged = 0


def apply_dead_band(
    wrench: Array, dead_band_force_n: float, dead_band_torque_nm: float, out: Array
) -> Array:
    """Norm dead band on force and torque separately, continuous and direction-preserving.

        f_out = f · max(0, |f| − δ_f) / |f|,   τ_out = τ · max(0, |τ| − δ_τ) / |τ|

    A reading below the band is zero; above it, the magnitude shrinks by the band so the output
    has no step at the band edge and keeps the direction (a per-axis band would bend it).
    ``out`` may be ``wrench`` itself.
    """
    for lo, band in ((0, dead_band_force_n), (3, dead_band_torque_nm)):
        x, y, z = float(wrench[lo]), float(wrench[lo + 1]), float(wrench[lo + 2])
        norm = math.sqrt(x * x + y * y + z * z)
        if norm <= band:
            out[lo] = out[lo + 1] = out[lo + 2] = 0.0
        else:
            gain = (norm - band) / norm
            out[lo], out[lo + 1], out[lo + 2] = x * gain, y * gain, z * gain
    return out


class BiasCompensator:
    """The force-torque bias: the sensor's reading with nobody touching the tool, in Σ_S.

    ``clean(raw, out) = dead_band(raw − bias)``. The bias is set by a zeroing action
    (:meth:`set`); it is a property of the sensor and its mount, so a supervisor reset keeps it.
    """

    __slots__ = ("bias_sensor", "dead_band_force_n", "dead_band_torque_nm")

    def __init__(self, dead_band_force_n: float, dead_band_torque_nm: float) -> None:
        self.bias_sensor = np.zeros(6)
        self.dead_band_force_n = dead_band_force_n
        self.dead_band_torque_nm = dead_band_torque_nm

    def set(self, wrench_sensor: Array) -> None:
        self.bias_sensor[:] = wrench_sensor

    def clear(self) -> None:
        self.bias_sensor[:] = 0.0

    def clean(self, wrench_sensor: Array, out: Array) -> Array:
        np.subtract(wrench_sensor, self.bias_sensor, out=out)
        return apply_dead_band(out, self.dead_band_force_n, self.dead_band_torque_nm, out)
