"""The editor's edits and its undo/redo history: pure functions on the immutable program."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from program_helpers import DESC, Q_C, pick_program

from teachapp.errors import InvalidInputError
from teachapp.kinematics.mobile_manipulator import ArmKinematics, T_base_arm
from teachapp.program import editing
from teachapp.program.editing import EditHistory
from teachapp.program.model import (
    DEFAULT_LINEAR_ACCEL_M_S2,
    DEFAULT_LINEAR_SPEED_M_S,
    GripperStep,
    MoveStep,
    Program,
)

LABELS = ["above", "", "across", "", "home"]


def labels(program: Program) -> list[str]:
    return [s.label for s in program.steps]


def test_edits_leave_the_program_they_were_given_unchanged() -> None:
    """Delete, move, rename, insert and set_move return new programs; the original still has its
    five steps in order with their labels and joint moves."""
    p = pick_program()
    before = p.model_dump()
    editing.delete_step(p, 0)
    editing.move_step(p, 0, 1)
    editing.rename_step(p, 2, "x")
    editing.insert_step(p, 1, GripperStep(action="open"))
    editing.set_move(p, 0, motion="linear")
    assert p.model_dump() == before


def test_delete_and_reorder() -> None:
    p = pick_program()
    assert labels(editing.delete_step(p, 2)) == ["above", "", "", "home"]
    down = editing.move_step(p, 0, 1)
    assert [s.kind for s in down.steps] == ["gripper", "move", "move", "wait", "move"]
    assert labels(editing.move_step(down, 1, -1)) == LABELS
    with pytest.raises(InvalidInputError, match="already the first"):
        editing.move_step(p, 0, -1)
    with pytest.raises(InvalidInputError, match="already the last"):
        editing.move_step(p, 4, 1)
    with pytest.raises(InvalidInputError, match="no step #6"):
        editing.delete_step(p, 5)


def test_insert_an_action_and_rename() -> None:
    p = editing.insert_step(pick_program(), 5, GripperStep(action="open"))
    assert [s.kind for s in p.steps][-1] == "gripper" and len(p.steps) == 6
    assert editing.rename_step(p, 0, "  over the bin ").steps[0].label == "over the bin"
    with pytest.raises(InvalidInputError, match=r"#1 … #7"):
        editing.insert_step(p, 7, GripperStep(action="open"))


def test_changing_the_motion_type_puts_that_types_defaults_in() -> None:
    """A joint move's 1.05 rad/s would be read as 1.05 m/s by a linear move: a change of motion
    type sets the new type's speed and acceleration, unless given."""
    p = editing.set_move(pick_program(), 4, motion="linear")
    move = p.steps[4]
    assert isinstance(move, MoveStep) and move.motion == "linear"
    assert (move.speed, move.acceleration) == (DEFAULT_LINEAR_SPEED_M_S, DEFAULT_LINEAR_ACCEL_M_S2)
    slow = editing.set_move(pick_program(), 4, motion="linear", speed=0.05)
    assert slow.steps[4].speed == 0.05  # type: ignore[union-attr]
    blended = editing.set_move(p, 0, blend_m=0.02)
    assert blended.steps[0].blend_m == 0.02  # type: ignore[union-attr]


def test_invalid_values_and_non_moves_are_refused_with_the_reason() -> None:
    p = pick_program()
    with pytest.raises(InvalidInputError, match="speed: Input should be greater than 0"):
        editing.set_move(p, 0, speed=0.0)
    with pytest.raises(InvalidInputError, match="blend_m"):
        editing.set_move(p, 0, blend_m=-0.1)
    with pytest.raises(InvalidInputError, match="gripper step, not a move"):
        editing.set_move(p, 1, motion="linear")
    with pytest.raises(InvalidInputError, match="'joint' or 'linear'"):
        editing.set_move(p, 0, motion="circular")
    with pytest.raises(InvalidInputError, match="no field"):
        editing.update_step(p, 1, speed=1.0)


def test_set_action_changes_an_actions_parameters_and_only_those() -> None:
    """A wait's seconds, a gripper's action: the new step is the model's; a move, a parameter
    of another kind of step, and a value the model refuses raise with the reason."""
    p = pick_program()
    assert editing.set_action(p, 3, seconds=0.25).steps[3].seconds == 0.25  # type: ignore
    assert editing.set_action(p, 1, action="open").steps[1] == GripperStep(action="open")
    with pytest.raises(InvalidInputError, match="is a move, not an action"):
        editing.set_action(p, 0, seconds=1.0)
    with pytest.raises(InvalidInputError, match="wait step has no parameter index"):
        editing.set_action(p, 3, index=1)
    with pytest.raises(InvalidInputError, match="action: Input should be 'open' or 'close'"):
        editing.set_action(p, 1, action="squeeze")
    assert p == pick_program()


def test_reteach_moves_the_target_and_keeps_the_settings() -> None:
    """Re-teaching move 0 at Q_C: its joints and base are the new pose, its TCP pose is the
    model's forward kinematics of Q_C in Σ_M (checked with pinocchio through ArmKinematics and
    the mount), label, motion and speed stay."""
    p = editing.set_move(pick_program(), 0, motion="linear", speed=0.1)
    tcp, base = editing.taught_pose(DESC, Q_C, (1.0, 2.0, 0.5))
    new = editing.reteach_move(p, 0, q_rad=Q_C, tcp_pose=tcp, base_pose_world=base)
    move = new.steps[0]
    assert isinstance(move, MoveStep)
    assert np.allclose(move.q_rad, Q_C) and move.base_tuple() == (1.0, 2.0, 0.5)
    assert (move.label, move.motion, move.speed) == ("above", "linear", 0.1)
    state = ArmKinematics(DESC).update(Q_C)
    T = T_base_arm(DESC.mount)
    p_arm = np.array(T.rotation).T @ (state.p_ee_base_m - np.array(T.translation))
    assert np.allclose(move.tcp_pose.position_arm_m, p_arm, atol=1e-9)
    with pytest.raises(InvalidInputError, match="not a move"):
        editing.reteach_move(p, 3, q_rad=Q_C, tcp_pose=tcp, base_pose_world=base)


def test_undo_and_redo_walk_the_history() -> None:
    p0 = pick_program()
    h = EditHistory.start(p0)
    assert not h.can_undo and not h.can_redo
    p1 = editing.delete_step(p0, 1)
    p2 = editing.move_step(p1, 0, 1)
    h = h.apply(p1).apply(p2)
    assert h.undo().present == p1 and h.undo().undo().present == p0
    assert h.undo().undo().redo().redo().present == p2
    with pytest.raises(InvalidInputError, match="nothing to undo"):
        h.undo().undo().undo()
    with pytest.raises(InvalidInputError, match="nothing to redo"):
        h.redo()
    branched = h.undo().apply(editing.rename_step(p1, 0, "b"))
    assert not branched.can_redo  # a new edit after undo drops the redo list
    assert h.apply(p2) is h  # an edit that changes nothing is not an undo step


def test_typing_a_label_is_one_undo_step() -> None:
    p0 = pick_program()
    h = EditHistory.start(p0)
    for text in ("o", "ov", "ove", "over"):
        h = h.apply(editing.rename_step(h.present, 0, text), coalesce=("label", 0))
    assert h.present.steps[0].label == "over" and h.undo().present == p0
    h = h.apply(editing.rename_step(h.present, 2, "x"), coalesce=("label", 2))
    assert h.undo().present.steps[0].label == "over"


@settings(max_examples=30)
@given(st.lists(st.sampled_from(["delete", "up", "down", "undo", "redo"]), max_size=12))
def test_undo_everything_gives_the_first_program_back(ops: list[str]) -> None:
    """Whatever sequence of edits, undos and redos: undoing all that is left to undo gives the
    program the history started with, and every present is a valid program."""
    p0 = pick_program()
    h = EditHistory.start(p0)
    for op in ops:
        try:
            if op == "undo":
                h = h.undo()
            elif op == "redo":
                h = h.redo()
            elif op == "delete":
                h = h.apply(editing.delete_step(h.present, 0))
            else:
                h = h.apply(editing.move_step(h.present, 0, -1 if op == "up" else 1))
        except InvalidInputError:
            pass
        Program.model_validate(h.present.model_dump())
    while h.can_undo:
        h = h.undo()
    assert h.present == p0
