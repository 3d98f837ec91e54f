"""Operator models: the hand that guides the simulated robot.

An operator model returns the wrench the operator's hand applies at the EE, in Σ_W, torque about
the EE point (force [N], torque [N·m], linear first), given the time and the TCP pose in Σ_W.
:class:`teachapp.robot.sim.SimulatedChimera` asks its operator once per period and reports the
result through its simulated FT sensor.

Usage::

    from teachapp.robot.operator import SpringHand, WrenchProfileHand

    # A scripted pull: 30 N along −x_W, 0.5 s ramp, 4 s hold, released.
    hand = WrenchProfileHand(np.array([-30.0, 0, 0, 0, 0, 0]), start_s=0.5, ramp_s=0.5, hold_s=4.0)

    # The browser gizmo: the hand follows a target; wrench = stiffness × offset, capped.
    hand = SpringHand(stiffness_n_m=300.0, force_max_n=60.0)
    hand.set_target(np.array([-1.0, 0.0, 1.2]))              # position in Σ_W [m]
    hand.set_target(p, quat_world_xyzw=np.array([0, 0, 0, 1]))  # and an orientation (x, y, z, w)
    hand.release()                                           # hand off: zero wrench

    sim.set_operator(hand)

:class:`SpringHand` is thread-safe (its target may be set from a UI thread while the control
thread reads the wrench). A scripted spring hand follows a path, a function of time that returns
the target (or ``None``: released); a person steers that way, and it keeps a pushed base
straight where a force of fixed direction jackknifes it (``CONTROL_SPEC.md`` §4).
"""

from __future__ import annotations

import bisect
import itertools
import math
import threading
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from teachapp.errors import InvalidInputError

Array = NDArray[np.float64]

HandTarget = tuple[Array, Array | None]
"""(position in Σ_W [m], orientation R_world_target (3×3) or None for no torque)."""
HandPath = Callable[[float], HandTarget | None]
"""t [s] → target, or None when the hand is released."""


class OperatorModel(Protocol):
    """Anything that applies a wrench at the EE."""

    def wrench_world(self, t_s: float, p_tcp_world_m: Array, R_world_tcp: Array) -> Array:
        """(f [N], τ [N·m] about the EE point) in Σ_W at time ``t_s`` [s], shape (6,)."""
        ...


class NoHand:
    """Nobody touches the robot: zero wrench."""

    def wrench_world(self, t_s: float, p_tcp_world_m: Array, R_world_tcp: Array) -> Array:
        return np.zeros(6)


class WrenchProfileHand:
    """A wrench of fixed direction in Σ_W with a ramp–hold–release profile.

    Envelope: 0 before ``start_s``; linear ramp to 1 over ``ramp_s``; 1 for ``hold_s``; linear
    ramp down to 0 over ``release_s`` (the release); 0 after.
    """

    def __init__(
        self,
        wrench_world: Array,
        *,
        start_s: float = 0.0,
        ramp_s: float = 0.5,
        hold_s: float = 3.0,
        release_s: float = 0.05,
    ) -> None:
        w = np.asarray(wrench_world, dtype=float).reshape(6)
        if not np.all(np.isfinite(w)):
            raise InvalidInputError("wrench_world must be six finite numbers [N, N·m]")
        if min(start_s, ramp_s, hold_s, release_s) < 0.0:
            raise InvalidInputError("start_s, ramp_s, hold_s and release_s must be ≥ 0 [s]")
        self.wrench = w
        self.start_s = float(start_s)
        self.ramp_s = float(ramp_s)
        self.hold_s = float(hold_s)
        self.release_s = float(release_s)

    @property
    def hold_end_s(self) -> float:
        """Time the hold ends and the release begins [s]."""
        return self.start_s + self.ramp_s + self.hold_s

    @property
    def released_s(self) -> float:
        """Time the wrench is back to zero [s]."""
        return self.hold_end_s + self.release_s

    def envelope(self, t_s: float) -> float:
        """The profile's scale at ``t_s`` [s], in [0, 1]."""
        t = t_s - self.start_s
        if t <= 0.0:
            return 0.0
        if t < self.ramp_s:
            return t / self.ramp_s
        t -= self.ramp_s
        if t <= self.hold_s:
            return 1.0
        t -= self.hold_s
        if t < self.release_s:
            return 1.0 - t / self.release_s
        return 0.0

    def wrench_world(self, t_s: float, p_tcp_world_m: Array, R_world_tcp: Array) -> Array:
        return self.wrench * self.envelope(t_s)


class SpringHand:
    """The operator's hand as a spring to a target the operator moves (a person steering).

        f = cap(k (p_target − p_tcp), f_max)           [N], Σ_W
        τ = cap(k_rot log(R_target R_tcpᵀ), τ_max)     [N·m], Σ_W, only with a target orientation

    ``cap`` scales a vector down to the given norm. The target comes from :meth:`set_target`
    (interactive) or from a path (scripted, :meth:`follow`); :meth:`release` lets go.
    """

    def __init__(
        self,
        *,
        stiffness_n_m: float = 300.0,
        stiffness_rot_nm_rad: float = 5.0,
        force_max_n: float = 60.0,
        torque_max_nm: float = 5.0,
        path: HandPath | None = None,
    ) -> None:
        values = (stiffness_n_m, stiffness_rot_nm_rad, force_max_n, torque_max_nm)
        if not all(math.isfinite(v) and v >= 0.0 for v in values):
            raise InvalidInputError(
                "SpringHand stiffnesses and caps must be finite and ≥ 0 [N/m, N·m/rad, N, N·m]"
            )
        self.stiffness_n_m = float(stiffness_n_m)
        self.stiffness_rot_nm_rad = float(stiffness_rot_nm_rad)
        self.force_max_n = float(force_max_n)
        self.torque_max_nm = float(torque_max_nm)
        self._lock = threading.Lock()
        self._path: HandPath | None = path
        self._target: HandTarget | None = None

    def set_target(self, position_world_m: Array, quat_world_xyzw: Array | None = None) -> None:
        """Hold the hand at ``position_world_m`` [m] (and orientation, quaternion x, y, z, w)."""
        p = np.array(position_world_m, dtype=float).reshape(3)
        if not np.all(np.isfinite(p)):
            raise InvalidInputError("target position must be three finite numbers [m]")
        rot: Array | None = None
        if quat_world_xyzw is not None:
            quat = np.array(quat_world_xyzw, dtype=float).reshape(4)
            norm = float(np.linalg.norm(quat))
            if not math.isfinite(norm) or norm < 1e-9:
                raise InvalidInputError("target quaternion must be finite and non-zero (x,y,z,w)")
            x, y, z, w = quat / norm
            rot = pin.Quaternion(w, x, y, z).toRotationMatrix()
        with self._lock:
            self._path = None
            self._target = (p, rot)

    def follow(self, path: HandPath | None) -> None:
        """Follow a scripted path (t [s] → target or None); ``None`` stops following."""
        with self._lock:
            self._path = path
            self._target = None

    def release(self) -> None:
        """Let go: zero wrench until the next :meth:`set_target` or :meth:`follow`."""
        with self._lock:
            self._path = None
            self._target = None

    @property
    def holding(self) -> bool:
        """True while the hand holds a target (or follows a path)."""
        with self._lock:
            return self._target is not None or self._path is not None

    def target(self, t_s: float) -> HandTarget | None:
        """The target at time ``t_s`` [s], or None when released."""
        with self._lock:
            path, target = self._path, self._target
        return path(t_s) if path is not None else target

    def wrench_world(self, t_s: float, p_tcp_world_m: Array, R_world_tcp: Array) -> Array:
        target = self.target(t_s)
        out = np.zeros(6)
        if target is None:
            return out
        p_target, rot_target = target
        out[:3] = _capped(self.stiffness_n_m * (p_target - p_tcp_world_m), self.force_max_n)
        if rot_target is not None:
            err = pin.log3(rot_target @ R_world_tcp.T)
            out[3:] = _capped(self.stiffness_rot_nm_rad * err, self.torque_max_nm)
        return out


def _capped(v: Array, v_max: float) -> Array:
    norm = float(np.linalg.norm(v))
    return v * (v_max / norm) if norm > v_max else v


def linear_path(
    start_world_m: Array,
    velocity_world_m_s: Array,
    *,
    start_s: float,
    move_s: float,
    hold_s: float = 0.0,
    rotation_axis_world: Array | None = None,
    rotation_rate_rad_s: float = 0.0,
    R_world_start: Array | None = None,
) -> Callable[[float], HandTarget | None]:
    """A scripted hand path: hold at ``start`` until ``start_s``, move at constant velocity for
    ``move_s`` (optionally rotating about a fixed axis at a constant rate from ``R_world_start``),
    hold the end for ``hold_s``, then release (None).
    """
    p0 = np.array(start_world_m, dtype=float).reshape(3)
    vel = np.array(velocity_world_m_s, dtype=float).reshape(3)
    axis = None
    if rotation_axis_world is not None:
        axis = np.array(rotation_axis_world, dtype=float).reshape(3)
        axis = axis / float(np.linalg.norm(axis))
    r0 = None if R_world_start is None else np.array(R_world_start, dtype=float)
    t_end = start_s + move_s + hold_s

    def path(t_s: float) -> HandTarget | None:
        if t_s > t_end:
            return None
        tau = min(max(t_s - start_s, 0.0), move_s)
        p = p0 + vel * tau
        rot = None
        if r0 is not None:
            rot = r0
            if axis is not None and rotation_rate_rad_s != 0.0:
                rot = pin.exp3(axis * (rotation_rate_rad_s * tau)) @ r0
        return p, rot

    return path


def keyframe_path(
    keyframes: Sequence[tuple[float, Array]],
    *,
    R_world: Array | None = None,
    release_s: float,
) -> Callable[[float], HandTarget | None]:
    """A scripted hand path through ``keyframes`` ((time [s], position in Σ_W [m]), times
    increasing): held at the first before its time, straight lines at constant speed between
    them, held at the last until ``release_s``, then released (None). The orientation target is
    ``R_world`` throughout (None: no torque)."""
    times = [float(t) for t, _ in keyframes]
    points = [np.array(p, dtype=float).reshape(3) for _, p in keyframes]
    if not times or any(b <= a for a, b in itertools.pairwise(times)):
        raise InvalidInputError("keyframe times must be given and increasing [s]")
    rot = None if R_world is None else np.array(R_world, dtype=float)

    def path(t_s: float) -> HandTarget | None:
        if t_s > release_s:
            return None
        k = bisect.bisect_right(times, t_s)
        if k == 0:
            return points[0].copy(), rot
        if k == len(times):
            return points[-1].copy(), rot
        a = (t_s - times[k - 1]) / (times[k] - times[k - 1])
        return points[k - 1] + a * (points[k] - points[k - 1]), rot

    return path
