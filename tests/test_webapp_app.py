"""The teaching page's callbacks, driven without a browser on a real viser server.

One server per module (port 0, loopback), the simulated robot under the controller at 500 Hz,
a known control token. The handlers are called as viser would call them (client id + client);
effects are checked on the simulated robot, the control loop and the recording files.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from webapp_helpers import FakeClient, tick_after, wait_ticks

from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription, T_world_base
from teachapp.recording.reader import load_recording
from teachapp.safety.access import AccessToken
from teachapp.webapp.scene import waypoint_pose_world
from teachapp.webapp.serve import TeachServer, start_teach_server

DX = np.array([0.1, 0.0, 0.0])  # [m] a hand offset
TOKEN = "test-token-123"
HOLDER = 101
WATCHER = 202


@pytest.fixture(scope="module")
def ts(tmp_path_factory: pytest.TempPathFactory) -> Any:
    rec_dir = tmp_path_factory.mktemp("recordings")
    server = start_teach_server(port=0, recordings_dir=rec_dir, token=AccessToken(TOKEN))
    yield server
    server.close()


@pytest.fixture()
def holder(ts: TeachServer) -> FakeClient:
    client = FakeClient(HOLDER)
    assert ts.app.take_control(HOLDER, TOKEN, client)
    ts.session.reset_protective_stop()  # also resumes after an operator stop
    ts.app.drag_hand(HOLDER, np.zeros(3), (1.0, 0.0, 0.0, 0.0), "end")
    ts.app.commands.debounce._last.clear()
    return client


def press(ts: TeachServer, key: str, client: FakeClient) -> None:
    """A key press as viser delivers it, spaced beyond the debounce window."""
    ts.app.commands.debounce._last.pop(key, None)
    ts.app.commands.trigger(key, client.client_id, client)


def a_recording(ts: TeachServer, holder: FakeClient) -> list[Path]:
    """The recordings listed on the page, after making one if there is none."""
    if not ts.app.recordings.recordings():
        press(ts, "record", holder)
        wait_ticks(ts, 50)
        press(ts, "record", holder)
    files = ts.app.recordings.recordings()
    assert files
    return files


def test_token_gate_wrong_token_keeps_watching(ts: TeachServer) -> None:
    """A wrong token does not give control; the right one does, and takes it over."""
    watcher = FakeClient(WATCHER)
    assert not ts.app.take_control(WATCHER, "wrong", watcher)
    assert not ts.app.gate.holds(WATCHER)
    assert ts.app.take_control(WATCHER, TOKEN, watcher)
    assert ts.app.gate.holds(WATCHER)
    assert ts.app.take_control(HOLDER, TOKEN, FakeClient(HOLDER))
    assert not ts.app.gate.holds(WATCHER)


def test_watcher_cannot_mark_record_or_move(ts: TeachServer, holder: FakeClient) -> None:
    """A client without control changes nothing: no waypoint, no recording, no hand."""
    watcher = FakeClient(WATCHER)
    n_before = len(ts.session.waypoints)
    press(ts, "waypoint", watcher)
    press(ts, "record", watcher)
    assert not ts.app.drag_hand(WATCHER, np.zeros(3), None, "start")
    assert len(ts.session.waypoints) == n_before
    assert ts.session.recording_path is None
    assert not ts.session.hand.holding
    assert "Watching only" in watcher.toasts


def test_waypoint_is_the_current_tcp_pose(ts: TeachServer, holder: FakeClient) -> None:
    """W stores the pose the robot is at: forward kinematics of the stored q, placed by the
    stored base pose, is the TCP position the loop reports (independent FK), and the scene
    frame sits there."""
    wait_ticks(ts)
    press(ts, "waypoint", holder)
    wp = ts.session.waypoints[-1]
    desc = RobotDescription()
    p_base = ArmKinematics(desc).update(np.asarray(wp.q_rad)).p_ee_base_m
    p_world = (T_world_base(wp.base_pose_world) @ np.append(p_base, 1.0))[:3]
    position, _ = waypoint_pose_world(desc, wp)
    np.testing.assert_allclose(position, p_world, atol=1e-9)
    frame = ts.app.scene.waypoint_nodes[wp.index][0]
    np.testing.assert_allclose(frame.position, p_world, atol=1e-6)
    assert f"Waypoint #{wp.index + 1}" in holder.toasts


def test_held_key_marks_once(ts: TeachServer, holder: FakeClient) -> None:
    """Key repeats of a held W (triggers 30 ms apart) store one waypoint; a new press after
    the debounce window stores another."""
    n0 = len(ts.session.waypoints)
    ts.app.commands.debounce._last.pop("waypoint", None)
    for _ in range(6):
        ts.app.commands.trigger("waypoint", HOLDER, holder)
        time.sleep(0.03)
    assert len(ts.session.waypoints) == n0 + 1
    time.sleep(ts.app.commands.debounce.window_s + 0.05)
    ts.app.commands.trigger("waypoint", HOLDER, holder)
    assert len(ts.session.waypoints) == n0 + 2


def test_undo_removes_last_waypoint_as_event(ts: TeachServer, holder: FakeClient) -> None:
    """U withdraws the last waypoint from the list and the scene; the loop emits an event."""
    press(ts, "waypoint", holder)
    last = ts.session.waypoints[-1].index
    n = len(ts.session.waypoints)
    press(ts, "undo", holder)
    assert len(ts.session.waypoints) == n - 1
    assert last not in ts.app.scene.waypoint_nodes
    kinds = [e.kind for e in ts.session.recent_events]
    assert "waypoint_removed" in kinds


def test_record_three_waypoints_named_after_task(ts: TeachServer, holder: FakeClient) -> None:
    """R, W, W, W, R writes NAME.mcap (NAME typed in the page) with exactly three waypoints."""
    ts.app.task.value = "pick bin"
    press(ts, "record", holder)
    assert ts.session.recording_path is not None
    for _ in range(3):
        wait_ticks(ts, 20)
        press(ts, "waypoint", holder)
    press(ts, "record", holder)
    ts.app.task.value = ""
    files = sorted(ts.session.recordings_dir.glob("pick*.mcap"))
    assert len(files) == 1, files
    rec = load_recording(files[0])
    assert len(rec.waypoints) == 3
    assert len(rec.ticks) > 50
    assert any(files[0].stem in row.label for row in ts.app.recordings._rows)


def test_record_default_name_is_timestamped(ts: TeachServer, holder: FakeClient) -> None:
    """Without a task name the recording is called demo-YYYYmmdd-HHMMSS."""
    ts.app.task.value = ""
    press(ts, "record", holder)
    path = ts.session.recording_path
    assert path is not None
    press(ts, "record", holder)
    assert path.name.startswith("demo-") and len(path.stem) == len("demo-20260101-120000")
    assert path.exists()


def test_drag_moves_robot_and_release_stops_it(ts: TeachServer, holder: FakeClient) -> None:
    """Dragging the hand 10 cm away pulls the TCP toward it (operator force along the offset);
    letting go zeroes the force at once and the joint motion within the limiter's braking ramp
    (the TCP may be at its 0.25 m/s limit when let go: at the joint decelerations of
    SafetyConfig that stops well within 0.1 s)."""
    wait_ticks(ts)
    tick = ts.session.view.latest
    assert tick is not None
    p0 = np.array(tick.tcp_position_world_m)
    offset = np.array([0.0, 0.1, 0.0])
    wxyz = (tick.tcp_quat_world_xyzw[3], *tick.tcp_quat_world_xyzw[:3])
    assert ts.app.drag_hand(HOLDER, p0 + offset, wxyz, "start")
    wait_ticks(ts, 150)
    tick = ts.session.view.latest
    assert tick is not None
    moved = np.array(tick.tcp_position_world_m) - p0
    assert float(moved @ offset) > 0.0
    assert np.linalg.norm(moved - offset) < np.linalg.norm(offset)
    assert ts.app.drag_hand(HOLDER, p0 + offset, wxyz, "end")
    tick = tick_after(ts)
    assert np.allclose(tick.wrench_ext_base, 0.0)
    tick = tick_after(ts, 50)
    assert np.allclose(tick.qd_rad_s, 0.0, atol=1e-9)


def test_rotating_the_gizmo_twists_the_tool(ts: TeachServer, holder: FakeClient) -> None:
    """Turning the gizmo 0.3 rad about the vertical, without moving it, is an operator torque
    about +z (toward the turned orientation) and no force."""
    wait_ticks(ts)
    tick = ts.session.view.latest
    assert tick is not None
    p0 = np.array(tick.tcp_position_world_m)
    x, y, z, w = (float(v) for v in tick.tcp_quat_world_xyzw)
    half = 0.15  # [rad] half of the 0.3 rad turn
    cz, sz = np.cos(half), np.sin(half)  # q_z(0.3) ⊗ q_tcp, in (w, x, y, z)
    turned = (cz * w - sz * z, cz * x - sz * y, cz * y + sz * x, cz * z + sz * w)
    assert ts.app.drag_hand(HOLDER, p0, turned, "start")
    tick = tick_after(ts, 5)
    tau_base = np.asarray(tick.wrench_ext_base[3:])
    f_base = np.asarray(tick.wrench_ext_base[:3])
    assert ts.app.drag_hand(HOLDER, p0, turned, "end")
    assert tau_base[2] > 0.5  # [N·m] about +z, toward the turned orientation
    assert float(np.linalg.norm(tau_base[:2])) < 0.01 * tau_base[2]
    assert float(np.linalg.norm(f_base)) < 0.1  # [N] the hand did not move


def test_stop_releases_and_halts_grab_resumes(ts: TeachServer, holder: FakeClient) -> None:
    """Space releases the hand and halts; the robot holds still even with a new target
    until the hand is grabbed again."""
    tick = ts.session.view.latest
    assert tick is not None
    p0 = np.array(tick.tcp_position_world_m)
    ts.app.drag_hand(HOLDER, p0 + DX, None, "start")
    press(ts, "stop", FakeClient(WATCHER))  # STOP works from every browser
    wait_ticks(ts, 5)
    assert not ts.session.hand.holding
    assert ts.session.halted
    ts.session.set_hand_target(p0 + DX, None)  # a target without a grab …
    wait_ticks(ts, 20)
    tick = tick_after(ts)
    assert tick is not None and np.allclose(tick.qd_rad_s, 0.0)  # … moves nothing
    ts.app.drag_hand(HOLDER, p0 + DX, None, "start")
    wait_ticks(ts, 20)
    assert not ts.session.halted
    ts.app.drag_hand(HOLDER, p0, (1.0, 0.0, 0.0, 0.0), "end")


def test_holder_disconnect_releases_hand_and_halts(ts: TeachServer, holder: FakeClient) -> None:
    """When the browser holding control goes away, the hand is released, the robot halted
    (zero joint speed on the next ticks) and nobody holds control."""
    tick = ts.session.view.latest
    assert tick is not None
    ts.app.drag_hand(HOLDER, np.array(tick.tcp_position_world_m) + DX, None, "start")
    wait_ticks(ts, 20)
    ts.app._on_disconnect(holder)  # type: ignore[arg-type]
    tick = tick_after(ts)
    assert tick is not None
    assert not ts.session.hand.holding
    assert ts.session.halted
    assert np.allclose(tick.qd_rad_s, 0.0)
    assert ts.app.gate.holder is None


def test_params_valid_applied_invalid_rejected(ts: TeachServer, holder: FakeClient) -> None:
    """Apply validates: r_o = 0.9 m reaches the controller and the circles; r_i ≥ r_o is
    refused with a message and changes nothing."""
    panel = ts.app.params_panel
    event = type("E", (), {"client_id": HOLDER, "client": holder})()
    panel._inputs["r_outer_m"].value = 0.9
    panel._apply(event)
    assert ts.session.params.r_outer_m == 0.9
    assert ts.session.params.r_outer_m == 0.9
    radius = np.linalg.norm(ts.app.scene.circle_outer.points[:, 0, :2], axis=1)
    np.testing.assert_allclose(radius, 0.9, rtol=1e-5)
    panel._inputs["r_inner_m"].value = 1.0
    panel._apply(event)
    assert "Invalid parameter" in holder.toasts
    assert ts.session.params.r_inner_m == 0.48
    panel.show(ControllerParams())
    panel._apply(event)
    assert ts.session.params == ControllerParams()


def test_view_thread_draws_latest_tick(ts: TeachServer) -> None:
    """The view thread runs on its own (frames counted) and puts the base frame and the gizmo
    where the latest tick says."""
    frames = ts.app.stats.frames
    wait_ticks(ts, 100)
    time.sleep(0.2)
    assert ts.app.stats.frames > frames
    tick = ts.session.view.latest
    assert tick is not None
    np.testing.assert_allclose(ts.app.scene.base.position[:2], tick.base_pose_world[:2], atol=0.02)
    np.testing.assert_allclose(ts.app.gizmo.position, tick.tcp_position_world_m, atol=0.02)


def test_download_buttons_send_files(ts: TeachServer, holder: FakeClient) -> None:
    """The .mcap button sends the recording's bytes unchanged."""
    files = a_recording(ts, holder)
    client = FakeClient(HOLDER)
    event = type("E", (), {"client_id": HOLDER, "client": client})()
    event.target = type("T", (), {"value": ".mcap"})()
    ts.app.recordings._row_callback(files[0])(event)
    assert client.downloads == [(files[0].name, Path(files[0]).read_bytes())]


def test_websocket_disconnect_of_holder_releases_hand(ts: TeachServer) -> None:
    """A real viser websocket client (no browser) connects, takes control, holds the hand and
    drops the connection while a recording runs: the server's disconnect path releases the hand
    and halts the robot, and the recording keeps an ``operator_lost`` event saying so."""
    import msgspec
    import viser
    from websockets.sync.client import connect

    from teachapp.bench.silent_loss import camera_message

    before = set(ts.server.get_clients())
    url = f"ws://127.0.0.1:{ts.server.get_port()}"
    ws = connect(url, subprotocols=[f"viser-v{viser.__version__}"], max_size=None)  # type: ignore[list-item]
    # viser registers a client at its first camera message, as a browser sends it.
    camera = camera_message()
    ws.send(msgspec.msgpack.encode(camera.as_serializable_dict()))
    t_end = time.monotonic() + 30.0
    while not set(ts.server.get_clients()) - before:
        assert time.monotonic() < t_end, "the websocket client was not registered"
        time.sleep(0.01)
    (cid,) = set(ts.server.get_clients()) - before
    assert ts.app.take_control(cid, TOKEN)
    ts.session.reset_protective_stop()
    ts.session.start_recording("dropped")
    tick = ts.session.view.latest
    assert tick is not None
    ts.app.drag_hand(cid, np.array(tick.tcp_position_world_m) + DX, None, "start")
    assert ts.session.hand.holding
    ws.close()
    t_end = time.monotonic() + 30.0
    while ts.session.hand.holding or ts.app.gate.holder is not None:
        assert time.monotonic() < t_end, "disconnect did not release the hand"
        time.sleep(0.01)
    while not ts.session.halted:
        assert time.monotonic() < t_end, "disconnect did not halt the robot"
        time.sleep(0.01)
    tick = tick_after(ts)
    assert np.allclose(tick.qd_rad_s, 0.0)
    path = ts.session.stop_recording()
    assert path is not None
    lost = [e for e in load_recording(path).events if e.kind == "operator_lost"]
    assert len(lost) == 1 and "page closed" in lost[0].text


def test_replay_button_serves_a_replay_page(ts: TeachServer, holder: FakeClient) -> None:
    """Replay on a row starts a replay page of that recording on its own port (HTTP 200)."""
    import urllib.request

    files = a_recording(ts, holder)
    url = ts.app.recordings.open_replay(files[0], holder)
    replay = ts.app.recordings.replays[-1]
    assert replay.path == files[0]
    with urllib.request.urlopen(url, timeout=10) as response:
        assert response.status == 200
    assert "Replay ready" in holder.toasts


def test_leftover_part_is_listed_and_recovered(ts: TeachServer, holder: FakeClient) -> None:
    """A NAME.mcap.part in the directory gets a Recover button; pressing it leaves a readable
    NAME.mcap with the same ticks and no .part."""
    import shutil

    src = a_recording(ts, holder)[0]
    part = ts.session.recordings_dir / "crashed.mcap.part"
    shutil.copyfile(src, part)
    ts.app.recordings.refresh()
    assert part in ts.app.recordings.leftovers()
    event = type("E", (), {"client_id": HOLDER, "client": holder})()
    ts.app.recordings._recover_callback(part)(event)
    assert not part.exists()
    recovered = ts.session.recordings_dir / "crashed.mcap"
    assert len(load_recording(recovered).ticks) == len(load_recording(src).ticks)


def test_stopping_a_recording_offers_its_label(ts: TeachServer, holder: FakeClient) -> None:
    """After R … R the "Label the last recording" panel names the new file with the page's
    task; Save writes the label beside it (as a click on the button does)."""
    from viser._gui_handles import GuiEvent

    from teachapp.recording.label import read_label

    ts.app.task.value = "sand the edge"
    press(ts, "record", holder)
    wait_ticks(ts, 20)
    press(ts, "record", holder)
    ts.app.task.value = ""
    panel = ts.app.label_panel
    (final,) = sorted(ts.session.recordings_dir.glob("sand*.mcap"))
    assert panel.folder.visible is True and panel.recording == final
    assert panel.task.value == "sand the edge"
    panel.outcome.value = "Failure"
    for cb in list(panel.save_button._impl.update_cb):
        cb(GuiEvent(client=holder, client_id=HOLDER, target=panel.save_button))
    label = read_label(final)
    assert label is not None and not label.success and label.task == "sand the edge"
