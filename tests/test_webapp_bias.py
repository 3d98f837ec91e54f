"""Force-torque tare of ``teachapp serve``: the page's "Zero FT sensor" button and the tare at
start, on a real viser server (port 0) with a simulated CHIMERA whose sensor has a constant bias.

Nobody touches the tool (the hand is released), so every reading is the bias alone: before the
tare the controller sees a force of norm |b_f| − dead band (a rotation keeps norms); after it,
nothing. The button is driven through the callbacks viser registered for it.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import pytest
from webapp_helpers import FakeClient, wait_ticks

from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.reader import load_recording
from teachapp.robot.sim import SimConfig, SimulatedChimera
from teachapp.safety.access import AccessToken
from teachapp.safety.config import SafetyConfig
from teachapp.webapp.serve import TeachServer, start_teach_server

BIAS_SENSOR = (3.0, -2.5, 4.0, 0.35, -0.3, 0.4)  # [N, N·m] well beyond the dead band
TOKEN = "bias-token-456"
HOLDER = 11
WATCHER = 22


def biased_server(tmp_path: Any, *, zero_bias: bool) -> TeachServer:
    desc = RobotDescription()
    backend = functools.partial(SimulatedChimera, config=SimConfig(sensor_bias_sensor=BIAS_SENSOR))
    return start_teach_server(
        desc=desc,
        port=0,
        recordings_dir=tmp_path,
        token=AccessToken(TOKEN),
        backend_factory=backend,
        zero_bias=zero_bias,
    )


@pytest.fixture()
def ts(tmp_path: Any) -> Any:
    server = biased_server(tmp_path, zero_bias=False)
    yield server
    server.close()


def seen_force_n(ts: TeachServer) -> float:
    """|f| of the wrench the controller used in the latest tick [N]."""
    tick = ts.session.last_tick()
    assert tick is not None
    return float(np.linalg.norm(tick.wrench_ext_base[:3]))


def click_zero(ts: TeachServer, client: FakeClient) -> None:
    """A click on "Zero FT sensor" as viser delivers it: every registered callback, one event."""
    event = type("E", (), {"client_id": client.client_id, "client": client})()
    callbacks = ts.app.zero_ft_button._impl.update_cb
    assert callbacks, "the button has no click handler"
    for cb in callbacks:
        cb(event)


def test_zero_button_removes_bias_and_is_recorded(ts: TeachServer) -> None:
    """With a biased sensor and no hand, the controller first sees |f| = |b_f| − dead band;
    the holder's click makes the bias the supervisor's bias (equal to the simulator's), the
    controller then sees ≈ 0, the toast states the removed force in N, and the recording made
    meanwhile keeps one 'bias' event."""
    wait_ticks(ts)
    dead_band_n = SafetyConfig().dead_band_force_n
    expected_n = float(np.linalg.norm(BIAS_SENSOR[:3])) - dead_band_n
    assert seen_force_n(ts) == pytest.approx(expected_n, abs=1e-6)

    holder = FakeClient(HOLDER)
    assert ts.app.take_control(HOLDER, TOKEN, holder)
    ts.app.commands.trigger("record", HOLDER, holder)
    assert ts.session.recording_path is not None
    wait_ticks(ts)
    click_zero(ts, holder)
    np.testing.assert_allclose(ts.session.bias_sensor, BIAS_SENSOR, atol=1e-9)
    wait_ticks(ts)
    assert seen_force_n(ts) < 1e-6
    tick = ts.session.last_tick()
    assert tick is not None
    assert float(np.linalg.norm(tick.wrench_ext_base[3:])) < 1e-6
    title, body = holder.toasts[-1], holder.toast_bodies[-1]
    assert title == "FT sensor zeroed"
    assert f"{BIAS_SENSOR[0]:+.2f}" in body and "N·m" in body

    ts.app.commands.debounce._last.clear()  # a new press of R, not a key repeat
    ts.app.commands.trigger("record", HOLDER, holder)
    files = sorted(ts.session.recordings_dir.glob("*.mcap"))
    assert len(files) == 1
    bias_events = [e for e in load_recording(files[0]).events if e.kind == "bias"]
    assert len(bias_events) == 1
    assert f"{BIAS_SENSOR[2]:.3f}" in bias_events[0].text


def test_watcher_cannot_zero(ts: TeachServer) -> None:
    """A client that does not hold control clicks "Zero FT sensor": no bias is stored (the
    controller still sees the biased force), no 'bias' event, a 'Watching only' toast."""
    wait_ticks(ts)
    watcher = FakeClient(WATCHER)
    click_zero(ts, watcher)
    wait_ticks(ts)
    np.testing.assert_array_equal(ts.session.bias_sensor, np.zeros(6))
    assert seen_force_n(ts) > 1.0
    assert not any(e.kind == "bias" for e in ts.session.recent_events)
    assert watcher.toasts and watcher.toasts[-1] == "Watching only"


def test_zero_refused_while_hand_holds(ts: TeachServer) -> None:
    """Zeroing while the hand pulls would tare the operator's force away: refused with a toast,
    the bias stays zero."""
    holder = FakeClient(HOLDER)
    assert ts.app.take_control(HOLDER, TOKEN, holder)
    tcp = np.asarray(ts.session.last_tick().tcp_position_world_m)
    assert ts.app.drag_hand(HOLDER, tcp + np.array([0.05, 0.0, 0.0]), None, "start")
    click_zero(ts, holder)
    np.testing.assert_array_equal(ts.session.bias_sensor, np.zeros(6))
    assert holder.toasts[-1] == "Zeroing refused"


def test_tare_at_start(tmp_path: Any) -> None:
    """``zero_bias=True`` (``teachapp serve --zero-bias``, the default) tares the sensor before
    anyone holds the hand: the start event is 'bias', the removed bias is the simulator's, and
    the controller sees no force afterwards."""
    ts = biased_server(tmp_path, zero_bias=True)
    try:
        assert ts.bias_event is not None and ts.bias_event.kind == "bias"
        np.testing.assert_allclose(ts.session.bias_sensor, BIAS_SENSOR, atol=1e-9)
        wait_ticks(ts)
        assert seen_force_n(ts) < 1e-6
        assert any(e.kind == "bias" for e in ts.session.recent_events)
    finally:
        ts.close()
