"""Recordings → one LeRobot dataset (format v3.0), one episode per recording.

The layout and rules follow lerobot's own source at release v0.6.1 (commit 7e241bd6):
``src/lerobot/datasets/utils.py`` (``INFO_PATH``, ``DEFAULT_DATA_PATH``,
``DEFAULT_EPISODES_PATH``, ``DEFAULT_CHUNK_SIZE``, the ``DatasetInfo`` fields),
``src/lerobot/utils/constants.py`` (``DEFAULT_FEATURES``), ``dataset_metadata.py``
(``CODEBASE_VERSION = "v3.0"``, the episode rows), ``dataset_writer.py`` (the data rows and the
``data/…`` episode columns), ``compute_stats.py`` (the statistics and ``DEFAULT_QUANTILES``),
``io_utils.py`` (``meta/tasks.parquet``: a pandas frame indexed by ``task``) and
``utils/feature_utils.py`` (no ``/`` in a feature name)::

    DIR/meta/info.json
    DIR/meta/stats.json
    DIR/meta/tasks.parquet
    DIR/meta/episodes/chunk-000/file-000.parquet
    DIR/data/chunk-000/file-000.parquet
    DIR/README.md                       (a dataset card: where it came from, the repo id)

Features (all float32 vectors with ``names``; ``docs/datasets.md`` lists every name):

- ``observation.state`` (21): joint positions [rad], joint velocities [rad/s], base pose in
  the world (x [m], y [m], θ [rad], unwrapped), the measured operator wrench at the EE in the
  base frame (force [N], torque [N·m]);
- ``action`` (8): the next frame's joint positions [rad] (the position targets most policies
  expect; the last frame holds its own) and the base's commanded (v [m/s], ω [rad/s]);
- ``action.joint_rates`` (6): the joint rates the controller commanded [rad/s];
- lerobot's ``timestamp`` (= frame_index / fps), ``frame_index``, ``episode_index``,
  ``index``, ``task_index``.

The 500 Hz ticks are sampled at ``t_0 + k / fps`` by linear interpolation
(:mod:`teachapp.datasets.resample`). No cameras: only state-based policies can train on it.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from teachapp.datasets.resample import frame_times_ns, sample, tick_arrays
from teachapp.errors import InvalidInputError, RecordingError
from teachapp.recording.label import EpisodeLabel, read_label
from teachapp.recording.metadata import META_ROBOT, META_SESSION
from teachapp.recording.reader import LoadedRecording, load_recording

LEROBOT_VERSION = "v0.6.1"
LEROBOT_COMMIT = "7e241bd630a3719a56157a497ce5d08f244784f1"
CODEBASE_VERSION = "v3.0"
DEFAULT_CHUNK_SIZE = 1000
DEFAULT_DATA_FILE_SIZE_IN_MB = 100
DEFAULT_VIDEO_FILE_SIZE_IN_MB = 200
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
CHUNK_FILE_PATTERN = "chunk-{chunk_index:03d}/file-{file_index:03d}"
DEFAULT_DATA_PATH = "data/" + CHUNK_FILE_PATTERN + ".parquet"
DEFAULT_EPISODES_PATH = "meta/episodes/" + CHUNK_FILE_PATTERN + ".parquet"
DEFAULT_QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
DEFAULT_FEATURES: dict[str, dict[str, Any]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
"""lerobot's ``DEFAULT_FEATURES`` (shapes as lists, as ``info.json`` holds them)."""
DEFAULT_FPS = 50
UNSPECIFIED_TASK = "hand-guided demonstration"
"""The task text of an episode whose recording and label give none (lerobot needs one)."""
REPO_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*/[A-Za-z0-9][A-Za-z0-9._-]*$")

OBS_STATE = "observation.state"
ACTION = "action"
ACTION_JOINT_RATES = "action.joint_rates"


def feature_names(joint_names: Sequence[str]) -> dict[str, list[str]]:
    """The ``names`` of every vector feature (frame and unit in each)."""
    joints = list(joint_names)
    wrench = [f"wrench_ext.{a}" for a in ("fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm")]
    return {
        OBS_STATE: [f"{j}.pos_rad" for j in joints]
        + [f"{j}.vel_rad_s" for j in joints]
        + ["base.x_world_m", "base.y_world_m", "base.theta_world_rad"]
        + wrench,
        ACTION: [f"{j}.pos_target_rad" for j in joints] + ["base.v_m_s", "base.omega_rad_s"],
        ACTION_JOINT_RATES: [f"{j}.vel_cmd_rad_s" for j in joints],
    }


@dataclass(frozen=True)
class Episode:
    """One recording's frames, ready to write."""

    recording: Path
    task: str
    label: EpisodeLabel | None
    joint_names: tuple[str, ...]
    vectors: dict[str, NDArray[np.float32]]
    """feature → (n_frames, length) float32."""

    @property
    def length(self) -> int:
        return int(next(iter(self.vectors.values())).shape[0])


@dataclass(frozen=True)
class DatasetReport:
    out: Path
    episodes: list[Episode]
    skipped_failed: list[Path]
    fps: int

    def summary(self) -> str:
        frames = sum(e.length for e in self.episodes)
        text = f"wrote {self.out}: {len(self.episodes)} episodes, {frames} frames at {self.fps} fps"
        if self.skipped_failed:
            text += f"; left out {len(self.skipped_failed)} labelled failed (--include-failed)"
        return text


def _robot_key(rec: LoadedRecording) -> str:
    robot = rec.metadata.get(META_ROBOT, {})
    return robot.get("description") or robot.get("model", "")


def episode_from_recording(rec: LoadedRecording, fps: int, label: EpisodeLabel | None) -> Episode:
    """Sample ``rec`` at ``fps`` (module docstring); InvalidInputError for a recording without
    ticks, shorter than two frames, or with non-finite values."""
    if not rec.ticks:
        raise InvalidInputError(f"{rec.path}: the recording has no ticks (nothing to learn from)")
    arrays = tick_arrays(rec.ticks)
    times = frame_times_ns(int(arrays.t_ns[0]), int(arrays.t_ns[-1]), fps)
    if len(times) < 2:
        raise InvalidInputError(
            f"{rec.path}: shorter than two frames at {fps} fps "
            f"({(arrays.t_ns[-1] - arrays.t_ns[0]) / 1e9:.3f} s)"
        )
    next_times = np.append(times[1:], times[-1])
    state = np.hstack(
        [
            sample(arrays, "q_rad", times),
            sample(arrays, "qd_rad_s", times),
            sample(arrays, "base_pose_world", times),
            sample(arrays, "wrench_ext_base", times),
        ]
    )
    action = np.hstack(
        [sample(arrays, "q_rad", next_times), sample(arrays, "base_twist_base", times)]
    )
    rates = sample(arrays, "qd_cmd_rad_s", times)
    vectors = {
        OBS_STATE: state.astype(np.float32),
        ACTION: action.astype(np.float32),
        ACTION_JOINT_RATES: rates.astype(np.float32),
    }
    for key, values in vectors.items():
        if not np.isfinite(values).all():
            raise InvalidInputError(
                f"{rec.path}: non-finite values in {key} (a sensor fault?); cut them out with "
                "`teachapp trim --start/--end` first"
            )
    session_task = rec.metadata.get(META_SESSION, {}).get("task", "")
    task = (label.task if label is not None else "") or session_task or UNSPECIFIED_TASK
    joint_names = tuple(rec.description().arm.joint_names)
    return Episode(
        recording=rec.path, task=task, label=label, joint_names=joint_names, vectors=vectors
    )


def _stats(values: NDArray[Any]) -> dict[str, list[float] | list[int]]:
    """lerobot's per-feature statistics over axis 0 (``compute_stats.get_feature_stats``:
    min, max, mean, std, count, and the quantiles q01…q99; here exact, not from histograms)."""
    data = np.asarray(values, dtype=np.float64)
    if data.ndim == 1:
        data = data[:, None]
    out: dict[str, list[float] | list[int]] = {
        "min": data.min(axis=0).tolist(),
        "max": data.max(axis=0).tolist(),
        "mean": data.mean(axis=0).tolist(),
        "std": data.std(axis=0).tolist(),
        "count": [int(data.shape[0])],
    }
    for q in DEFAULT_QUANTILES:
        out[f"q{round(q * 100):02d}"] = np.quantile(data, q, axis=0).tolist()
    return out


def _hf_features(features: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The ``datasets`` (4.x) feature description lerobot derives from ``features``
    (``get_hf_features_from_features``): a scalar ``Value`` for shape (1,), a ``List`` of fixed
    length for a vector."""
    out: dict[str, Any] = {}
    for key, ft in features.items():
        value = {"dtype": ft["dtype"], "_type": "Value"}
        out[key] = (
            value
            if ft["shape"] == [1]
            else {"feature": value, "length": ft["shape"][0], "_type": "List"}
        )
    return out


def _pandas_index_metadata(index: str, columns: dict[str, str]) -> bytes:
    """The ``pandas`` schema metadata that makes ``pandas.read_parquet`` restore ``index`` as
    the frame's index (as ``DataFrame.to_parquet`` writes it)."""
    import pyarrow as pa

    numpy_types = {"int64": "int64", "unicode": "object"}
    doc = {
        "index_columns": [index],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": name,
                "field_name": name,
                "pandas_type": kind,
                "numpy_type": numpy_types[kind],
                "metadata": None,
            }
            for name, kind in columns.items()
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.3.3",
    }
    return json.dumps(doc).encode()


def _write_dataset(
    root: Path, episodes: Sequence[Episode], fps: int, robot_type: str, repo_id: str
) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = feature_names(episodes[0].joint_names)
    features: dict[str, dict[str, Any]] = {
        key: {"dtype": "float32", "shape": [len(names[key])], "names": names[key]}
        for key in (OBS_STATE, ACTION, ACTION_JOINT_RATES)
    }
    features.update(DEFAULT_FEATURES)
    if any("/" in key for key in features):  # lerobot: feature names must not contain '/'
        raise AssertionError("a feature name contains '/'")

    tasks = list(dict.fromkeys(e.task for e in episodes))
    task_index = {t: i for i, t in enumerate(tasks)}

    columns: dict[str, list[Any]] = {key: [] for key in features}
    episode_rows: list[dict[str, Any]] = []
    start = 0
    for ep_index, ep in enumerate(episodes):
        n = ep.length
        per_ep: dict[str, NDArray[Any]] = dict(ep.vectors)
        frame_index = np.arange(n, dtype=np.int64)
        per_ep["timestamp"] = (frame_index / fps).astype(np.float32)
        per_ep["frame_index"] = frame_index
        per_ep["episode_index"] = np.full(n, ep_index, dtype=np.int64)
        per_ep["index"] = np.arange(start, start + n, dtype=np.int64)
        per_ep["task_index"] = np.full(n, task_index[ep.task], dtype=np.int64)
        for key in features:
            columns[key].append(per_ep[key])
        row: dict[str, Any] = {
            "episode_index": ep_index,
            "tasks": [ep.task],
            "length": n,
            "data/chunk_index": 0,
            "data/file_index": 0,
            "dataset_from_index": start,
            "dataset_to_index": start + n,
        }
        for key in features:
            for stat, value in _stats(per_ep[key]).items():
                row[f"stats/{key}/{stat}"] = value
        row["meta/episodes/chunk_index"] = 0
        row["meta/episodes/file_index"] = 0
        row["teachapp.recording"] = ep.recording.name
        row["teachapp.label"] = "unlabelled" if ep.label is None else ep.label.outcome
        episode_rows.append(row)
        start += n

    # data/chunk-000/file-000.parquet
    arrays = {}
    for key, ft in features.items():
        stacked = np.concatenate(columns[key])
        if ft["shape"] == [1]:
            arrays[key] = pa.array(stacked, type=pa.from_numpy_dtype(np.dtype(ft["dtype"])))
        else:
            width = ft["shape"][0]
            flat = pa.array(stacked.astype(np.float32).reshape(-1), type=pa.float32())
            arrays[key] = pa.FixedSizeListArray.from_arrays(flat, width)
    schema_meta = {b"huggingface": json.dumps({"info": {"features": _hf_features(features)}})}
    table = pa.table(arrays).replace_schema_metadata(schema_meta)
    data_path = root / DEFAULT_DATA_PATH.format(chunk_index=0, file_index=0)
    data_path.parent.mkdir(parents=True)
    pq.write_table(table, data_path, compression="snappy")

    # meta/episodes/chunk-000/file-000.parquet
    ep_table = pa.Table.from_pylist(episode_rows)
    ep_path = root / DEFAULT_EPISODES_PATH.format(chunk_index=0, file_index=0)
    ep_path.parent.mkdir(parents=True)
    pq.write_table(ep_table, ep_path, compression="snappy")

    # meta/tasks.parquet: task_index, indexed by task
    tasks_table = pa.table(
        {
            "task_index": pa.array(range(len(tasks)), type=pa.int64()),
            "task": pa.array(tasks, type=pa.string()),
        }
    ).replace_schema_metadata(
        {b"pandas": _pandas_index_metadata("task", {"task_index": "int64", "task": "unicode"})}
    )
    pq.write_table(tasks_table, root / TASKS_PATH)

    # meta/stats.json over every frame of the dataset
    stats = {key: _stats(np.concatenate(columns[key])) for key in features}
    (root / STATS_PATH).write_text(json.dumps(stats, indent=4) + "\n", encoding="utf-8")

    total_frames = start
    info = {
        "codebase_version": CODEBASE_VERSION,
        "fps": fps,
        "features": features,
        "total_episodes": len(episodes),
        "total_frames": total_frames,
        "total_tasks": len(tasks),
        "chunks_size": DEFAULT_CHUNK_SIZE,
        "data_files_size_in_mb": DEFAULT_DATA_FILE_SIZE_IN_MB,
        "video_files_size_in_mb": DEFAULT_VIDEO_FILE_SIZE_IN_MB,
        "data_path": DEFAULT_DATA_PATH,
        "video_path": None,
        "robot_type": robot_type,
        "splits": {"train": f"0:{len(episodes)}"},
    }
    (root / INFO_PATH).write_text(json.dumps(info, indent=4) + "\n", encoding="utf-8")
    (root / "README.md").write_text(_card(repo_id, episodes, fps, robot_type), encoding="utf-8")


def _card(repo_id: str, episodes: Sequence[Episode], fps: int, robot_type: str) -> str:
    lines = [
        "---",
        "tags: [LeRobot, teachapp, hand-guided]",
        "---",
        f"# {repo_id}",
        "",
        f"A LeRobot {CODEBASE_VERSION} dataset written by teachapp (layout of lerobot "
        f"{LEROBOT_VERSION}): {len(episodes)} hand-guided demonstrations of a {robot_type}, "
        f"{fps} fps, state only (no cameras: only state-based policies can train on it).",
        "",
        "| episode | recording | task | label |",
        "|---|---|---|---|",
    ]
    for i, ep in enumerate(episodes):
        label = "unlabelled" if ep.label is None else ep.label.outcome
        cells = (str(i), ep.recording.name, ep.task, label)
        lines.append(
            "| " + " | ".join(" ".join(c.split()).replace("|", "\\|") for c in cells) + " |"
        )
    return "\n".join(lines) + "\n"


def export_lerobot(
    recordings: Sequence[Path],
    out: Path,
    *,
    fps: int = DEFAULT_FPS,
    repo_id: str | None = None,
    include_failed: bool = False,
    progress: Callable[[str], None] | None = None,
) -> DatasetReport:
    """Write ``recordings`` as one LeRobot v3.0 dataset in the new folder ``out``.

    Every recording is read and checked before anything is written; the dataset is built in a
    temporary folder beside ``out`` and renamed to ``out`` at the end, so a failure leaves
    nothing. InvalidInputError (one line) for: ``out`` existing, no recording, a recording
    without ticks, recordings of different robots, a bad ``fps`` or ``repo_id``, or only
    failed episodes."""
    out = Path(out)
    say = progress or (lambda _text: None)
    if isinstance(fps, bool) or not isinstance(fps, int) or not 1 <= fps <= 1000:
        raise InvalidInputError(
            f"--fps must be a whole number of frames per second in 1…1000, not {fps}"
        )
    if repo_id is None:
        repo_id = f"local/{re.sub(r'[^A-Za-z0-9._-]', '_', out.name).strip('._-') or 'teachapp'}"
    if not REPO_ID.match(repo_id):
        raise InvalidInputError(
            f"--repo-id must be NAMESPACE/NAME (letters, digits, '.', '_', '-'), not {repo_id!r}"
        )
    if os.path.lexists(out):
        raise InvalidInputError(f"{out} exists; a dataset is written to a new folder only")
    if not recordings:
        raise InvalidInputError("no recording given")
    if len(set(map(os.path.abspath, recordings))) != len(recordings):
        raise InvalidInputError("a recording is given twice")
    episodes: list[Episode] = []
    skipped: list[Path] = []
    robot: tuple[str, Path] | None = None
    robot_type = ""
    for path in recordings:
        label = read_label(Path(path))
        if label is not None and not label.success and not include_failed:
            skipped.append(Path(path))
            say(f"{path}: labelled failed, left out (--include-failed keeps it)")
            continue
        say(f"reading {path} …")
        rec = load_recording(Path(path))
        key = _robot_key(rec)
        if robot is None:
            robot = (key, rec.path)
            robot_type = f"{rec.metadata.get(META_ROBOT, {}).get('model', 'arm')}_on_mir_base"
        elif key != robot[0]:
            raise InvalidInputError(
                f"{rec.path} was recorded with another robot than {robot[1]}; "
                "one dataset holds one robot"
            )
        episode = episode_from_recording(rec, fps, label)
        episodes.append(episode)
        say(f"  episode {len(episodes) - 1}: {episode.length} frames, task {episode.task!r}")
    if not episodes:
        raise InvalidInputError(
            "every recording is labelled failed; nothing to write (--include-failed keeps them)"
        )
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name[:40]}.", suffix=".partial", dir=out.parent))
    except OSError as exc:
        raise RecordingError(
            f"cannot create the dataset beside {out}: {exc.strerror or exc}"
        ) from None
    try:
        _write_dataset(tmp, episodes, fps, robot_type, repo_id)
        if os.path.lexists(out):
            raise InvalidInputError(f"{out} appeared while the dataset was written; kept it")
        os.rename(tmp, out)
    except OSError as exc:
        raise RecordingError(f"cannot write the dataset {out}: {exc.strerror or exc}") from None
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return DatasetReport(out=out, episodes=episodes, skipped_failed=skipped, fps=fps)
