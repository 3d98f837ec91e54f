"""The teaching page's task actions, driven without a browser: G (the gripper), Add wait,
Add set output, the part mass; checked on the session's waypoints, ticks, recordings and the
scene (the part drawn where the simulator has it).

One server per module (port 0, loopback) on the simulator, whose cell has a 2 kg part 15 cm
below the start pose's TCP.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from webapp_helpers import (
    FakeClient,
    gui_input,
    module_server,
    tick_after,
    wait_ticks,
    wait_until,
)

from teachapp.program.from_recording import program_of_recording
from teachapp.recording.reader import load_recording
from teachapp.recording.records import ActionKind, WaypointAction
from teachapp.webapp.scene import PART_SIZE_M
from teachapp.webapp.serve import TeachServer

TOKEN = "task-token-1"
HOLDER = 7

ts = module_server(TOKEN)


@pytest.fixture()
def holder(ts: TeachServer) -> FakeClient:
    client = FakeClient(HOLDER)
    assert ts.app.take_control(HOLDER, TOKEN, client)
    ts.app.commands.debounce._last.clear()
    return client


def test_g_toggles_the_gripper_as_a_waypoint(ts: TeachServer, holder: FakeClient) -> None:
    """G closes (the tick says so, the waypoint carries gripper_close, the scene label names
    it, and with no part mass the worker is asked to re-tare); G again opens."""
    wait_ticks(ts)
    ts.app.commands.trigger("gripper", HOLDER, holder)
    wp = ts.session.waypoints[-1]
    assert wp.action.kind is ActionKind.GRIPPER_CLOSE
    assert tick_after(ts).gripper_closed
    label = ts.app.scene.waypoint_nodes[wp.index][1]
    assert "close gripper" in label.text
    assert any("zero the FT sensor" in t for t in holder.toast_bodies)
    ts.app.commands.debounce._last.clear()
    ts.app.commands.trigger("gripper", HOLDER, holder)
    assert ts.session.waypoints[-1].action.kind is ActionKind.GRIPPER_OPEN
    assert not tick_after(ts).gripper_closed


def test_wait_and_output_buttons_add_action_waypoints(ts: TeachServer, holder: FakeClient) -> None:
    """Add wait and Add set output: waypoints at the current pose carrying the action."""
    ts.app.on_action(HOLDER, holder, WaypointAction(ActionKind.WAIT, wait_s=1.5))
    wait_wp = ts.session.waypoints[-1]
    assert (wait_wp.action.kind, wait_wp.action.wait_s) == (ActionKind.WAIT, 1.5)
    action = WaypointAction(ActionKind.SET_OUTPUT, output_target="cabinet", output_index=3,
                            output_value=True)  # fmt: skip
    ts.app.on_action(HOLDER, holder, action)
    assert ts.session.waypoints[-1].action == action
    q_now = tick_after(ts).q_rad
    assert np.max(np.abs(ts.session.waypoints[-1].q_rad - q_now)) < 1e-3


def test_a_watcher_cannot_toggle(ts: TeachServer) -> None:
    watcher = FakeClient(99)
    n = len(ts.session.waypoints)
    ts.app.commands.debounce._last.clear()
    ts.app.commands.trigger("gripper", 99, watcher)
    assert len(ts.session.waypoints) == n


def part_drawn_at(ts: TeachServer) -> np.ndarray:
    """The grasp point of the part's box in the scene (its top face's centre) [m]."""
    part = ts.app.scene.part
    assert part is not None and part.visible, "the part is not drawn"
    return np.asarray(part.position, dtype=float) + np.array([0.0, 0.0, PART_SIZE_M / 2])


def pull_tcp_to(ts: TeachServer, target: np.ndarray, within_m: float, what: str) -> None:
    """Drag the hand (position only) to ``target`` until the TCP is ``within_m`` of it."""
    assert ts.app.drag_hand(HOLDER, target, None, "start")

    def near() -> bool:
        tick = ts.session.view.latest
        return tick is not None and np.linalg.norm(tick.tcp_position_world_m - target) < within_m

    try:
        wait_until(near, what, timeout_s=10.0)
    finally:
        for _ in range(3):
            ts.app.drag_hand(HOLDER, target, None, "update")


def sink_over(ts: TeachServer, n_ticks: int) -> float:
    """How far the released arm's TCP goes down over ``n_ticks`` control ticks [m]."""
    z0 = float(tick_after(ts).tcp_position_world_m[2])
    wait_ticks(ts, n_ticks)
    return z0 - float(tick_after(ts).tcp_position_world_m[2])


def test_the_part_is_drawn_where_it_lies_and_follows_the_gripper(
    ts: TeachServer, holder: FakeClient
) -> None:
    """The page draws the simulated part 15 cm below the start pose's TCP (on its stand); the
    worker declares 2 kg, pulls the tool down to it, G grasps it, and the box then moves with the
    tool (10 cm up). Released, the arm holding the part does not sink with the mass declared;
    with 0 kg declared (the page's input, while held) the part's weight drags it down."""
    wait_until(lambda: ts.app.scene.part is not None, "the part to be drawn")
    rest = part_drawn_at(ts)
    assert np.allclose(rest, ts.session.part_position_world_m)
    stand = ts.app.scene.part_stand
    assert stand is not None and stand.dimensions[2] == pytest.approx(rest[2] - PART_SIZE_M)
    gui_input(ts.app.part_mass, 2.0, holder)
    assert holder.toasts[-1] == "Part mass declared" and ts.app.part_mass_kg == 2.0

    pull_tcp_to(ts, rest, 0.03, "the TCP to reach the part")
    ts.app.commands.debounce._last.clear()
    ts.app.commands.trigger("gripper", HOLDER, holder)
    assert ts.session.waypoints[-1].action.kind is ActionKind.GRIPPER_CLOSE
    assert holder.toasts[-1].endswith("close gripper")  # no re-tare asked: the mass is declared
    pull_tcp_to(ts, rest + np.array([0.0, 0.0, 0.10]), 0.02, "the tool to lift the part")
    ts.app.drag_hand(HOLDER, rest, None, "end")
    wait_ticks(ts, 100)  # at rest

    def follows() -> bool:
        tick = ts.session.view.latest
        return tick is not None and bool(
            np.linalg.norm(part_drawn_at(ts) - tick.tcp_position_world_m) < 2e-3
        )

    wait_until(follows, "the drawn part to be at the tool")
    assert part_drawn_at(ts)[2] - rest[2] > 0.07  # lifted with the tool

    assert abs(sink_over(ts, 1000)) < 2e-3  # [m] over 2 s: the declared payload is subtracted
    gui_input(ts.app.part_mass, 0.0, holder)
    assert holder.toasts[-1] == "Part mass declared" and ts.app.part_mass_kg == 0.0
    assert sink_over(ts, 1000) > 0.02  # [m] over 2 s: the weight reads as a push down
    ts.app.commands.debounce._last.clear()
    ts.app.commands.trigger("gripper", HOLDER, holder)  # let go of the part, where it is
    assert not tick_after(ts).gripper_closed


@pytest.mark.parametrize("bad", [float("nan"), -1.0, 51.0])
def test_a_bad_part_mass_is_refused_on_the_page(
    ts: TeachServer, holder: FakeClient, bad: Any
) -> None:
    """NaN, a negative mass, more than 50 kg: a red toast says what is valid, the
    declared mass stays and the input shows it again."""
    gui_input(ts.app.part_mass, 1.5, holder)
    gui_input(ts.app.part_mass, bad, holder)
    assert holder.toasts[-1] == "Part mass refused"
    assert "a number from 0 to 50 kg" in holder.toast_bodies[-1]
    assert ts.app.part_mass_kg == 1.5 and ts.app.part_mass.value == 1.5


def test_a_watcher_cannot_declare_a_part_mass(ts: TeachServer, holder: FakeClient) -> None:
    gui_input(ts.app.part_mass, 1.5, holder)
    watcher = FakeClient(99)
    gui_input(ts.app.part_mass, 3.0, watcher)
    assert watcher.toasts == ["Watching only"]
    assert ts.app.part_mass_kg == 1.5 and ts.app.part_mass.value == 1.5


def test_a_page_recording_keeps_the_declared_part_mass(ts: TeachServer, holder: FakeClient) -> None:
    """1.5 kg declared, then R: the recording's ``teachapp.user`` metadata has
    ``part_mass_kg`` and its program (``export --format program``) carries it. While the
    recording runs the mass cannot change (the file keeps the mass of its start)."""
    gui_input(ts.app.part_mass, 1.5, holder)
    ts.app.task.value = "page-part-mass"
    ts.app.on_record(HOLDER, holder)
    assert holder.toasts[-1] == "Recording"
    ts.app.on_waypoint(HOLDER, holder)
    gui_input(ts.app.part_mass, 3.0, holder)
    assert holder.toasts[-1] == "Part mass refused" and "while recording" in holder.toast_bodies[-1]
    assert ts.app.part_mass.value == 1.5
    ts.app.on_record(HOLDER, holder)
    assert holder.toasts[-1] == "Recording saved"
    path = ts.session.recordings_dir / holder.toast_bodies[-1]
    assert load_recording(path).metadata["teachapp.user"]["part_mass_kg"] == "1.5"
    assert program_of_recording(path).part_mass_kg == 1.5
