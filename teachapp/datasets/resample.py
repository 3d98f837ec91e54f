"""The ticks of a recording as arrays, sampled at fixed times.

A recording holds one tick per control cycle (500 Hz on the robot, with jitter and, rarely, a
tick the recorder dropped). A dataset or a trajectory wants samples at ``t_k = t_0 + k / rate``.
:func:`sample` gives each column at ``t_k`` by **linear interpolation between the two ticks
around it** (``numpy.interp``; a ``t_k`` that falls on a tick takes that tick exactly, and at
500 Hz with a rate that divides 500 every ``t_k`` does). Beyond the last tick the last value
is held. The heading θ is the unwrapped one the recording stores, so interpolating it never
crosses ±π the wrong way.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from teachapp.errors import InvalidInputError
from teachapp.recording.records import TickRecord

Array = NDArray[np.float64]

TICK_FIELDS: dict[str, int] = {
    "q_rad": 6,
    "qd_rad_s": 6,
    "qd_cmd_rad_s": 6,
    "base_pose_world": 3,
    "base_twist_base": 2,
    "wrench_ext_base": 6,
}
"""The tick fields the writers sample, with their lengths."""


@dataclass(frozen=True)
class TickArrays:
    """The sampled fields of a recording: ``t_ns`` (strictly increasing) and one (N, n) array
    per field of :data:`TICK_FIELDS`."""

    t_ns: NDArray[np.int64]
    fields: dict[str, Array]


def tick_arrays(ticks: Sequence[TickRecord]) -> TickArrays:
    """Stack the fields of ``ticks``; a tick with the time of the one before it is skipped
    (interpolation needs strictly increasing times)."""
    t = np.array([tick.t_ns for tick in ticks], dtype=np.int64)
    keep = np.ones(len(t), dtype=bool)
    keep[1:] = np.diff(t) > 0
    fields = {
        name: np.array([getattr(tick, name) for tick in ticks], dtype=float).reshape(-1, n)[keep]
        for name, n in TICK_FIELDS.items()
    }
    return TickArrays(t_ns=t[keep], fields=fields)


def frame_times_ns(t_first_ns: int, t_last_ns: int, rate_hz: float) -> NDArray[np.int64]:
    """``t_0 + k / rate`` [ns] for every k with ``t_k ≤ t_last`` (the first frame at the first
    tick)."""
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise InvalidInputError(f"the rate must be a positive number of Hz, not {rate_hz}")
    n = math.floor((t_last_ns - t_first_ns) * rate_hz / 1e9 + 1e-9) + 1
    k = np.arange(n, dtype=np.int64)
    return t_first_ns + np.round(k * (1e9 / rate_hz)).astype(np.int64)


def sample(arrays: TickArrays, name: str, t_query_ns: NDArray[np.int64]) -> Array:
    """Field ``name`` at the times ``t_query_ns``, linearly interpolated (module docstring)."""
    values = arrays.fields[name]
    t_s = (arrays.t_ns - arrays.t_ns[0]) * 1e-9
    tq_s = (np.asarray(t_query_ns, dtype=np.int64) - arrays.t_ns[0]) * 1e-9
    return np.stack([np.interp(tq_s, t_s, values[:, j]) for j in range(values.shape[1])], axis=1)
