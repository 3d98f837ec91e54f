"""Editing a task program: pure functions from one (immutable) program to the next, and the
undo/redo history over them.

Every edit takes a program and returns a new one; the program passed in is never changed, so a
history is a list of programs::

    h = EditHistory.start(program)
    h = h.apply(delete_step(h.present, 2))        # what the page's *Delete* does
    h = h.apply(set_move(h.present, 0, motion="linear", speed=0.1))   # [m/s]
    h = h.apply(set_action(h.present, 3, seconds=2.5))                # a wait [s]
    h = h.undo()                                  # back to the deleted step's program
    h = h.redo()

An edit that is not valid (an index off the list, a speed ≤ 0, an action on a non-move where a
move is needed) raises :class:`~teachapp.errors.InvalidInputError` with what was wrong; the
step fields are validated by the program model itself (a changed step is built again through
its pydantic model, never copied unchecked). The browser page
(:mod:`teachapp.webapp.program_panel`) is a thin layer over these functions.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from pydantic import BaseModel, ValidationError

from teachapp.errors import InvalidInputError
from teachapp.geometry.rotation import quat_xyzw_from_matrix
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription
from teachapp.program.linear import tcp_pose_arm
from teachapp.program.model import (
    DEFAULT_JOINT_ACCEL_RAD_S2,
    DEFAULT_JOINT_SPEED_RAD_S,
    DEFAULT_LINEAR_ACCEL_M_S2,
    DEFAULT_LINEAR_SPEED_M_S,
    BasePose,
    MoveStep,
    Program,
    Step,
    TcpPose,
)

S = TypeVar("S", bound=BaseModel)

DEFAULT_SPEEDS: dict[str, tuple[float, float]] = {
    "joint": (DEFAULT_JOINT_SPEED_RAD_S, DEFAULT_JOINT_ACCEL_RAD_S2),  # [rad/s], [rad/s²]
    "linear": (DEFAULT_LINEAR_SPEED_M_S, DEFAULT_LINEAR_ACCEL_M_S2),  # [m/s], [m/s²]
}
"""(speed, acceleration) a move gets when its motion type changes: the units change with it."""

HISTORY_LIMIT = 200  # programs kept for undo


def _check_index(program: Program, index: int, what: str = "step") -> int:
    n = len(program.steps)
    if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < n:
        raise InvalidInputError(
            f"there is no {what} #{index + 1 if isinstance(index, int) else index}: "
            f"the program has {n} step{'s' if n != 1 else ''}"
        )
    return index


def _revalidated(model: S, changes: dict[str, Any]) -> S:
    """``model`` with ``changes``, validated by its own pydantic model (InvalidInputError with
    pydantic's reasons otherwise)."""
    unknown = sorted(set(changes) - set(type(model).model_fields))
    if unknown:
        raise InvalidInputError(
            f"a {type(model).__name__} has no field {', '.join(unknown)}; "
            f"its fields are {', '.join(type(model).model_fields)}"
        )
    data = {name: getattr(model, name) for name in type(model).model_fields}
    data.update(changes)
    try:
        return type(model).model_validate(data)
    except ValidationError as exc:
        reasons = "; ".join(
            f"{'.'.join(str(p) for p in e['loc']) or type(model).__name__}: {e['msg']}"
            for e in exc.errors()
        )
        raise InvalidInputError(f"invalid {type(model).__name__}: {reasons}") from exc


def _with_steps(program: Program, steps: list[Step]) -> Program:
    return _revalidated(program, {"steps": tuple(steps)})


def replace_step(program: Program, index: int, step: Step) -> Program:
    """The program with step ``index`` replaced by ``step``."""
    steps = list(program.steps)
    steps[_check_index(program, index)] = step
    return _with_steps(program, steps)


def update_step(program: Program, index: int, **changes: Any) -> Program:
    """The program with fields of step ``index`` changed (``name=…``, ``speed=…``): the step is
    validated again by its model."""
    step = program.steps[_check_index(program, index)]
    return replace_step(program, index, _revalidated(step, changes))


def rename_step(program: Program, index: int, label: str) -> Program:
    """Step ``index`` labelled ``label`` (surrounding blanks removed)."""
    return update_step(program, index, label=str(label).strip())


def _move_at(program: Program, index: int) -> MoveStep:
    step = program.steps[_check_index(program, index)]
    if not isinstance(step, MoveStep):
        raise InvalidInputError(
            f"step #{index + 1} is a {step.kind} step, not a move: it has no motion, speed, "
            "acceleration, blend or pose"
        )
    return step


def set_move(
    program: Program,
    index: int,
    *,
    motion: str | None = None,
    speed: float | None = None,
    acceleration: float | None = None,
    blend_m: float | None = None,
) -> Program:
    """Move ``index`` with a new motion type (``"joint"`` | ``"linear"``), speed, acceleration
    or blend radius [m] (None: unchanged).

    A joint move's speed and acceleration are the leading joint's [rad/s, rad/s²], a linear
    move's the TCP's [m/s, m/s²]: a change of motion type without a new speed or acceleration
    puts that type's default (:data:`DEFAULT_SPEEDS`) in, never the old number in new units.
    """
    move = _move_at(program, index)
    changes: dict[str, Any] = {}
    if motion is not None and motion != move.motion:
        if motion not in DEFAULT_SPEEDS:
            raise InvalidInputError(f"motion must be 'joint' or 'linear', not {motion!r}")
        changes["motion"] = motion
        changes["speed"], changes["acceleration"] = DEFAULT_SPEEDS[motion]
    if speed is not None:
        changes["speed"] = float(speed)
    if acceleration is not None:
        changes["acceleration"] = float(acceleration)
    if blend_m is not None:
        changes["blend_m"] = float(blend_m)
    return replace_step(program, index, _revalidated(move, changes))


ACTION_FIELDS: dict[str, tuple[str, ...]] = {
    "gripper": ("action",),
    "wait": ("seconds",),
    "set_output": ("target", "index", "value"),
}
"""The parameters :func:`set_action` changes, by action step kind."""


def set_action(program: Program, step_index: int, /, **changes: Any) -> Program:
    """Action step ``step_index`` with new parameters: a gripper step's ``action`` (``"open"`` |
    ``"close"``), a wait's ``seconds`` [s], an output's ``target`` (``"tool"`` |
    ``"cabinet"``), ``index`` and ``value``. The step is validated again by its model (a tool
    output index above 1, a negative wait are refused with the model's reason); a move, or a
    parameter the step does not have, is refused."""
    step = program.steps[_check_index(program, step_index)]
    if isinstance(step, MoveStep):
        raise InvalidInputError(
            f"step #{step_index + 1} is a move, not an action: its motion, speed, acceleration and "
            "blend are set as a move's"
        )
    allowed = ACTION_FIELDS[step.kind]
    wrong = sorted(set(changes) - set(allowed))
    if wrong:
        raise InvalidInputError(
            f"a {step.kind} step has no parameter {', '.join(wrong)}; "
            f"its parameters are {', '.join(allowed)}"
        )
    return replace_step(program, step_index, _revalidated(step, changes))


def taught_pose(
    desc: RobotDescription, q_rad: Any, base_pose_world: Any
) -> tuple[TcpPose, BasePose]:
    """The TCP pose (Σ_M, from teachapp's model of ``q_rad``: ``source="model"``) and the base
    pose (x [m], y [m], θ [rad] in Σ_W) of a move taught at joints ``q_rad`` [rad]."""
    p_arm_m, R_arm_tcp = tcp_pose_arm(ArmKinematics(desc), desc, np.asarray(q_rad, dtype=float))
    quat = quat_xyzw_from_matrix(np.asarray(R_arm_tcp).tolist())
    tcp = TcpPose(
        position_arm_m=tuple(float(v) for v in p_arm_m),
        quat_arm_xyzw=tuple(float(v) for v in quat),
        source="model",
    )
    x, y, theta = (float(v) for v in np.asarray(base_pose_world, dtype=float).reshape(3))
    return tcp, BasePose(x_m=x, y_m=y, theta_rad=theta)


def reteach_move(
    program: Program,
    index: int,
    *,
    q_rad: Any,
    tcp_pose: TcpPose,
    base_pose_world: BasePose,
) -> Program:
    """Move ``index`` taught again at a new pose (joints [rad], TCP pose in Σ_M, base pose in
    Σ_W); its label, motion type, speed, acceleration and blend stay."""
    move = _move_at(program, index)
    q = tuple(float(v) for v in q_rad)
    changes = {"q_rad": q, "tcp_pose": tcp_pose, "base_pose_world": base_pose_world}
    return replace_step(program, index, _revalidated(move, changes))


def delete_step(program: Program, index: int) -> Program:
    """The program without step ``index``."""
    steps = list(program.steps)
    del steps[_check_index(program, index)]
    return _with_steps(program, steps)


def move_step(program: Program, index: int, offset: int) -> Program:
    """Step ``index`` moved ``offset`` places (−1: up, +1: down), the others in order; moving
    beyond either end is refused."""
    _check_index(program, index)
    target = index + int(offset)
    n = len(program.steps)
    if not 0 <= target < n:
        end = "first" if target < 0 else "last"
        raise InvalidInputError(f"step #{index + 1} is already the {end}: it cannot move further")
    steps = list(program.steps)
    steps.insert(target, steps.pop(index))
    return _with_steps(program, steps)


def insert_step(program: Program, index: int, step: Step) -> Program:
    """``step`` inserted so that it becomes step ``index`` (``index`` = the number of steps:
    at the end)."""
    n = len(program.steps)
    if not isinstance(index, int) or not 0 <= index <= n:
        raise InvalidInputError(f"a step can be inserted at #1 … #{n + 1}, not at #{index + 1}")
    steps = list(program.steps)
    steps.insert(index, step)
    return _with_steps(program, steps)


@dataclass(frozen=True)
class EditHistory:
    """The program being edited and the programs before (``past``, oldest first) and after
    (``future``, next first) it: undo and redo move between them."""

    present: Program
    past: tuple[Program, ...] = ()
    future: tuple[Program, ...] = ()
    limit: int = HISTORY_LIMIT
    last_key: Hashable | None = None
    """The ``coalesce`` key of the edit that made the present (see :meth:`apply`)."""

    @staticmethod
    def start(program: Program) -> EditHistory:
        return EditHistory(program)

    @property
    def can_undo(self) -> bool:
        return bool(self.past)

    @property
    def can_redo(self) -> bool:
        return bool(self.future)

    def apply(self, program: Program, coalesce: Hashable | None = None) -> EditHistory:
        """``program`` becomes the present; the old present can be undone; the redo list is
        dropped. An edit that changes nothing is not an undo step.

        ``coalesce``: a key such as ``("label", 3)``; an edit with the same key as the edit
        just before replaces it instead of adding an undo step (typing a label letter by letter
        is one edit)."""
        if program == self.present:
            return self
        if coalesce is not None and coalesce == self.last_key and self.past:
            return EditHistory(program, self.past, (), self.limit, coalesce)
        past = (*self.past, self.present)[-self.limit :]
        return EditHistory(program, past, (), self.limit, coalesce)

    def undo(self) -> EditHistory:
        """One edit back (InvalidInputError if there is none)."""
        if not self.past:
            raise InvalidInputError("nothing to undo")
        return EditHistory(self.past[-1], self.past[:-1], (self.present, *self.future), self.limit)

    def redo(self) -> EditHistory:
        """The edit undone last, again (InvalidInputError if there is none)."""
        if not self.future:
            raise InvalidInputError("nothing to redo")
        return EditHistory(self.future[0], (*self.past, self.present), self.future[1:], self.limit)


__all__ = [
    "ACTION_FIELDS",
    "DEFAULT_SPEEDS",
    "EditHistory",
    "delete_step",
    "insert_step",
    "move_step",
    "rename_step",
    "replace_step",
    "reteach_move",
    "set_action",
    "set_move",
    "taught_pose",
    "update_step",
]
