"""The page's program editor at viser level: its buttons and fields driven as viser delivers a
browser's input (the handle's value, then every callback with the client), on a real
``viser.ViserServer`` without a browser or a control process; effects checked on the program,
the file on disk, the ghost robot and the toasts."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import viser
from program_helpers import DESC, Q_C, pick_program
from webapp_helpers import FakeClient

from teachapp.control.params import ControllerParams
from teachapp.program.model import (
    GripperStep,
    MoveStep,
    Program,
    SetOutputStep,
    WaitStep,
    load_program,
    save_program,
)
from teachapp.recording.records import TickRecord
from teachapp.webapp.app import notify
from teachapp.webapp.ghost import GhostRobot
from teachapp.webapp.program_panel import ProgramPanel
from teachapp.webapp.robot_model import view_urdf

HOLDER = 7
WATCHER = 8


@pytest.fixture(scope="module")
def server() -> Iterator[viser.ViserServer]:
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield s
    s.stop()


@pytest.fixture(scope="module")
def urdf() -> Any:
    return view_urdf(DESC)


class Robot:
    """What the panel asks of the page: who may act, where the robot is."""

    def __init__(self) -> None:
        self.tick: TickRecord | None = None

    def may_act(self, client_id: int | None, client: Any) -> bool:
        if client_id == HOLDER:
            return True
        notify(client, "Watching only", "Take control first.", "yellow")
        return False


@pytest.fixture()
def page(server: viser.ViserServer, urdf: Any, tmp_path: Path) -> Iterator[tuple[Any, ...]]:
    """(panel, robot, holder, file): ``pick.program.json`` in a fresh directory, opened."""
    path = save_program(pick_program(), tmp_path / "pick.program.json")
    robot = Robot()
    with server.gui.add_folder("Program") as folder:
        panel = ProgramPanel(
            server.gui,
            directory=tmp_path,
            desc=DESC,
            may_act=robot.may_act,
            notify=notify,
            current_tick=lambda: robot.tick,
            params=ControllerParams,
            ghost=GhostRobot(server, DESC, urdf),
        )
    holder = FakeClient(HOLDER)
    assert panel.source.value == "pick"
    click(panel.file_buttons, "Open", holder)
    assert panel.program == pick_program() and holder.toasts[-1] == "Program opened"
    yield panel, robot, holder, path
    folder.remove()


def user_input(handle: Any, value: Any, client: FakeClient) -> None:
    """A browser's input: the new value, then every callback with the client (a button group's
    value is the button pressed)."""
    handle._impl.value = value
    event = type("E", (), {"client_id": client.client_id, "client": client, "target": handle})()
    for cb in handle._impl.update_cb:
        cb(event)


def click(handle: Any, choice: str | bool, client: FakeClient) -> None:
    assert handle._impl.update_cb, "the button has no click handler"
    user_input(handle, choice, client)


def kinds(panel: ProgramPanel) -> list[str]:
    assert panel.program is not None
    return [s.kind for s in panel.program.steps]


def test_delete_reorder_undo_redo_from_the_buttons(page: tuple[Any, ...]) -> None:
    panel, _, holder, _ = page
    user_input(panel.step, "2 · gripper", holder)  # select the gripper step
    assert panel.selected == 1 and panel.label.value == ""
    click(panel.order_buttons, "Down", holder)
    assert kinds(panel) == ["move", "move", "gripper", "wait", "move"]
    assert panel.selected == 2 and panel.step.value == "3 · gripper"  # the selection follows
    click(panel.order_buttons, "Delete", holder)
    assert kinds(panel) == ["move", "move", "wait", "move"]
    assert "gripper" not in panel.steps_view.content
    click(panel.history_buttons, "Undo", holder)
    assert kinds(panel) == ["move", "move", "gripper", "wait", "move"]
    click(panel.history_buttons, "Undo", holder)
    assert panel.program == pick_program()
    click(panel.history_buttons, "Redo", holder)
    assert kinds(panel) == ["move", "move", "gripper", "wait", "move"]


def test_fields_edit_the_selected_move(page: tuple[Any, ...]) -> None:
    panel, _, holder, _ = page
    user_input(panel.step, "5 · move home", holder)
    user_input(panel.label, "home!", holder)
    user_input(panel.motion, "linear", holder)
    assert panel.speed.label == "Speed [m/s]" and panel.speed.value == 0.25
    user_input(panel.speed, 0.1, holder)
    user_input(panel.blend, 0.01, holder)
    move = panel.program.steps[4]  # type: ignore[union-attr]
    assert isinstance(move, MoveStep)
    assert (move.label, move.motion, move.speed, move.blend_m) == ("home!", "linear", 0.1, 0.01)
    assert "linear 0.1 m/s" in panel.steps_view.content
    assert "not used: the robot stops at the end" in panel.steps_view.content  # blend on last
    user_input(panel.speed, -1.0, holder)  # refused: the move keeps 0.1 m/s, the field too
    assert holder.toasts[-1] == "Edit refused" and "greater than 0" in holder.toast_bodies[-1]
    assert panel.program.steps[4].speed == 0.1 and panel.speed.value == 0.1  # type: ignore


def test_a_linear_move_towards_the_elbow_singularity_is_refused(page: tuple[Any, ...]) -> None:
    """Move 3's TCP line from move 1 stretches the arm towards q3 = 0 (deeper into the elbow
    guard's zone than either end): making it linear is refused with the reason, the program and
    the Motion field stay joint."""
    panel, _, holder, _ = page
    user_input(panel.step, "3 · move across", holder)
    user_input(panel.motion, "linear", holder)
    assert holder.toasts[-1] == "Edit refused"
    assert "step 3 cannot be linear" in holder.toast_bodies[-1]
    assert "elbow guard's zone" in holder.toast_bodies[-1]
    assert panel.program == pick_program() and panel.motion.value == "joint"
    assert not panel.history.can_undo  # type: ignore[union-attr]


def test_an_action_after_a_blended_move_makes_it_a_stop_point(page: tuple[Any, ...]) -> None:
    panel, _, holder, _ = page
    user_input(panel.step, "1 · move above", holder)
    user_input(panel.blend, 0.05, holder)
    html = panel.steps_view.content
    assert "blend 0.05 m → stop point" in html
    assert "makes it a stop point" in html  # the validation's finding, at the step
    assert [f.code for f in panel.findings_at(0)] == ["stop_point"]


def test_insert_an_action_and_reteach(page: tuple[Any, ...]) -> None:
    panel, robot, holder, _ = page
    user_input(panel.step, "3 · move across", holder)
    user_input(panel.action, "gripper open", holder)
    click(panel.insert_button, True, holder)
    assert kinds(panel) == ["move", "gripper", "move", "gripper", "wait", "move"]
    assert panel.selected == 3
    user_input(panel.step, "1 · move above", holder)
    click(panel.reteach_button, True, holder)
    assert holder.toasts[-1] == "No pose"
    robot.tick = TickRecord(t_ns=0, q_rad=Q_C.copy(), base_pose_world=np.array([0.5, 0.0, 0.1]))
    click(panel.reteach_button, True, holder)
    move = panel.program.steps[0]  # type: ignore[union-attr]
    assert isinstance(move, MoveStep) and np.allclose(move.q_rad, Q_C)
    assert move.label == "above" and move.base_tuple() == (0.5, 0.0, 0.1)
    assert panel.ghost is not None and panel.ghost.visible  # at the selected move
    assert np.allclose(panel.ghost.q_rad, Q_C)  # type: ignore[arg-type]
    user_input(panel.step, "2 · gripper", holder)
    assert not panel.ghost.visible


def test_save_writes_the_file_and_open_reads_it_back(page: tuple[Any, ...]) -> None:
    panel, _, holder, path = page
    click(panel.order_buttons, "Delete", holder)
    click(panel.file_buttons, "Save", holder)
    assert holder.toasts[-1] == "Program saved"
    saved = load_program(path)
    assert saved == panel.program and len(saved.steps) == 4
    click(panel.order_buttons, "Delete", holder)  # an unsaved edit, then open again
    click(panel.file_buttons, "Open", holder)
    assert panel.program == saved


def test_a_file_changed_on_disk_is_not_overwritten(page: tuple[Any, ...]) -> None:
    panel, _, holder, path = page
    other = pick_program().model_copy(update={"name": "other"})
    save_program(other, path, force=True)
    click(panel.order_buttons, "Delete", holder)
    click(panel.file_buttons, "Save", holder)
    assert holder.toasts[-1] == "Not saved" and "changed on disk" in holder.toast_bodies[-1]
    assert load_program(path) == other


def test_a_watcher_cannot_edit(page: tuple[Any, ...]) -> None:
    panel, _, _, _ = page
    watcher = FakeClient(WATCHER)
    click(panel.order_buttons, "Delete", watcher)
    user_input(panel.label, "mine", watcher)
    assert panel.program == pick_program() and watcher.toasts == ["Watching only"] * 2
    assert panel.label.value == "above"  # the field shows the program again


def test_open_makes_a_program_from_a_recording_without_one(
    server: viser.ViserServer, tmp_path: Path
) -> None:
    """A recording with two waypoints and no program file: Open makes two joint moves; Save
    writes NAME.program.json beside NAME.mcap."""
    from teachapp.recording.synthetic import synthetic_tick, synthetic_waypoint
    from teachapp.recording.writer import DemoRecorder

    with DemoRecorder.create(tmp_path / "demo.mcap", description=DESC, params=None) as recorder:
        for i in range(20):
            recorder.log_tick(synthetic_tick(i))
        recorder.log_waypoint(synthetic_waypoint(0, 10_000_000))
        recorder.log_waypoint(synthetic_waypoint(1, 30_000_000))
    rec = recorder.path
    with server.gui.add_folder("P2") as folder:
        panel = ProgramPanel(
            server.gui,
            directory=tmp_path,
            desc=DESC,
            may_act=lambda cid, c: True,
            notify=notify,
            current_tick=lambda: None,
            params=ControllerParams,
        )
        holder = FakeClient(HOLDER)
        assert panel.sources() == ("demo",)
        click(panel.file_buttons, "Open", holder)
        assert "made from demo.mcap" in holder.toast_bodies[-1]
        assert panel.program is not None and panel.program.moves()
        click(panel.file_buttons, "Save", holder)
        assert load_program(rec.with_name("demo.program.json")) == panel.program
    folder.remove()


def test_action_parameters_edit_the_selected_action_with_undo_and_redo(
    page: tuple[Any, ...],
) -> None:
    """The selected action's parameters: a wait's seconds, a gripper's action, an output's
    target, number and value; each field shown for its kind only; every edit is an undo step
    (Undo walks back to the opened program, Redo forward again)."""
    panel, _, holder, _ = page
    user_input(panel.step, "1 · move above", holder)
    assert not any(h.visible for f in panel.action_fields.values() for h in f.values())
    user_input(panel.step, "4 · wait", holder)
    assert panel.wait_seconds.visible and not panel.gripper_action.visible
    assert panel.wait_seconds.value == 1.0
    user_input(panel.wait_seconds, 2.5, holder)
    assert panel.program.steps[3] == WaitStep(seconds=2.5)  # type: ignore[union-attr]
    assert "wait 2.5 s" in panel.steps_view.content
    user_input(panel.step, "2 · gripper", holder)
    assert panel.gripper_action.visible and panel.gripper_action.value == "close"
    user_input(panel.gripper_action, "open", holder)
    assert panel.program.steps[1] == GripperStep(action="open")  # type: ignore[union-attr]
    user_input(panel.action, "tool output 0 on", holder)
    click(panel.insert_button, True, holder)  # a set-output step 3, selected
    assert panel.selected == 2 and panel.output_target.visible and panel.output_value.value
    user_input(panel.output_target, "cabinet", holder)
    user_input(panel.output_index, 5, holder)
    user_input(panel.output_value, False, holder)
    out = SetOutputStep(target="cabinet", index=5, value=False)
    assert panel.program.steps[2] == out  # type: ignore[union-attr]
    assert "set cabinet output 5 off" in panel.steps_view.content
    after = panel.program
    for _ in range(6):  # value, index, target, insert, gripper, wait
        click(panel.history_buttons, "Undo", holder)
    assert panel.program == pick_program()
    click(panel.history_buttons, "Undo", holder)
    assert holder.toasts[-1] == "Nothing to do"
    for _ in range(6):
        click(panel.history_buttons, "Redo", holder)
    assert panel.program == after
    assert Program.model_validate(after.model_dump()) == after  # a valid document


@pytest.mark.parametrize(
    ("select", "field", "value", "reason"),
    [
        ("4 · wait", "wait_seconds", -1.0, "greater than or equal to 0"),
        ("4 · wait", "wait_seconds", float("nan"), "finite number"),
        ("4 · wait", "wait_seconds", 7200.0, "less than or equal to 3600"),
        ("6 · set_output", "output_index", 2, "a tool output index is 0 or 1"),
        ("6 · set_output", "output_index", 1.5, "valid integer"),
    ],
)
def test_a_bad_action_parameter_is_refused_and_changes_nothing(
    page: tuple[Any, ...], select: str, field: str, value: Any, reason: str
) -> None:
    """A value the program model refuses: the editor's toast gives the model's reason, the
    program, the undo history and the field stay as they were."""
    panel, _, holder, _ = page
    user_input(panel.step, "5 · move home", holder)
    user_input(panel.action, "tool output 0 on", holder)
    click(panel.insert_button, True, holder)  # step 6: tool output 0 on
    before, history = panel.program, panel.history
    user_input(panel.step, select, holder)
    handle = getattr(panel, field)
    shown = handle.value
    user_input(handle, value, holder)
    assert holder.toasts[-1] == "Edit refused" and reason in holder.toast_bodies[-1]
    assert panel.program == before and panel.history is history
    assert handle.value == shown
