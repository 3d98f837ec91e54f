"""Episode labels (a sidecar beside the recording), trimming the idle time off a recording (a
new file), and the dense trajectory export (CSV, parquet)."""

from __future__ import annotations

import csv
import hashlib
import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from teachapp.cli.main import main
from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.label import label_path_of, read_label
from teachapp.recording.metadata import META_PARAMS, META_ROBOT, META_SESSION
from teachapp.recording.reader import load_recording
from teachapp.recording.records import EventLevel, EventRecord, TickRecord
from teachapp.recording.synthetic import synthetic_tick, synthetic_waypoint
from teachapp.recording.writer import DemoRecorder

PERIOD_NS = 2_000_000
T0_NS = 3_000_000_000
ACTIVE_FROM, ACTIVE_TO = 600, 1400  # ticks: idle 1.2 s before, 1.2 s after (2000 ticks)


def _tick(i: int) -> TickRecord:
    """Idle (no force, nothing moves, sensor noise below the thresholds) outside
    [ACTIVE_FROM, ACTIVE_TO), a push and motion inside."""
    t_ns = T0_NS + i * PERIOD_NS
    tick = TickRecord(t_ns=t_ns)
    tick.q_rad = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0]) + 1e-4 * i
    tick.wrench_ext_base = np.array([0.4 * np.sin(i), 0.3, -0.2, 0.01, 0.0, 0.0])  # noise
    if ACTIVE_FROM <= i < ACTIVE_TO:
        tick.wrench_ext_base = np.array([12.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        tick.qd_rad_s = np.full(6, 0.2)
        tick.base_twist_base = np.array([0.05, 0.0])
    return tick


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("trim")
    with DemoRecorder.create(
        d / "demo.mcap",
        description=RobotDescription.named("ur10"),
        params=ControllerParams(),
        fsync=False,
        blocking=True,
        task="glue the seam",
        note="take 3",
    ) as rec:
        for i in range(2000):
            tick = _tick(i)
            rec.log_tick(tick)
            if i in (100, 800, 1000, 1200):  # the first one while still idle
                rec.log_waypoint(synthetic_waypoint((100, 800, 1000, 1200).index(i), tick.t_ns))
            if i == 1100:
                rec.log_event(
                    EventRecord(
                        tick.t_ns, EventLevel.INFO, "waypoint_removed", "waypoint 2 removed", 2
                    )
                )
            if i == 1900:
                rec.log_event(EventRecord(tick.t_ns, EventLevel.WARN, "guard", "late event"))
    return rec.path


# ----------------------------------------------------------------- labels


def test_label_is_a_sidecar_that_info_shows_and_the_recording_is_untouched(
    demo: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rec = tmp_path / "take.mcap"
    rec.write_bytes(demo.read_bytes())
    sha = _sha(rec)
    assert read_label(rec) is None
    argv = ["label", str(rec), "--failure", "--task", "glue", "--note", "missed the seam"]
    assert main(argv) == 0
    assert label_path_of(rec) == tmp_path / "take.label.json"
    label = read_label(rec)
    assert label is not None and not label.success
    assert (label.task, label.note, label.recording) == ("glue", "missed the seam", "take.mcap")
    assert _sha(rec) == sha
    capsys.readouterr()
    assert main(["info", str(rec)]) == 0
    out = capsys.readouterr().out
    assert "label      failure  task: glue" in out and "missed the seam" in out
    assert main(["label", str(rec), "--success"]) == 0  # labelling again replaces the label
    capsys.readouterr()
    assert main(["info", str(rec), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["label"]["success"] is True and doc["label"]["version"] == 1
    assert _sha(rec) == sha


def test_label_refuses_both_or_neither_and_a_corrupt_sidecar(
    demo: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rec = tmp_path / "take.mcap"
    rec.write_bytes(demo.read_bytes())
    for flags in ([], ["--success", "--failure"]):
        assert main(["label", str(rec), *flags]) == 2
    assert not label_path_of(rec).exists()
    label_path_of(rec).write_text('{"version": 9}')
    capsys.readouterr()
    assert main(["info", str(rec)]) == 2
    err = capsys.readouterr().err
    assert "not a valid label" in err and "Traceback" not in err


# ----------------------------------------------------------------- trim


def test_trim_drops_the_idle_start_and_end_and_keeps_everything_else(
    demo: Path, tmp_path: Path
) -> None:
    sha = _sha(demo)
    out = tmp_path / "trimmed.mcap"
    assert main(["trim", str(demo), "--out", str(out)]) == 0
    assert _sha(demo) == sha  # the source is only read
    src, got = load_recording(demo), load_recording(out)
    margin = 0.25  # documented margin [s]
    first_s = (got.ticks[0].t_ns - T0_NS) / 1e9
    last_s = (got.ticks[-1].t_ns - T0_NS) / 1e9
    assert first_s == pytest.approx(ACTIVE_FROM * 0.002 - margin, abs=0.0021)
    assert last_s == pytest.approx((ACTIVE_TO - 1) * 0.002 + margin, abs=0.0021)
    # the kept ticks are the source's, unchanged
    by_t = {t.t_ns: t for t in src.ticks}
    for tick in got.ticks[::97]:
        assert np.array_equal(tick.q_rad, by_t[tick.t_ns].q_rad)
        assert np.array_equal(tick.wrench_ext_base, by_t[tick.t_ns].wrench_ext_base)
    # every waypoint and event is kept; the ones outside the window sit at its edge
    assert [w.index for w in got.waypoints] == [w.index for w in src.waypoints]
    assert [w.label for w in got.waypoints] == [w.label for w in src.waypoints]
    assert got.waypoints[0].t_ns == got.ticks[0].t_ns  # marked while idle: moved to the start
    assert [w.t_ns for w in got.waypoints[1:]] == [w.t_ns for w in src.waypoints[1:]]
    assert [w.index for w in got.standing_waypoints()] == [0, 1, 3]
    assert [(e.kind, e.text) for e in got.events if e.kind in ("guard", "waypoint_removed")] == [
        ("waypoint_removed", "waypoint 2 removed"),
        ("guard", "late event"),
    ]
    late = next(e for e in got.events if e.kind == "guard")
    assert late.t_ns == got.ticks[-1].t_ns
    # the metadata as it was, and what the trim did
    for name in (META_SESSION, META_ROBOT, META_PARAMS):
        assert got.metadata[name] == src.metadata[name]
    trim = got.metadata["teachapp.trim"]
    assert trim["source"] == "demo.mcap" and float(trim["idle_force_n"]) > 0.4


def test_trim_with_explicit_times_and_its_refusals(
    demo: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "part.mcap"
    assert main(["trim", str(demo), "--out", str(out), "--start", "0.5", "--end", "1.0"]) == 0
    got = load_recording(out)
    assert (got.ticks[0].t_ns - T0_NS) / 1e9 == pytest.approx(0.5)
    assert (got.ticks[-1].t_ns - T0_NS) / 1e9 == pytest.approx(1.0)
    sha = _sha(out)
    for argv in (
        ["trim", str(demo), "--out", str(out)],  # exists: never overwritten
        ["trim", str(demo), "--out", str(demo)],  # in place: never
        ["trim", str(demo), "--out", str(tmp_path / "e.mcap"), "--start", "2", "--end", "1"],
        ["trim", str(demo), "--out", str(tmp_path / "n.mcap"), "--start", "nan"],
    ):
        capsys.readouterr()
        assert main(argv) == 2, argv
        assert "Traceback" not in capsys.readouterr().err
    assert _sha(out) == sha and not (tmp_path / "e.mcap").exists()
    # a recording that is idle from start to end
    with DemoRecorder.create(
        tmp_path / "idle.mcap",
        description=RobotDescription.named("ur10"),
        params=ControllerParams(),
        fsync=False,
        blocking=True,
    ) as rec:
        for i in range(300):
            rec.log_tick(TickRecord(t_ns=T0_NS + i * PERIOD_NS))
    capsys.readouterr()
    assert main(["trim", str(rec.path), "--out", str(tmp_path / "i.mcap")]) == 2
    assert "idle" in capsys.readouterr().err


# ----------------------------------------------------------------- trajectory


def test_trajectory_csv_is_every_tick_and_parquet_resamples(demo: Path, tmp_path: Path) -> None:
    ticks = load_recording(demo).ticks
    out = tmp_path / "t.csv"
    assert main(["export", str(demo), "--format", "trajectory", "--out", str(out)]) == 0
    with out.open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(ticks)
    for k in (0, 700, len(ticks) - 1):
        row, tick = rows[k], ticks[k]
        assert int(row["t_ns"]) == tick.t_ns
        assert float(row["time_s"]) == pytest.approx((tick.t_ns - ticks[0].t_ns) / 1e9)
        assert [float(row[f"actual_q_{j}"]) for j in range(6)] == tick.q_rad.tolist()
        assert [float(row[f"actual_qd_{j}"]) for j in range(6)] == tick.qd_rad_s.tolist()
        assert float(row["base_v_m_s"]) == tick.base_twist_base[0]
    pq_out = tmp_path / "t.parquet"
    argv = ["export", str(demo), "--format", "trajectory", "--out", str(pq_out), "--rate", "100"]
    assert main(argv) == 0
    table = pq.read_table(pq_out).to_pydict()
    assert len(table["t_ns"]) == (len(ticks) - 1) // 5 + 1  # 100 Hz of 500 Hz ticks
    assert np.allclose(np.diff(table["time_s"]), 0.01)
    for k in (0, 150, len(table["t_ns"]) - 1):  # every 10 ms falls on a tick
        tick = ticks[5 * k]
        assert table["t_ns"][k] == tick.t_ns
        assert np.allclose([table[f"actual_q_{j}"][k] for j in range(6)], tick.q_rad)
    assert main(argv) == 2  # exists: not overwritten without --force


def test_synthetic_ticks_survive_a_trim_window_by_hand(tmp_path: Path) -> None:
    """Every field of a tick (synthetic: all distinct) is copied by trim, not just the few
    the idle rule reads."""
    with DemoRecorder.create(
        tmp_path / "s.mcap",
        description=RobotDescription.named(),
        params=ControllerParams(),
        fsync=False,
        blocking=True,
    ) as rec:
        for i in range(400):
            rec.log_tick(synthetic_tick(i))
    out = tmp_path / "s-trim.mcap"
    assert main(["trim", str(rec.path), "--out", str(out), "--start", "0.2", "--end", "0.6"]) == 0
    src = {t.t_ns: t for t in load_recording(rec.path).ticks}
    got = load_recording(out).ticks
    assert len(got) == 201
    for tick in got[::50]:
        want = src[tick.t_ns]
        for name in ("q_rad", "qd_cmd_rad_s", "tcp_position_world_m", "wrench_wrist_base"):
            assert np.array_equal(getattr(tick, name), getattr(want, name)), name
        assert (tick.mode, tick.fault, tick.det_j) == (want.mode, want.fault, want.det_j)
