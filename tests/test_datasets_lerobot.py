"""`teachapp export … --format lerobot`: a LeRobot v3.0 dataset, proved three ways.

1. ``lerobot-doctor --ci`` (a third-party checker) passes it, and fails a broken copy;
2. the rules of lerobot's own source (release v0.6.1, the layout the writer follows), written
   out here from that source, not taken from the writer's constants;
3. a second reader (pyarrow's parquet reader and pandas, as lerobot reads ``tasks.parquet``)
   finds the shapes, names, timestamps and values of the recordings: on a 500 Hz recording
   every frame falls on a tick (the value is that tick's), and on a recording with jittered
   tick times the interpolated values match the smooth functions that made the ticks.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from teachapp.cli.main import main
from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.label import write_label
from teachapp.recording.reader import load_recording
from teachapp.recording.records import EventLevel, EventRecord, TickRecord
from teachapp.recording.synthetic import synthetic_tick, synthetic_waypoint
from teachapp.recording.writer import DemoRecorder

FPS = 50
PERIOD_NS = 2_000_000  # 500 Hz


def _record(path: Path, ticks: list[TickRecord], *, task: str, model: str = "ur10") -> Path:
    with DemoRecorder.create(
        path,
        description=RobotDescription.named(model),
        params=ControllerParams(),
        fsync=False,
        blocking=True,
        task=task,
    ) as rec:
        for i, tick in enumerate(ticks):
            rec.log_tick(tick)
            if i % 400 == 100:
                rec.log_waypoint(synthetic_waypoint(i // 400, tick.t_ns))
    return rec.path


def _smooth_tick(t_ns: int) -> TickRecord:
    """Every sampled field a smooth function of time (the oracle of the jittered file)."""
    s = t_ns * 1e-9
    k = np.arange(6, dtype=float)
    tick = TickRecord(t_ns=t_ns)
    tick.q_rad = 0.4 * np.sin(0.7 * s + k)
    tick.qd_rad_s = 0.28 * np.cos(0.7 * s + k)
    tick.qd_cmd_rad_s = 0.3 * np.cos(0.7 * s + k)
    tick.base_pose_world = np.array([0.2 * s, math.sin(0.5 * s), 0.1 * s])
    tick.base_twist_base = np.array([0.2, 0.1 * math.cos(0.3 * s)])
    tick.wrench_ext_base = np.array([5 * math.sin(s), 1.0, -2.0, 0.1 * s, 0.0, 0.05])
    return tick


def _smooth_state(t_s: float) -> np.ndarray:
    tick = _smooth_tick(round(t_s * 1e9))
    return np.concatenate([tick.q_rad, tick.qd_rad_s, tick.base_pose_world, tick.wrench_ext_base])


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("lerobot")
    rng = np.random.default_rng(3)
    jitter_t = 5_000_000_000 + np.cumsum(rng.integers(1_500_000, 2_600_000, size=1100))
    return {
        "pick": _record(
            d / "pick.mcap", [synthetic_tick(i, t0_ns=10**9) for i in range(1001)], task="pick"
        ),
        "place": _record(
            d / "place.mcap",
            [synthetic_tick(i, t0_ns=7 * 10**9) for i in range(1101)],
            task="place",
        ),
        "jitter": _record(d / "jitter.mcap", [_smooth_tick(int(t)) for t in jitter_t], task=""),
        "failed": _record(d / "failed.mcap", [synthetic_tick(i) for i in range(100)], task="pick"),
        "ur5": _record(
            d / "ur5.mcap", [synthetic_tick(i) for i in range(100)], task="pick", model="ur5"
        ),
    }


@pytest.fixture(scope="module")
def dataset(recordings: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    write_label(recordings["failed"], success=False, note="dropped the part")
    write_label(recordings["place"], success=True, task="place the part on the shelf")
    out = tmp_path_factory.mktemp("out") / "ds"
    files = [str(recordings[k]) for k in ("pick", "place", "failed", "jitter")]
    assert main(["export", *files, "--format", "lerobot", "--out", str(out), "--fps", "50"]) == 0
    return out


def _info(root: Path) -> dict:
    return json.loads((root / "meta" / "info.json").read_text())


def _doctor(root: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``lerobot-doctor ROOT --ci``: its console script's own entry point, in this process
    (one import of the checker for both runs); (exit code, stdout, stderr)."""
    from lerobot_doctor.cli import main as doctor

    capsys.readouterr()
    try:
        doctor([str(root), "--ci"])
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


# ----------------------------------------------------------------- 1. lerobot-doctor


def test_lerobot_doctor_ci_passes_the_dataset_and_fails_a_broken_copy(
    dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = _doctor(dataset, capsys)
    assert code == 0, err + out[-2000:]
    assert "0 fail" in err  # its summary line
    report = json.loads(out)
    assert report["format_version"] == "v3" and report["summary"]["FAIL"] == 0
    severity = {c["name"]: c["severity"] for c in report["checks"]}
    # the format checks pass outright; the synthetic data's constant columns (a stuck sensor,
    # actions at their minimum to the checker) and the missing cameras are warnings about
    # the data, not the format
    for name in (
        "Metadata & Format Compliance",
        "Temporal Consistency",
        "Episode Health",
        "Feature Consistency",
        "Portability",
    ):
        assert severity[name] == "PASS", (name, report)
    # the same checker fails a copy whose info.json lies about the frame count
    broken = tmp_path / "broken"
    shutil.copytree(dataset, broken)
    info = _info(broken)
    info["total_frames"] += 7
    (broken / "meta" / "info.json").write_text(json.dumps(info))
    code, _, err = _doctor(broken, capsys)
    assert code == 1 and "1 fail" in err, err


# ----------------------------------------------------------------- 2. lerobot's rules


# DatasetInfo's fields (src/lerobot/datasets/utils.py, v0.6.1), `tools` dropped when unset.
DATASET_INFO_FIELDS = {
    "codebase_version", "fps", "features", "total_episodes", "total_frames", "total_tasks",
    "chunks_size", "data_files_size_in_mb", "video_files_size_in_mb", "data_path",
    "video_path", "robot_type", "splits",
}  # fmt: skip
# src/lerobot/utils/constants.py DEFAULT_FEATURES (shapes as JSON lists)
LEROBOT_DEFAULT_FEATURES = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
# compute_stats.py: get_feature_stats + DEFAULT_QUANTILES [0.01, 0.10, 0.50, 0.90, 0.99]
STAT_KEYS = {"min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"}


def test_info_json_follows_lerobots_dataset_info(dataset: Path) -> None:
    info = _info(dataset)
    assert set(info) == DATASET_INFO_FIELDS
    assert info["codebase_version"] == "v3.0"  # dataset_metadata.CODEBASE_VERSION
    assert isinstance(info["fps"], int) and info["fps"] == FPS
    assert info["chunks_size"] == 1000  # DEFAULT_CHUNK_SIZE
    assert info["data_files_size_in_mb"] == 100 and info["video_files_size_in_mb"] == 200
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"] is None  # no cameras
    assert info["total_episodes"] == 3  # the failed one is left out
    assert info["splits"] == {"train": "0:3"}
    features = info["features"]
    for key, ft in LEROBOT_DEFAULT_FEATURES.items():
        assert features[key] == ft
    assert not [k for k in features if "/" in k]  # utils/feature_utils._validate_feature_names
    for key in ("observation.state", "action"):
        ft = features[key]
        assert ft["dtype"] == "float32" and len(ft["shape"]) == 1
        assert len(ft["names"]) == ft["shape"][0] == len(set(ft["names"]))
    assert features["observation.state"]["shape"] == [21]
    assert features["action"]["shape"] == [8]
    assert features["action.joint_rates"]["shape"] == [6]


def test_episodes_tasks_and_stats_follow_lerobots_layout(dataset: Path) -> None:
    import pandas as pd

    info = _info(dataset)
    episodes = pq.read_table(dataset / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [e["episode_index"] for e in episodes] == [0, 1, 2]
    frames = 0
    for ep in episodes:  # dataset_metadata._save_episode_metadata / dataset_writer
        assert ep["dataset_from_index"] == frames
        frames += ep["length"]
        assert ep["dataset_to_index"] == frames
        path = dataset / info["data_path"].format(
            chunk_index=ep["data/chunk_index"], file_index=ep["data/file_index"]
        )
        assert path.is_file()
        assert (ep["meta/episodes/chunk_index"], ep["meta/episodes/file_index"]) == (0, 0)
        for key in info["features"]:
            got = {c.split("/")[-1] for c in ep if c.startswith(f"stats/{key}/")}
            assert got == STAT_KEYS, key
        assert ep["stats/observation.state/count"] == [ep["length"]]
    assert frames == info["total_frames"]
    # io_utils.load_tasks: pandas.read_parquet, indexed by task; get_task_index: .loc[task]
    tasks = pd.read_parquet(dataset / "meta/tasks.parquet")
    tasks.index.name = "task"
    assert len(tasks) == info["total_tasks"] == 3
    for ep in episodes:
        (task,) = ep["tasks"]
        assert task in tasks.index
    assert episodes[1]["tasks"] == ["place the part on the shelf"]  # the label's task
    stats = json.loads((dataset / "meta/stats.json").read_text())
    assert set(stats) == set(info["features"])
    for key, ft in info["features"].items():
        assert set(stats[key]) == STAT_KEYS
        assert len(stats[key]["mean"]) == ft["shape"][0]
    assert stats["index"]["count"] == [info["total_frames"]]


# ----------------------------------------------------------------- 3. a second reader


def test_frames_hold_the_recordings_values_at_the_frame_times(
    dataset: Path, recordings: dict[str, Path]
) -> None:
    """A 500 Hz recording at 50 fps: frame k is tick 10·k, exactly (float32); the action is
    the next frame's joints and the base's commanded twist; timestamps are k / fps."""
    info = _info(dataset)
    table = pq.read_table(dataset / "data/chunk-000/file-000.parquet")
    assert table.num_rows == info["total_frames"]
    rows = table.to_pydict()
    names = info["features"]["observation.state"]["names"]
    assert names[0] == "shoulder_pan_joint.pos_rad" and names[-1] == "wrench_ext.tz_nm"
    for ep_index, key in enumerate(("pick", "place")):
        ticks = load_recording(recordings[key]).ticks
        sel = [i for i, e in enumerate(rows["episode_index"]) if e == ep_index]
        n_expected = (len(ticks) - 1) // 10 + 1
        assert len(sel) == n_expected
        ts = np.array([rows["timestamp"][i] for i in sel])
        assert np.allclose(np.diff(ts), 1 / FPS, atol=1e-4)  # lerobot's sync tolerance
        assert [rows["frame_index"][i] for i in sel] == list(range(n_expected))
        state = np.array([rows["observation.state"][i] for i in sel])
        action = np.array([rows["action"][i] for i in sel])
        rates = np.array([rows["action.joint_rates"][i] for i in sel])
        for k in (0, 1, n_expected // 2, n_expected - 1):
            tick = ticks[10 * k]
            want = np.concatenate(
                [tick.q_rad, tick.qd_rad_s, tick.base_pose_world, tick.wrench_ext_base]
            )
            assert np.allclose(state[k], want.astype(np.float32), rtol=0, atol=1e-6)
            nxt = ticks[10 * (k + 1)] if k + 1 < n_expected else tick  # the last holds
            assert np.allclose(action[k][:6], nxt.q_rad, atol=1e-6)
            assert np.allclose(action[k][6:], tick.base_twist_base, atol=1e-6)
            assert np.allclose(rates[k], tick.qd_cmd_rad_s, atol=1e-6)


def test_jittered_ticks_are_interpolated_to_the_frame_times(
    dataset: Path, recordings: dict[str, Path]
) -> None:
    """Ticks 1.5…2.6 ms apart: each frame matches the smooth functions at t_0 + k / fps
    (linear interpolation over ≤ 2.6 ms: error ≪ 1e-5 on these signals)."""
    t0_s = load_recording(recordings["jitter"]).ticks[0].t_ns * 1e-9
    table = pq.read_table(dataset / "data/chunk-000/file-000.parquet").to_pydict()
    sel = [i for i, e in enumerate(table["episode_index"]) if e == 2]
    assert len(sel) > 100  # ≥ 100 frames: lerobot-doctor warns below (chunk 100)
    for k in (0, 7, len(sel) // 2, len(sel) - 1):
        got = np.array(table["observation.state"][sel[k]])
        assert np.allclose(got, _smooth_state(t0_s + k / FPS), rtol=1e-6, atol=2e-5), k
    assert table["task_index"][sel[0]] == 2  # "" task: the default text, its own task


def test_include_failed_keeps_the_failed_episode(
    recordings: dict[str, Path], dataset: Path, tmp_path: Path
) -> None:
    out = tmp_path / "all"
    argv = ["export", str(recordings["pick"]), str(recordings["failed"]), "--format", "lerobot"]
    assert main([*argv, "--out", str(out), "--include-failed", "--fps", "25"]) == 0
    info = _info(out)
    assert info["total_episodes"] == 2 and info["fps"] == 25
    episodes = pq.read_table(out / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [e["teachapp.label"] for e in episodes] == ["unlabelled", "failure"]


# ----------------------------------------------------------------- bad input


def _one_line_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2 and "Traceback" not in out + err
    lines = [ln for ln in err.splitlines() if ln.strip()]  # progress lines, then the error
    errors = [ln for ln in lines if ln.startswith("teachapp: error: ")]
    assert len(errors) == 1 and lines[-1] == errors[0], err
    return errors[0]


def test_bad_input_is_one_line_exit_2_and_writes_nothing(
    recordings: dict[str, Path], dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pick = str(recordings["pick"])
    # an existing output folder: untouched
    before = sorted((p.relative_to(dataset), p.stat().st_mtime_ns) for p in dataset.rglob("*"))
    line = _one_line_exit_2(["export", pick, "--format", "lerobot", "--out", str(dataset)], capsys)
    assert "exists" in line
    assert (
        sorted((p.relative_to(dataset), p.stat().st_mtime_ns) for p in dataset.rglob("*")) == before
    )
    # recordings of different robots
    out = tmp_path / "mixed"
    argv = ["export", pick, str(recordings["ur5"]), "--format", "lerobot", "--out", str(out)]
    assert "another robot" in _one_line_exit_2(argv, capsys)
    # a recording without ticks
    with DemoRecorder.create(
        tmp_path / "empty.mcap",
        description=RobotDescription.named("ur10"),
        params=ControllerParams(),
        fsync=False,
    ) as rec:
        rec.log_event(EventRecord(10**9, EventLevel.INFO, "mode", "nothing else"))
    argv = ["export", pick, str(rec.path), "--format", "lerobot", "--out", str(out)]
    assert "no ticks" in _one_line_exit_2(argv, capsys)
    # several recordings for a format that takes one; a non-integer fps
    argv = ["export", pick, pick, "--format", "csv", "--out", str(tmp_path / "x.csv")]
    assert "takes one recording" in _one_line_exit_2(argv, capsys)
    argv = ["export", pick, "--format", "lerobot", "--out", str(out), "--fps", "12.5"]
    _one_line_exit_2(argv, capsys)
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no leftovers
