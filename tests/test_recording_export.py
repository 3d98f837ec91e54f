"""Export of the waypoints: URScript (a runnable program of movej calls with the recorded
joints), CSV (UR's actual_q_* columns) and JSON; never overwriting."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

from teachapp.cli.exports import export_recording as export_any
from teachapp.cli.main import main
from teachapp.control.params import ControllerParams
from teachapp.errors import InvalidInputError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.export import CSV_COLUMNS, export_recording
from teachapp.recording.records import EventLevel, EventRecord
from teachapp.recording.synthetic import synthetic_tick, synthetic_waypoint
from teachapp.recording.writer import DemoRecorder

N_WAYPOINTS = 4
MOVEJ = re.compile(
    r"^\s*movej\(\[(?P<q>[^\]]*)\],\s*a=(?P<a>[0-9.eE+-]+),\s*v=(?P<v>[0-9.eE+-]+)(?:,\s*r=(?P<r>[0-9.eE+-]+))?\)$"
)


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("export") / "demo.mcap"
    with DemoRecorder.create(
        path,
        description=RobotDescription.named(),
        params=ControllerParams(),
        fsync=False,
        task="pick",
    ) as rec:
        for i in range(200):
            rec.log_tick(synthetic_tick(i, t0_ns=1_000_000_000))
            if i % 40 == 39:
                rec.log_waypoint(
                    synthetic_waypoint(i // 40, synthetic_tick(i, t0_ns=1_000_000_000).t_ns)
                )
        # the worker withdrew the last waypoint; it stays in the file but not in the program
        rec.log_event(
            EventRecord(2_000_000_000, EventLevel.INFO, "waypoint_removed", "waypoint 4 removed", 4)
        )
    return rec.path


def parse_urscript(text: str) -> list[tuple[list[float], float, float]]:
    """The movej calls of a `def NAME(): … end` + `NAME()` program (comments and the TCP and
    payload set-up skipped)."""
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.strip().startswith("#")]
    head = re.match(r"^def (\w+)\(\):$", lines[0])
    assert head, lines[0]
    assert lines[-2] == "end" and lines[-1] == f"{head.group(1)}()"
    moves = []
    for line in lines[1:-2]:
        if line.strip().startswith(("set_tcp(", "set_payload(")):
            continue
        m = MOVEJ.match(line)
        assert m, f"not a movej call: {line!r}"
        moves.append(
            ([float(x) for x in m.group("q").split(",")], float(m.group("a")), float(m.group("v")))
        )
    return moves


def test_urscript_is_one_movej_per_waypoint(recording: Path, tmp_path: Path) -> None:
    """The program is exactly the standing waypoints' movej calls, in order, with the recorded
    joint angles, the asked speed and acceleration (the first move at a quarter of them), and
    every base move as a comment."""
    out = export_any(
        recording, "urscript", tmp_path / "p.script", speed_rad_s=0.5, acceleration_rad_s2=0.8
    )
    text = out.read_text()
    moves = parse_urscript(text)
    assert len(moves) == N_WAYPOINTS  # waypoint 4 was removed
    for k, (q, a, v) in enumerate(moves):
        want = synthetic_waypoint(k, 0)
        assert np.allclose(q, want.q_rad, atol=1e-8, rtol=0)
        assert (a, v) == ((0.2, 0.125) if k == 0 else (0.8, 0.5))
        if k > 0:
            assert f"x={want.base_pose_world[0]:.4f} m" in text
    assert "wp 4" not in text


def test_csv_columns_and_values(recording: Path, tmp_path: Path) -> None:
    """CSV header: index, label, time, actual_q_0…5, TCP pose, base pose; values as recorded."""
    out = export_recording(recording, "csv", tmp_path / "w.csv")
    rows = list(csv.DictReader(out.open()))
    assert tuple(rows[0].keys()) == CSV_COLUMNS
    assert [f"actual_q_{k}" for k in range(6)] == [
        c for c in CSV_COLUMNS if c.startswith("actual_q")
    ]
    assert len(rows) == N_WAYPOINTS
    for k, row in enumerate(rows):
        want = synthetic_waypoint(k, 0)
        assert int(row["index"]) == k and row["label"] == want.label
        assert [float(row[f"actual_q_{j}"]) for j in range(6)] == list(want.q_rad)
        assert [float(row[c]) for c in ("tcp_rx_rad", "tcp_ry_rad", "tcp_rz_rad")] == list(
            want.tcp_rotvec_arm_rad
        )
        assert [float(row[c]) for c in ("base_x_m", "base_y_m", "base_theta_rad")] == list(
            want.base_pose_world
        )
        assert float(row["time_s"]) == pytest.approx(
            (40 * k + 39) * 0.002
        )  # from the recording start


def test_json_document(recording: Path, tmp_path: Path) -> None:
    """JSON carries the model, joint names and per waypoint the same values."""
    doc = json.loads(export_recording(recording, "json", tmp_path / "w.json").read_text())
    assert doc["model"] == "chimera-ur10" and doc["task"] == "pick"
    assert doc["joint_names"][0] == "shoulder_pan_joint"
    assert [w["index"] for w in doc["waypoints"]] == list(range(N_WAYPOINTS))
    w1 = doc["waypoints"][1]
    want = synthetic_waypoint(1, 0)
    assert w1["q_rad"] == list(want.q_rad)
    assert w1["tcp_pose_arm"]["position_m"] == list(want.tcp_position_arm_m)
    assert w1["base_pose_world"]["theta_rad"] == want.base_pose_world[2]


def test_never_overwrites_without_force(recording: Path, tmp_path: Path) -> None:
    """An existing output is refused (exit code 2 from the CLI) and kept; --force replaces it."""
    out = tmp_path / "x.csv"
    out.write_text("keep")
    with pytest.raises(InvalidInputError, match="--force"):
        export_recording(recording, "csv", out)
    assert main(["export", str(recording), "--format", "csv", "--out", str(out)]) == 2
    assert out.read_text() == "keep"
    assert main(["export", str(recording), "--format", "csv", "--out", str(out), "--force"]) == 0
    assert out.read_text().startswith("index,label")


def test_bad_format_and_options(recording: Path, tmp_path: Path) -> None:
    """An unknown format or a non-positive speed is a clear error (exit code 2)."""
    assert main(["export", str(recording), "--format", "urp", "--out", str(tmp_path / "a")]) == 2
    assert (
        main(
            [
                "export",
                str(recording),
                "--format",
                "urscript",
                "--speed",
                "-1",
                "--out",
                str(tmp_path / "b.script"),
            ]
        )
        == 2
    )
    assert not (tmp_path / "b.script").exists()


def test_info_json(recording: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`teachapp info --json` lists the topics with counts and rates, the modes and waypoints."""
    assert main(["info", str(recording), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    topics = {t["topic"]: t for t in info["topics"]}
    assert topics["/joint_states"]["count"] == 200
    # rate = count / duration of the whole recording (as `mcap info` reports it); the last
    # message is the removal event at t = 2 s, the first tick at t = 1 s
    assert info["duration_s"] == pytest.approx(1.0)
    assert topics["/joint_states"]["rate_hz"] == pytest.approx(200 / info["duration_s"])
    assert info["modes_visited"] == ["ur"]
    assert len(info["waypoints"]) == 5  # info shows what is in the file, removed ones too
    assert info["metadata"]["teachapp.session"]["task"] == "pick"
