"""Every scenario's recording, read by others: Foxglove's own decode path (node: @mcap/core and
@foxglove/rosmsg2-serialization) decodes every message, custom ``teachapp_msgs`` included, to
the values teachapp's reader reads; ``pymcap-cli doctor`` finds nothing wrong with the files
but its one documented false positive (tests/foreign_readers.py)."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from foreign_readers import (
    doctor_cli,
    doctor_findings,
    finish_foxglove_decode,
    foxglove_decode,
    start_foxglove_decode,
)

from teachapp.cli.main import main
from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.reader import LoadedRecording, load_recording
from teachapp.recording.records import EventLevel, EventRecord
from teachapp.recording.synthetic import synthetic_tick, synthetic_waypoint
from teachapp.recording.topics import TOPICS
from teachapp.recording.writer import DemoRecorder
from teachapp.scenarios.definitions import SCENARIO_NAMES


def _withdrawn_waypoint_recording(path: Path) -> Path:
    """A short recording with three waypoints, one withdrawn (a WaypointRemoval message)."""
    rec = DemoRecorder.create(
        path, description=RobotDescription.named(), params=ControllerParams(), blocking=True
    )
    for i in range(300):
        rec.log_tick(synthetic_tick(i))
        if i in (50, 120, 200):
            rec.log_waypoint(synthetic_waypoint(i // 100, synthetic_tick(i).t_ns))
    t_ns = synthetic_tick(250).t_ns
    rec.log_event(EventRecord(t_ns, EventLevel.INFO, "waypoint_removed", "withdrew wp 1", 1))
    return rec.close()


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """name → recording: each scenario as ``teachapp simulate`` writes it, and a session with a
    withdrawn waypoint."""
    out = tmp_path_factory.mktemp("foreign")
    paths = {}
    for name in SCENARIO_NAMES:
        path = out / f"{name}.mcap"
        assert main(["simulate", name, "--out", str(path)]) == 0
        paths[name] = path
    paths["withdrawn"] = _withdrawn_waypoint_recording(out / "withdrawn.mcap")
    return paths


@pytest.fixture(scope="module")
def foxglove_run(recordings: dict[str, Path]) -> Iterator[subprocess.Popen[str]]:
    """Foxglove's decoder on every recording, started now, in the background (the doctor tests
    run meanwhile); collected by the decode test."""
    proc = start_foxglove_decode(list(recordings.values()))
    yield proc
    if proc.poll() is None:
        proc.kill()
        proc.wait()


@pytest.fixture(scope="module")
def loaded(recordings: dict[str, Path]) -> dict[str, LoadedRecording]:
    return {name: load_recording(path) for name, path in recordings.items()}


@pytest.mark.usefixtures("foxglove_run")  # node decodes meanwhile, on the other core
def test_pymcap_doctor_finds_nothing_but_the_allowed_false_positive(
    recordings: dict[str, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    """pymcap-cli's doctor reports no error or warning on any recording but the empty-group
    SummaryOffset of mcap 1.6.0 (tests/foreign_readers.py)."""
    problems = [line for path in recordings.values() for line in doctor_findings(path, monkeypatch)]
    assert problems == []


def test_pymcap_doctor_command_line_agrees(recordings: dict[str, Path]) -> None:
    """The real ``pymcap-cli doctor`` on the short recording: exit code 1 for exactly the one
    allowed finding (an empty AttachmentIndex group), which the allowance accepts; the file is
    otherwise complete."""
    from foreign_readers import is_allowed

    path = recordings["withdrawn"]
    code, lines = doctor_cli(path)
    findings = [x for x in lines if x["type"] == "finding" and x["severity"] != "info"]
    summary = next(x for x in lines if x["type"] == "summary")
    assert summary["complete"] and summary["messages"] > 0
    assert [x["code"] for x in findings] == ["SUMMARY_OFFSET_WITHOUT_GROUP"]
    assert "AttachmentIndex" in findings[0]["message"]
    assert all(is_allowed(path, x["code"], x["severity"], x["offset"]) for x in findings)
    assert code == 1  # the command counts the false positive as an error


def test_foxglove_decodes_every_message_to_what_teachapp_reads(
    recordings: dict[str, Path],
    foxglove_run: subprocess.Popen[str],
    loaded: dict[str, LoadedRecording],
) -> None:
    """Foxglove's decoder reads every message of every recording without error or trailing
    bytes (the script checks), every topic with its ROS 2 type, the same number of messages per
    topic, and the same joint positions, zone modes, waypoints, withdrawals, events and URDF as
    teachapp's reader."""
    decoded = finish_foxglove_decode(foxglove_run)
    for name, path in recordings.items():
        fox = decoded[str(path)]
        rec = loaded[name]
        assert fox["profile"] == "ros2"
        assert {t: v["schema"] for t, v in fox["topics"].items()} == {
            t.name: t.type_name for t in TOPICS
        }
        assert {t: v["count"] for t, v in fox["topics"].items() if v["count"]} == {
            t: n for t, n in rec.topic_counts.items() if n
        }, name
        assert fox["joint_names"] == list(RobotDescription.named().arm.joint_names)
        np.testing.assert_array_equal(
            np.array(fox["joint_positions"]), np.array([t.q_rad for t in rec.ticks])
        )
        assert fox["state_modes"] == [t.mode for t in rec.ticks]
        assert [int(s) for s in fox["state_stamps_ns"]] == [t.t_ns for t in rec.ticks]
        assert [(w["index"], w["label"]) for w in fox["waypoints"]] == [
            (w.index, w.label) for w in rec.waypoints
        ]
        for w_fox, w in zip(fox["waypoints"], rec.waypoints, strict=True):
            np.testing.assert_array_equal(w_fox["q"], w.q_rad)
        assert fox["waypoint_removals"] == [r.index for r in rec.removals]
        assert [(e["level"], e["msg"]) for e in fox["events"]] == [
            (int(e.level), e.text) for e in rec.events
        ]
        assert fox["robot_description"] == rec.urdf != ""
        assert fox["tf_static_children"] and fox["marker_arrays"] > 0
    assert decoded[str(recordings["withdrawn"])]["waypoint_removals"] == [1]


def test_foxglove_decoder_refuses_a_damaged_recording(
    recordings: dict[str, Path], tmp_path: Path
) -> None:
    """One flipped byte inside a chunk of a copy: Foxglove's reader fails its CRC check and the
    decoder script says so (the comparison above can fail)."""
    source = recordings["withdrawn"].read_bytes()
    at = len(source) // 3  # inside the data section's chunks
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(source[:at] + bytes([source[at] ^ 0xFF]) + source[at + 1 :])
    with pytest.raises(AssertionError, match="Foxglove's decoder failed"):
        foxglove_decode([damaged])
