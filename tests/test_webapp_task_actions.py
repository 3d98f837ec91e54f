"""The teaching page's task actions, driven without a browser: G (the gripper), Add wait,
Add set output, the part mass; checked on the session's waypoints, ticks and the scene.

One server per module (port 0, loopback) on the simulator, whose cell has a 2 kg part 15 cm
below the start pose's TCP.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from webapp_helpers import FakeClient, tick_after, wait_ticks

from teachapp.recording.records import ActionKind, WaypointAction
from teachapp.safety.access import AccessToken
from teachapp.webapp.serve import TeachServer, start_teach_server

TOKEN = "task-token-1"
HOLDER = 7


@pytest.fixture(scope="module")
def ts(tmp_path_factory: pytest.TempPathFactory) -> Any:
    server = start_teach_server(
        port=0, recordings_dir=tmp_path_factory.mktemp("rec"), token=AccessToken(TOKEN)
    )
    yield server
    server.close()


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
