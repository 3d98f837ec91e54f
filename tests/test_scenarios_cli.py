"""`teachapp simulate` writes a recording that load_recording reads; `teachapp plot` draws it."""

from __future__ import annotations

from pathlib import Path

import pytest

from teachapp.cli.main import main
from teachapp.control.params import ControllerParams
from teachapp.recording.reader import load_recording


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sim") / "elbow-noguards.mcap"
    assert main(["simulate", "elbow", "--no-guards", "--out", str(out)]) == 0
    return out


def test_simulate_records_ticks_waypoints_events_and_params(recording: Path) -> None:
    """The recording holds every tick, both waypoints, the protective stop and the parameters."""
    rec = load_recording(recording)
    assert len(rec.ticks) == round(10.05 * 500)
    assert [w.label for w in rec.waypoints] == ["end of hold", "settled"]
    assert any(e.kind == "protective_stop" for e in rec.events)
    params = ControllerParams.model_validate(rec.params_dict())
    assert not params.elbow_guard and not params.wrist_guard
    assert rec.ticks[-1].protective_stop


def test_plot_writes_the_three_figures(recording: Path, tmp_path: Path) -> None:
    """plot draws zones, elbow and wrist figures as non-empty PNG files."""
    assert main(["plot", str(recording), "--out", str(tmp_path)]) == 0
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == [f"elbow-noguards_{k}.png" for k in ("elbow", "wrist", "zones")]
    for p in tmp_path.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "cartwheel"],
        ["simulate", "elbow", "--model", "ur99"],
        ["plot", "no/such/file.mcap"],
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(
    argv: list[str], capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """Unknown scenario, unknown model, missing file: exit code 2, one line, no traceback."""
    assert main([*argv, "--out", str(tmp_path / "x.mcap")] if argv[0] == "simulate" else argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("teachapp: error:") and "\n" not in err and "Traceback" not in err


def test_bad_params_file_is_rejected_before_anything_is_written(tmp_path: Path) -> None:
    """--params with an invalid field fails with exit code 2 and leaves no recording."""
    bad = tmp_path / "p.toml"
    bad.write_text("r_inner_m = 2.0\n")
    out = tmp_path / "x.mcap"
    assert main(["simulate", "elbow", "--params", str(bad), "--out", str(out)]) == 2
    assert not out.exists() and not Path(str(out) + ".part").exists()


def test_simulate_rosbag2_writes_a_bag_rosbags_opens(tmp_path: Path) -> None:
    """--rosbag2 leaves a bag directory (recording + metadata.yaml) that the independent rosbags
    reader opens, with every tick on /joint_states."""
    from rosbags.rosbag2 import Reader as BagReader

    out = tmp_path / "bag" / "wrist.mcap"
    out.parent.mkdir()
    assert main(["simulate", "wrist", "--rosbag2", "--out", str(out)]) == 0
    assert (out.parent / "metadata.yaml").is_file()
    n_ticks = len(load_recording(out).ticks)
    with BagReader(out.parent) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts["/joint_states"] == n_ticks > 0


def test_simulate_without_out_makes_the_recordings_folder_and_never_overwrites(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """In a folder with no recordings/ (a fresh directory): `simulate wrist` makes it and writes
    recordings/wrist.mcap; a second run takes a fresh name instead of replacing the first."""
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "wrist"]) == 0
    assert main(["simulate", "wrist"]) == 0
    written = sorted(p.name for p in (tmp_path / "recordings").iterdir())
    assert written == ["wrist-1.mcap", "wrist.mcap"]
    assert len(load_recording(tmp_path / "recordings" / "wrist.mcap").ticks) > 0
    assert "wrote " in capsys.readouterr().out
