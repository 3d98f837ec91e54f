"""The waypoint program as a time-parametrised trajectory of the arm joints and the base.

Choice of time law (documented in ``docs/recording-format.md``): the robot stops at every
waypoint. Between two waypoints

- the **arm** moves on the straight line in joint space, q(t) = q_a + (q_b − q_a) · s(t), with
  s a trapezoidal profile from 0 to 1 (:mod:`teachapp.program.profiles`) whose limits are those
  of the leading joint: ṡ ≤ min_j q̇_max,j / |Δq_j|, s̈ ≤ min_j q̈_max,j / |Δq_j|. Every joint
  therefore stays within its speed and acceleration limit and all joints start and stop
  together, as a UR ``movej`` does; the move is time-optimal for that path and that law;
- the **base** (a unicycle) turns on the spot towards the goal, drives straight, and turns to
  the goal heading (forwards or backwards, whichever needs less turning), each phase a
  trapezoid within the base limits (0.5 m/s, 0.5 rad/s by default);
- both start together; the shorter one is stretched (same acceleration, lower peak) so both
  arrive together, and the robot dwells at the waypoint for ``dwell_s``.

The path between waypoints is checked against the arm's singularities (|sin q3|, |sin q5|, |S|
must stay above a margin): a straight joint move through one is refused with a clear error.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from teachapp.errors import InvalidInputError
from teachapp.kinematics.arm_models import ArmModel
from teachapp.kinematics.singularity import shoulder_metric_m
from teachapp.program.profiles import Trapezoid

Array = NDArray[np.float64]

DEFAULT_JOINT_SPEED_RAD_S = 1.05  # [rad/s] UR movej default, capped by the arm's limits
DEFAULT_JOINT_ACCEL_RAD_S2 = 1.4  # [rad/s²] UR movej default
DEFAULT_BASE_SPEED_M_S = 0.5  # [m/s]
DEFAULT_BASE_ACCEL_M_S2 = 0.5  # [m/s²]
DEFAULT_BASE_TURN_RAD_S = 0.5  # [rad/s]
DEFAULT_BASE_TURN_ACCEL_RAD_S2 = 1.0  # [rad/s²]
DEFAULT_DWELL_S = 0.5  # [s] rest at each waypoint
SINGULARITY_MARGIN = 0.02  # [-] and [m]: |sin q3|, |sin q5|, |S| stay above this on a move
BASE_DRIVE_EPS_M = 1e-4  # [m] shorter moves are a pure turn (the offset stays)


BASE_MOVE_EPS_M = 1e-3  # [m] a base pose change below this is no base move
BASE_MOVE_EPS_RAD = 1e-3  # [rad]


def wrap_angle(angle_rad: float) -> float:
    """The angle in (−π, π] [rad]."""
    return math.remainder(angle_rad, 2.0 * math.pi)


BasePoseWorld = Sequence[float] | NDArray[np.float64]
"""A base pose (x [m], y [m], θ [rad]) in Σ_W."""


def base_offset(from_world: BasePoseWorld, to_world: BasePoseWorld) -> tuple[float, float]:
    """Distance [m] and |heading change| [rad] between two base poses (x, y, θ) in Σ_W."""
    return (
        math.hypot(
            float(to_world[0]) - float(from_world[0]), float(to_world[1]) - float(from_world[1])
        ),
        abs(wrap_angle(float(to_world[2]) - float(from_world[2]))),
    )


def base_moves(from_world: BasePoseWorld, to_world: BasePoseWorld) -> bool:
    """Whether going from one base pose to the other drives the base (the one rule for the
    executor's base phase, ``run --robot ur``'s refusal and the URScript's base comments):
    further than :data:`BASE_MOVE_EPS_M` or turned by more than :data:`BASE_MOVE_EPS_RAD`."""
    d_m, d_rad = base_offset(from_world, to_world)
    return d_m > BASE_MOVE_EPS_M or d_rad > BASE_MOVE_EPS_RAD


@dataclass(frozen=True)
class ProgramLimits:
    """Limits the program plans within (per joint; base forward and turning)."""

    qd_max_rad_s: tuple[float, ...]
    qdd_max_rad_s2: tuple[float, ...]
    base_v_max_m_s: float = DEFAULT_BASE_SPEED_M_S
    base_a_max_m_s2: float = DEFAULT_BASE_ACCEL_M_S2
    base_omega_max_rad_s: float = DEFAULT_BASE_TURN_RAD_S
    base_alpha_max_rad_s2: float = DEFAULT_BASE_TURN_ACCEL_RAD_S2
    dwell_s: float = DEFAULT_DWELL_S

    @staticmethod
    def for_arm(
        arm: ArmModel,
        *,
        speed_scale: float = 1.0,
        joint_speed_rad_s: float = DEFAULT_JOINT_SPEED_RAD_S,
        joint_accel_rad_s2: float = DEFAULT_JOINT_ACCEL_RAD_S2,
    ) -> ProgramLimits:
        """UR ``movej`` defaults (1.05 rad/s, 1.4 rad/s²), capped at the arm's speed limits
        and scaled by ``speed_scale`` ∈ (0, 1] (joints and base alike)."""
        if not (math.isfinite(speed_scale) and 0.0 < speed_scale <= 1.0):
            raise InvalidInputError(f"speed scale must be in (0, 1], not {speed_scale}")
        qd = tuple(speed_scale * min(joint_speed_rad_s, v) for v in arm.qd_max_rad_s)
        qdd = tuple(speed_scale * joint_accel_rad_s2 for _ in range(6))
        return ProgramLimits(
            qd_max_rad_s=qd,
            qdd_max_rad_s2=qdd,
            base_v_max_m_s=speed_scale * DEFAULT_BASE_SPEED_M_S,
            base_a_max_m_s2=speed_scale * DEFAULT_BASE_ACCEL_M_S2,
            base_omega_max_rad_s=speed_scale * DEFAULT_BASE_TURN_RAD_S,
            base_alpha_max_rad_s2=speed_scale * DEFAULT_BASE_TURN_ACCEL_RAD_S2,
        )


@dataclass(frozen=True)
class BasePhase:
    """One phase of a base move: a turn by ``sign·profile.distance`` [rad] or a drive [m]."""

    kind: str  # "turn" or "drive"
    sign: float
    profile: Trapezoid


@dataclass(frozen=True)
class Segment:
    """From waypoint a to waypoint b: the joint line, the base phases, the common duration."""

    t0_s: float
    q_from: Array
    q_to: Array
    arm: Trapezoid
    base_from: Array
    base_to: Array
    base_phases: tuple[BasePhase, ...]
    base_end: Array
    """Where the base phases end: ``base_to`` with the heading reached modulo 2π."""
    move_s: float
    """Duration of the motion [s] (arm and base arrive together)."""
    dwell_s: float

    @property
    def t_arrive_s(self) -> float:
        return self.t0_s + self.move_s

    @property
    def t_end_s(self) -> float:
        return self.t0_s + self.move_s + self.dwell_s


def arm_profile(q_from: Array, q_to: Array, limits: ProgramLimits) -> Trapezoid:
    """The path profile s(t) ∈ [0, 1] of the joint line q_from → q_to (leading-joint limits)."""
    delta = np.abs(np.asarray(q_to, float) - np.asarray(q_from, float))
    moving = delta > 1e-12
    if not np.any(moving):
        return Trapezoid.fastest(0.0, 1.0, 1.0)
    v = float(np.min(np.asarray(limits.qd_max_rad_s)[moving] / delta[moving]))
    a = float(np.min(np.asarray(limits.qdd_max_rad_s2)[moving] / delta[moving]))
    return Trapezoid.fastest(1.0, v, a)


def base_phases(base_from: Array, base_to: Array, limits: ProgramLimits) -> tuple[BasePhase, ...]:
    """Turn, drive, turn from pose (x, y, θ) to pose (x, y, θ) [m, m, rad] (unicycle)."""
    x0, y0, th0 = (float(v) for v in base_from)
    x1, y1, th1 = (float(v) for v in base_to)
    dx, dy = x1 - x0, y1 - y0
    dist = math.hypot(dx, dy)

    def turn(angle: float) -> BasePhase:
        return BasePhase(
            "turn",
            1.0 if angle >= 0 else -1.0,
            Trapezoid.fastest(
                abs(angle), limits.base_omega_max_rad_s, limits.base_alpha_max_rad_s2
            ),
        )

    if dist < BASE_DRIVE_EPS_M:
        angle = wrap_angle(th1 - th0)
        return (turn(angle),) if angle != 0.0 else ()
    heading = math.atan2(dy, dx)
    forward = wrap_angle(heading - th0)
    backward = wrap_angle(heading + math.pi - th0)
    drive_sign = 1.0 if abs(forward) <= abs(backward) else -1.0
    first = forward if drive_sign > 0 else backward
    drive_heading = th0 + first
    drive = BasePhase(
        "drive", drive_sign, Trapezoid.fastest(dist, limits.base_v_max_m_s, limits.base_a_max_m_s2)
    )
    # The shortest last turn: the goal heading is reached modulo 2π (the same pose).
    return (turn(first), drive, turn(wrap_angle(th1 - drive_heading)))


def base_pose_along(start: Array, phases: Sequence[BasePhase], t_s: float) -> Array:
    """The base pose [m, m, rad] at time t_s after the start of the phases."""
    x, y, th = (float(v) for v in start)
    t = t_s
    for phase in phases:
        s = phase.sign * phase.profile.position(t)
        if phase.kind == "turn":
            th += s
        else:
            x += s * math.cos(th)
            y += s * math.sin(th)
        t -= phase.profile.duration_s
        if t <= 0.0:
            break
    return np.array([x, y, th])


def check_singularities(arm: ArmModel, q_from: Array, q_to: Array, label: str) -> None:
    """Refuse a joint line that passes within SINGULARITY_MARGIN of a singular set."""
    for s in np.linspace(0.0, 1.0, 101):
        q = q_from + (q_to - q_from) * s
        for name, value in (
            ("elbow (|sin q3|)", abs(math.sin(q[2]))),
            ("wrist (|sin q5|)", abs(math.sin(q[4]))),
            ("shoulder (|S| [m])", abs(shoulder_metric_m(arm, q))),
        ):
            if value < SINGULARITY_MARGIN:
                raise InvalidInputError(
                    f"the joint move {label} passes through the {name} singularity "
                    f"({value:.4f} < {SINGULARITY_MARGIN}); the simulated robot would stop. "
                    "Mark an intermediate waypoint that stays clear of it."
                )


@dataclass
class ProgramPlan:
    """The whole program: the start pose, then one segment per waypoint."""

    q_start: Array
    base_start: Array
    segments: list[Segment] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        return self.segments[-1].t_end_s if self.segments else 0.0

    def reference(self, t_s: float) -> tuple[Array, Array]:
        """(q_ref [rad], base pose ref [m, m, rad]) at time t_s (held after the end)."""
        if not self.segments:
            return self.q_start.copy(), self.base_start.copy()
        starts = [seg.t0_s for seg in self.segments]
        k = max(bisect.bisect_right(starts, t_s) - 1, 0)
        seg = self.segments[k]
        t = t_s - seg.t0_s
        if t <= 0.0 and k == 0:
            return seg.q_from.copy(), seg.base_from.copy()
        s = seg.arm.position(t)
        q = seg.q_from + (seg.q_to - seg.q_from) * s
        if t >= seg.move_s:
            return seg.q_to.copy(), seg.base_end.copy()
        return q, base_pose_along(seg.base_from, seg.base_phases, t)


def plan_program(
    arm: ArmModel,
    q_start: Array,
    base_start: Array,
    q_waypoints: Sequence[Array],
    base_waypoints: Sequence[Array],
    limits: ProgramLimits,
) -> ProgramPlan:
    """Plan start → waypoint 0 → waypoint 1 → … (module docstring)."""
    if len(q_waypoints) != len(base_waypoints):
        raise InvalidInputError("every waypoint needs a joint configuration and a base pose")
    plan = ProgramPlan(np.asarray(q_start, float).copy(), np.asarray(base_start, float).copy())
    q_prev, b_prev, t = plan.q_start, plan.base_start, 0.0
    for i, (q_wp, b_wp) in enumerate(zip(q_waypoints, base_waypoints, strict=True)):
        q_to = np.asarray(q_wp, float).reshape(6)
        b_to = np.asarray(b_wp, float).reshape(3)
        if not (np.all(np.isfinite(q_to)) and np.all(np.isfinite(b_to))):
            raise InvalidInputError(f"waypoint {i} has non-finite joints or base pose")
        check_singularities(arm, q_prev, q_to, f"to waypoint {i}")
        arm_prof = arm_profile(q_prev, q_to, limits)
        phases = base_phases(b_prev, b_to, limits)
        base_s = sum(p.profile.duration_s for p in phases)
        move_s = max(arm_prof.duration_s, base_s)
        stretched = arm_prof.stretched(move_s) if arm_prof.distance else arm_prof
        # The base keeps its fastest phases and then waits at the goal.
        b_end = base_pose_along(b_prev, phases, base_s + 1.0)
        b_end[:2] = b_to[:2]  # exactly the goal position (the phases reach it up to rounding)
        plan.segments.append(
            Segment(t, q_prev, q_to, stretched, b_prev, b_to, phases, b_end, move_s, limits.dwell_s)
        )
        t += move_s + limits.dwell_s
        b_prev, q_prev = b_end, q_to
    return plan
