"""Validation of a program: typed findings per step, shown by the editor, enforced by export
and run.

Rules (``docs/programs.md``):

- ``joint_limit`` (error): a move's joint target outside the arm model's [q_min, q_max].
- ``speed_limit`` (error): a joint move's speed above the slowest moving joint's limit cannot be
  followed exactly; above every UR joint's limit it is refused (a linear move's TCP speed is
  checked against ``MAX_LINEAR_SPEED_M_S``).
- ``singular_path`` (error): along the path to a move (the joint line of a joint move, the
  Cartesian line of a linear move) |sin q3|, |sin q5| or |S| falls below
  ``SINGULARITY_MARGIN``; or a linear move's TCP line cannot be followed (IK fails).
- ``guard_zone`` (error): a linear move goes deeper into a singularity guard's zone (elbow
  |q3| < t3, wrist q5 outside [t5,lo, t5,hi], shoulder |S| < t_S when that guard is on) than
  either of its ends by more than ``GUARD_TOLERANCE``: the executor would drive the arm where the
  guards keep the worker away.
- ``blend_overlap`` (error): a blend radius larger than half the TCP distance to a neighbouring
  move's target (UR's rule: blends must not overlap).
- ``stop_point`` (warning): a blended move followed by an action: the robot stops there (the
  action happens at the pose), the blend is not used.
- ``blend_last`` (warning): a blend on the last move (the robot stops at the end anyway).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from teachapp.control.guards import elbow_guard_force, linear_profile, wrist_guard_torque
from teachapp.control.params import ControllerParams
from teachapp.errors import InvalidInputError
from teachapp.kinematics.mobile_manipulator import ArmKinematics
from teachapp.kinematics.singularity import shoulder_metric_m
from teachapp.program.linear import linear_path
from teachapp.program.model import (
    MAX_JOINT_SPEED_RAD_S,
    MAX_LINEAR_SPEED_M_S,
    MoveStep,
    Program,
)
from teachapp.program.trajectory import SINGULARITY_MARGIN

GUARD_TOLERANCE = 0.02  # [rad] and [m]: how much deeper than its ends a path may go


class Severity(StrEnum):
    ERROR = "error"
    """Export and run refuse the program."""
    WARNING = "warning"
    """The program runs; the editor shows what will happen."""


class FindingCode(StrEnum):
    JOINT_LIMIT = "joint_limit"
    SPEED_LIMIT = "speed_limit"
    SINGULAR_PATH = "singular_path"
    GUARD_ZONE = "guard_zone"
    BLEND_OVERLAP = "blend_overlap"
    STOP_POINT = "stop_point"
    BLEND_LAST = "blend_last"


@dataclass(frozen=True)
class Finding:
    """One thing validation found at one step."""

    step_index: int
    code: FindingCode
    severity: Severity
    message: str
    """One readable line (what is wrong and what to do)."""

    def line(self) -> str:
        return f"step {self.step_index}: {self.message}"


def _start_q(program: Program, q_start_rad: np.ndarray | None) -> np.ndarray | None:
    if q_start_rad is not None:
        return np.asarray(q_start_rad, float)
    moves = program.moves()
    return np.asarray(moves[0][1].q_rad, float) if moves else None


def guard_depths(params: ControllerParams, arm_q: np.ndarray, shoulder_m: float) -> np.ndarray:
    """How deep ``arm_q`` is in the elbow, wrist and shoulder guards' zones (0 outside)
    [rad, rad, m]; a guard that is off has depth 0. Uses the guards' own laws with a unit linear
    spring, so the depth is exactly what the guard acts on."""
    fx, _, _, _ = elbow_guard_force(
        float(arm_q[2]), 1.0, 0.0, 0.0, params.t_elbow_rad, 1.0, linear_profile
    )
    tau5, _ = wrist_guard_torque(
        float(arm_q[4]), params.t_wrist_lo_rad, params.t_wrist_hi_rad, 1.0, linear_profile
    )
    shoulder = max(0.0, params.t_shoulder_m - abs(shoulder_m))
    return np.array(
        [
            abs(fx) if params.elbow_guard else 0.0,
            abs(tau5) if params.wrist_guard else 0.0,
            shoulder if params.shoulder_guard else 0.0,
        ]
    )


def _singular_on(program: Program, qs: np.ndarray) -> str | None:
    arm = program.robot.arm
    for q in qs:
        for name, value in (
            ("elbow (|sin q3|)", abs(math.sin(q[2]))),
            ("wrist (|sin q5|)", abs(math.sin(q[4]))),
            ("shoulder (|S| [m])", abs(shoulder_metric_m(arm, q))),
        ):
            if value < SINGULARITY_MARGIN:
                return f"{name} {value:.4f} < {SINGULARITY_MARGIN}"
    return None


def _check_path(
    program: Program,
    index: int,
    move: MoveStep,
    q_from: np.ndarray,
    params: ControllerParams,
    kin: ArmKinematics,
) -> list[Finding]:
    out: list[Finding] = []
    q_to = np.asarray(move.q_rad, float)
    if move.motion == "joint":
        qs = q_from + np.outer(np.linspace(0.0, 1.0, 101), q_to - q_from)
        where = _singular_on(program, qs)
        if where:
            out.append(
                Finding(
                    index,
                    FindingCode.SINGULAR_PATH,
                    Severity.ERROR,
                    f"the joint move passes through a singularity ({where}); add a move that "
                    "stays clear of it",
                )
            )
        return out
    path = linear_path(
        program.robot,
        q_from,
        np.array(move.tcp_pose.position_arm_m),
        np.array(move.tcp_pose.quat_arm_xyzw),
        kin=kin,
    )
    if not path.reached:
        out.append(
            Finding(
                index,
                FindingCode.SINGULAR_PATH,
                Severity.ERROR,
                f"the linear move cannot be followed at {100 * (path.first_unreached_s or 0):.0f} %"
                " of its line (out of reach or singular); make it a joint move",
            )
        )
        return out
    where = _singular_on(program, path.q_rad)
    if where:
        out.append(
            Finding(
                index,
                FindingCode.SINGULAR_PATH,
                Severity.ERROR,
                f"the linear move passes through a singularity ({where}); make it a joint move "
                "or add a move that stays clear of it",
            )
        )
        return out
    arm = program.robot.arm
    depths = np.array([guard_depths(params, q, shoulder_metric_m(arm, q)) for q in path.q_rad])
    ends = np.maximum(depths[0], depths[-1])
    excess = depths.max(axis=0) - ends
    names = ("elbow", "wrist", "shoulder")
    for k in np.flatnonzero(excess > GUARD_TOLERANCE):
        out.append(
            Finding(
                index,
                FindingCode.GUARD_ZONE,
                Severity.ERROR,
                f"the linear move goes {excess[k]:.3f} deeper into the {names[k]} guard's zone "
                "than its ends (the guard keeps the worker out of it); make it a joint move or "
                "add a move around it",
            )
        )
    return out


def validate_program(
    program: Program,
    *,
    params: ControllerParams | None = None,
    q_start_rad: np.ndarray | None = None,
    check_paths: bool = True,
) -> list[Finding]:
    """Every finding of ``program``, in step order (module docstring for the rules).

    ``params`` gives the guard thresholds (the defaults if None); ``q_start_rad`` is where the
    robot starts (the first move's path is checked from there; without it the first move has no
    path to check)."""
    params = params or ControllerParams()
    arm = program.robot.arm
    kin = ArmKinematics(program.robot)
    out: list[Finding] = []
    moves = program.moves()
    q_prev = _start_q(program, q_start_rad)
    for n, (i, move) in enumerate(moves):
        q = np.asarray(move.q_rad, float)
        bad = [
            j for j in range(6) if not (arm.q_min_rad[j] - 1e-9 <= q[j] <= arm.q_max_rad[j] + 1e-9)
        ]
        for j in bad:
            out.append(
                Finding(
                    i,
                    FindingCode.JOINT_LIMIT,
                    Severity.ERROR,
                    f"joint {j + 1} target {q[j]:.4f} rad is outside its limits "
                    f"[{arm.q_min_rad[j]:.4f}, {arm.q_max_rad[j]:.4f}] rad",
                )
            )
        if move.motion == "joint" and move.speed > MAX_JOINT_SPEED_RAD_S:
            out.append(
                Finding(
                    i,
                    FindingCode.SPEED_LIMIT,
                    Severity.ERROR,
                    f"joint speed {move.speed:g} rad/s is above {MAX_JOINT_SPEED_RAD_S} rad/s",
                )
            )
        if move.motion == "linear" and move.speed > MAX_LINEAR_SPEED_M_S:
            out.append(
                Finding(
                    i,
                    FindingCode.SPEED_LIMIT,
                    Severity.ERROR,
                    f"TCP speed {move.speed:g} m/s is above {MAX_LINEAR_SPEED_M_S} m/s",
                )
            )
        if check_paths and q_prev is not None and not bad and (n > 0 or q_start_rad is not None):
            out += _check_path(program, i, move, q_prev, params, kin)
        q_prev = q
        # Blends.
        if move.blend_m > 0.0:
            nxt = program.steps[i + 1] if i + 1 < len(program.steps) else None
            if nxt is None:
                out.append(
                    Finding(
                        i,
                        FindingCode.BLEND_LAST,
                        Severity.WARNING,
                        f"the last move's blend {move.blend_m:g} m is not used: the robot stops "
                        "at the end",
                    )
                )
            elif not isinstance(nxt, MoveStep):
                out.append(
                    Finding(
                        i,
                        FindingCode.STOP_POINT,
                        Severity.WARNING,
                        f"the {nxt.kind} step after this move makes it a stop point: the blend "
                        f"{move.blend_m:g} m is not used",
                    )
                )
            p = np.array(move.tcp_pose.position_arm_m)
            for m in (n - 1, n + 1):
                if 0 <= m < len(moves):
                    other = moves[m][1]
                    d = float(np.linalg.norm(p - np.array(other.tcp_pose.position_arm_m)))
                    if move.blend_m > 0.5 * d + 1e-9:
                        out.append(
                            Finding(
                                i,
                                FindingCode.BLEND_OVERLAP,
                                Severity.ERROR,
                                f"blend {move.blend_m:g} m overlaps step {moves[m][0]}'s: it "
                                f"must be at most half the {d:.3f} m between their targets",
                            )
                        )
    out.sort(key=lambda f: f.step_index)
    return out


def errors_of(findings: list[Finding]) -> list[Finding]:
    return [f for f in findings if f.severity is Severity.ERROR]


def require_valid(
    program: Program,
    *,
    params: ControllerParams | None = None,
    q_start_rad: np.ndarray | None = None,
    origin: str = "the program",
) -> list[Finding]:
    """The findings of ``program``; InvalidInputError (one line: the first error and how many
    more) if any is an error. Export and run call this."""
    findings = validate_program(program, params=params, q_start_rad=q_start_rad)
    errors = errors_of(findings)
    if errors:
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise InvalidInputError(f"{origin} is not valid: {errors[0].line()}{more}")
    return findings
