"""Replay page and ``.viser`` export of a recording made by the real control loop.

The recording: the simulated robot under the controller (no wall clock: ``loop.tick()`` in a
for-loop), a spring hand pulling the TCP for 1 s, two waypoints, the second withdrawn.
"""

from __future__ import annotations

import time
from pathlib import Path

import msgspec
import numpy as np
import pytest
import zstandard

from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.reader import LoadedRecording, load_recording
from teachapp.recording.writer import DemoRecorder
from teachapp.robot.operator import SpringHand
from teachapp.robot.sim import SimulatedChimera
from teachapp.runtime.loop import ControlLoop
from teachapp.webapp.replay import ReplayApp, Timeline
from teachapp.webapp.scene_export import export_viser_scene

RATE_HZ = 500.0


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    desc = RobotDescription()
    params = ControllerParams(r_outer_m=0.75)
    sim = SimulatedChimera(desc)
    hand = SpringHand()
    sim.set_operator(hand)
    loop = ControlLoop(desc, params, sim)
    loop.start()
    path = tmp_path_factory.mktemp("rec") / "demo.mcap"
    rec = DemoRecorder.create(path, description=desc, params=params, task="replay test")
    loop.add_sink(rec)
    tick = loop.tick()
    hand.set_target(np.asarray(tick.tcp_position_world_m) + np.array([-0.15, 0.05, 0.0]))
    for k in range(int(1.5 * RATE_HZ)):
        loop.tick()
        if k == 200:
            loop.mark_waypoint("first")
        if k == 400:
            loop.mark_waypoint("second")
        if k == 600:
            loop.remove_last_waypoint()
        if k == 500:
            hand.release()
    loop.remove_sink(rec)
    final = rec.close()
    loop.close()
    return final


@pytest.fixture(scope="module")
def loaded(recording: Path) -> LoadedRecording:
    return load_recording(recording)


def test_timeline_tick_at_is_last_tick_not_after(loaded: LoadedRecording) -> None:
    """tick_at(t) is the latest tick with t_ns ≤ t0 + t, clamped at both ends."""
    tl = Timeline(*_parts(loaded))
    t0 = loaded.ticks[0].t_ns
    for t_s in (0.0, 0.1234, 0.5, 1.0, tl.duration_s):
        tick = tl.tick_at(t_s)
        assert tick.t_ns <= t0 + round(t_s * 1e9)
        later = [t for t in loaded.ticks if t.t_ns <= t0 + round(t_s * 1e9)]
        assert tick is later[-1]
    assert tl.tick_at(-5.0) is loaded.ticks[0]
    assert tl.tick_at(1e6) is loaded.ticks[-1]


def test_timeline_waypoints_appear_and_withdrawn_one_disappears(loaded: LoadedRecording) -> None:
    """A waypoint shows from its mark on; the withdrawn one disappears at its removal event."""
    tl = Timeline(*_parts(loaded))
    t0 = loaded.ticks[0].t_ns
    first, second = sorted(loaded.waypoints, key=lambda w: w.t_ns)
    removal = next(e for e in loaded.events if e.kind == "waypoint_removed")
    at = lambda t_ns: [w.index for w in tl.waypoints_at((t_ns - t0) * 1e-9)]  # noqa: E731
    assert at(first.t_ns - 2_000_000) == []
    assert at(first.t_ns) == [first.index]
    assert at(second.t_ns) == [first.index, second.index]
    assert at(removal.t_ns) == [first.index]


def test_replay_page_draws_recorded_state_and_plays(
    recording: Path, loaded: LoadedRecording
) -> None:
    """Seeking puts the base and the zone circles where the recording says; the recorded
    r_o (0.75 m) sizes the outer circle; Play advances the time and stops at the end."""
    app = ReplayApp(recording, port=0)
    try:
        tl = app.timeline
        app.seek(0.8)
        tick = tl.tick_at(0.8)
        np.testing.assert_allclose(app.scene.base.position[:2], tick.base_pose_world[:2], atol=1e-6)
        r_outer = np.linalg.norm(app.scene.circle_outer.points[:, 0, :2], axis=1)
        np.testing.assert_allclose(r_outer, 0.75, rtol=1e-5)
        assert sorted(app.scene.waypoint_nodes) == [w.index for w in tl.waypoints_at(0.8)]
        app.start()
        app.set_speed(4.0)
        app.seek(tl.duration_s - 0.2)
        app.play()
        t_end = time.monotonic() + 10.0
        while app.playing:
            assert time.monotonic() < t_end, "playback did not reach the end"
            time.sleep(0.02)
        assert app.t_s == pytest.approx(tl.duration_s)
    finally:
        app.stop()


def test_export_viser_file_decodes_with_frames_and_waypoints(
    recording: Path, tmp_path: Path
) -> None:
    """The .viser file is viser's format (zstd + msgpack), lasts as long as the recording and
    contains the waypoint frames and the arm's joint frames turning over time."""
    out = export_viser_scene(recording, tmp_path / "demo.viser", fps=10.0)
    raw = out.read_bytes()
    inner = zstandard.ZstdDecompressor().decompress(raw[8:], max_output_size=1 << 30)
    n = int.from_bytes(inner[:8], "little")
    payload = msgspec.msgpack.decode(inner[8 : 8 + n])
    duration = Timeline(*_parts(load_recording(recording))).duration_s
    assert payload["durationSeconds"] == pytest.approx(duration, abs=0.2)
    names = {m[1].get("name") for m in payload["messages"] if isinstance(m[1], dict)}
    assert "/waypoints/wp_0" in names
    turns = [
        m
        for m in payload["messages"]
        if m[1].get("type") == "SetOrientationMessage"
        and str(m[1].get("name", "")).startswith("/base/robot")
    ]
    assert len({m[0] for m in turns}) > 3  # at several distinct times


def _parts(rec: LoadedRecording) -> tuple[list, list, list, list]:  # type: ignore[type-arg]
    return rec.ticks, rec.waypoints, rec.events, rec.removals
