"""Withdrawn waypoints: the index is a field of the file, and every consumer (export, the replay
page, execute, info) agrees on which waypoints stand, for new files and for format-1 files whose
withdrawals are only the text of an event.

The recordings are made by the real control loop on the simulator: waypoints 0, 1, 2 marked, the
last (2) withdrawn, 3 marked and withdrawn, 4 marked: 0, 1 and 4 stand.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from teachapp.cli.exports import export_recording
from teachapp.cli.main import main
from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.program.execute import execute_recording
from teachapp.recording.info import recording_info
from teachapp.recording.reader import load_recording
from teachapp.recording.records import EventLevel, EventRecord
from teachapp.recording.standing import WaypointRemoval, standing_waypoints
from teachapp.recording.synthetic import format_1_copy, synthetic_tick, synthetic_waypoint
from teachapp.recording.topics import TOPIC_WAYPOINT_REMOVALS
from teachapp.recording.writer import DemoRecorder
from teachapp.robot.sim import SimulatedChimera
from teachapp.runtime.loop import ControlLoop
from teachapp.webapp.replay import ReplayApp

STANDING = [0, 1, 4]
"""What the worker left standing in the recording of :func:`taught`."""
DESC = RobotDescription()


@pytest.fixture(scope="module")
def taught(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Mark 0, 1, 2; withdraw the last; mark 3; withdraw the last; mark 4 (the loop's own
    ``remove_last_waypoint``, recorded by the recorder)."""
    sim = SimulatedChimera(DESC)
    loop = ControlLoop(DESC, ControllerParams(), sim)
    loop.start()
    path = tmp_path_factory.mktemp("standing") / "taught.mcap"
    rec = DemoRecorder.create(path, description=DESC, params=ControllerParams(), fsync=False)
    loop.add_sink(rec)
    actions = {
        20: "mark",
        40: "mark",
        60: "mark",
        80: "remove",
        100: "mark",
        120: "remove",
        140: "mark",
    }
    for k in range(160):
        loop.tick()
        action = actions.get(k)
        if action == "mark":
            loop.mark_waypoint(f"w{k}")
        elif action == "remove":
            loop.remove_last_waypoint()
    loop.remove_sink(rec)
    final = rec.close()
    loop.close()
    return final


@pytest.fixture(scope="module")
def taught_format_1(taught: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same recording as a format-1 file: the withdrawals only in the events' text."""
    return format_1_copy(taught, tmp_path_factory.mktemp("old") / "taught-v1.mcap")


def _consumers(path: Path, tmp_path: Path) -> dict[str, list[int]]:
    """The waypoint indices each consumer of a recording works with."""
    out: dict[str, list[int]] = {}
    out["load_recording"] = [w.index for w in load_recording(path).standing_waypoints()]
    out["info"] = [w.index for w in recording_info(path).standing_waypoints()]
    doc = json.loads(export_recording(path, "json", tmp_path / f"{path.stem}.json").read_text())
    out["export json"] = [w["index"] for w in doc["waypoints"]]
    table = export_recording(path, "csv", tmp_path / f"{path.stem}.csv").read_text()
    out["export csv"] = [int(row["index"]) for row in csv.DictReader(io.StringIO(table))]
    script = export_recording(path, "urscript", tmp_path / f"{path.stem}.script").read_text()
    # A program's moves name their waypoints by label (unique here): `  # step i: move "w20"`
    index_of = {w.label: w.index for w in load_recording(path).waypoints}
    out["export urscript"] = [
        index_of[line.split('"')[1]]
        for line in script.splitlines()
        if line.startswith("  # step ") and ": move " in line
    ]
    app = ReplayApp(path, port=0)
    try:
        end_s = app.timeline.duration_s
        out["replay timeline"] = [w.index for w in app.timeline.waypoints_at(end_s)]
        app.seek(end_s)
        out["replay page"] = sorted(app.scene.waypoint_nodes)
    finally:
        app.stop()
    report = execute_recording(path, out=tmp_path / f"{path.stem}-replay.mcap")
    out["execute"] = [index_of[a.label] for a in report.arrivals]
    return out


def test_the_index_is_a_field_of_the_file(taught: Path) -> None:
    """Each withdrawal is a teachapp_msgs/msg/WaypointRemoval whose `index` field names the
    waypoint, decoded here with the definition embedded in the file (mcap_ros2, not ours)."""
    with open(taught, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = []
        for schema, _, message, m in reader.iter_decoded_messages(topics=[TOPIC_WAYPOINT_REMOVALS]):
            assert schema is not None
            decoded.append((schema.name, message.log_time, m.index, m.header.stamp.sec))
    assert [(name, index) for name, _, index, _ in decoded] == [
        ("teachapp_msgs/msg/WaypointRemoval", 2),
        ("teachapp_msgs/msg/WaypointRemoval", 3),
    ]
    assert load_recording(taught).metadata["teachapp.session"]["format_version"] == "3"


def test_every_consumer_agrees_on_a_new_file(taught: Path, tmp_path: Path) -> None:
    """Record → withdraw → read: export (json, csv, urscript), the replay page, execute and info
    all work with waypoints 0, 1 and 4."""
    seen = _consumers(taught, tmp_path)
    assert seen == {name: STANDING for name in seen}


def test_every_consumer_agrees_on_a_format_1_file(taught_format_1: Path, tmp_path: Path) -> None:
    """The same recording in format 1 (no WaypointRemoval messages, only the events' text
    "waypoint N removed") reads the same way everywhere."""
    rec = load_recording(taught_format_1)
    assert TOPIC_WAYPOINT_REMOVALS not in rec.topic_counts
    assert rec.metadata["teachapp.session"]["format_version"] == "1"
    seen = _consumers(taught_format_1, tmp_path)
    assert seen == {name: STANDING for name in seen}


def test_the_replay_shows_each_withdrawal_when_it_happened(taught: Path) -> None:
    """On the timeline a waypoint appears when marked and goes when withdrawn: just before the
    first withdrawal 0, 1, 2 stand, just after it 0, 1."""
    rec = load_recording(taught)
    first = rec.removals[0]
    app = ReplayApp(taught, port=0)
    try:
        tl = app.timeline
        before = (first.t_ns - 1 - tl.t0_ns) * 1e-9
        after = (first.t_ns - tl.t0_ns) * 1e-9
        assert [w.index for w in tl.waypoints_at(before)] == [0, 1, 2]
        assert [w.index for w in tl.waypoints_at(after)] == [0, 1]
    finally:
        app.stop()


def _format_1_file(tmp_path: Path, texts: list[str]) -> Path:
    """A format-1 file: waypoints 0…3, then one ``waypoint_removed`` event per text."""
    path = tmp_path / "v2.mcap"
    with DemoRecorder.create(path, description=DESC, params=None, fsync=False) as rec:
        for i in range(100):
            rec.log_tick(synthetic_tick(i))
            if i % 25 == 10:
                rec.log_waypoint(synthetic_waypoint(i // 25, synthetic_tick(i).t_ns))
        for k, text in enumerate(texts):
            rec.log_event(EventRecord(300_000_000 + k, EventLevel.INFO, "waypoint_removed", text))
    return format_1_copy(path, tmp_path / "v1.mcap")


def test_format_1_text_without_an_index_withdraws_the_last_standing(tmp_path: Path) -> None:
    """The one rule for an old event whose text names no waypoint: the last waypoint standing
    at that time goes, the same in export, info and execute (4 marked; "waypoint 1 removed",
    then two texts without a number: 0 stands)."""
    path = _format_1_file(tmp_path, ["waypoint 1 removed", "withdrawn", "last one removed"])
    doc = json.loads(export_recording(path, "json", tmp_path / "w.json").read_text())
    assert [w["index"] for w in doc["waypoints"]] == [0]
    assert [w.index for w in recording_info(path).standing_waypoints()] == [0]
    assert [w.index for w in load_recording(path).standing_waypoints()] == [0]


def test_format_2_event_text_is_not_read(tmp_path: Path) -> None:
    """In a current file only the WaypointRemoval messages withdraw: an event that merely says
    "waypoint 1 removed" (no index field) changes nothing."""
    path = tmp_path / "text-only.mcap"
    with DemoRecorder.create(path, description=DESC, params=None, fsync=False) as rec:
        for i in range(50):
            rec.log_tick(synthetic_tick(i))
        rec.log_waypoint(synthetic_waypoint(0, 10))
        rec.log_waypoint(synthetic_waypoint(1, 20))
        rec.log_event(EventRecord(30, EventLevel.INFO, "waypoint_removed", "waypoint 1 removed"))
        rec.log_event(EventRecord(40, EventLevel.INFO, "waypoint_removed", "wp 0 out", 0))
    assert [w.index for w in load_recording(path).standing_waypoints()] == [1]
    assert [w.index for w in recording_info(path).standing_waypoints()] == [1]


def test_cli_info_marks_withdrawn_waypoints(
    taught: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`teachapp info` lists every waypoint in the file and says which are withdrawn; --json
    gives a `standing` flag per waypoint and the removals."""
    assert main(["info", str(taught)]) == 0
    text = capsys.readouterr().out
    assert "waypoints  5 (3 standing)" in text
    assert sum("(withdrawn)" in line for line in text.splitlines()) == 2
    assert main(["info", str(taught), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [w["index"] for w in doc["waypoints"] if w["standing"]] == STANDING
    assert [r["index"] for r in doc["removals"]] == [2, 3]


def test_removal_of_a_waypoint_not_standing_changes_nothing() -> None:
    """A removal naming an index that is not (or no longer) standing leaves the rest; a mark
    and a removal at the same instant: the mark counts first."""
    wps = [synthetic_waypoint(i, 10 * i) for i in range(3)]
    removals = [WaypointRemoval(15, 7), WaypointRemoval(16, 0), WaypointRemoval(17, 0)]
    assert [w.index for w in standing_waypoints(wps, removals)] == [1, 2]
    assert [w.index for w in standing_waypoints(wps, [WaypointRemoval(20, 2)])] == [0, 1]
    assert [w.index for w in standing_waypoints(wps, [WaypointRemoval(20, None)])] == [0, 1]
