"""Round trip: every tick, event and waypoint written to a recording reads back equal."""

from __future__ import annotations

import json
import math
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.metadata import META_PARAMS, META_ROBOT, META_SESSION
from teachapp.recording.reader import load_recording
from teachapp.recording.records import EventLevel, EventRecord, TickRecord
from teachapp.recording.synthetic import synthetic_tick, synthetic_waypoint
from teachapp.recording.writer import DemoRecorder

DESC = RobotDescription.named("chimera-ur10")


def _equal(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a, float), np.asarray(b, float), equal_nan=True)
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def assert_records_equal(got: object, want: object) -> None:
    for f in fields(want):  # type: ignore[arg-type]
        a, b = getattr(got, f.name), getattr(want, f.name)
        assert _equal(a, b), f"{f.name}: read {a!r}, wrote {b!r}"


def _record(path: Path, ticks, events=(), waypoints=(), **kw) -> Path:
    with DemoRecorder.create(
        path, description=DESC, params=ControllerParams(), fsync=False, **kw
    ) as rec:
        for tick in ticks:
            rec.log_tick(tick)
        for e in events:
            rec.log_event(e)
        for w in waypoints:
            rec.log_waypoint(w)
    return rec.path


def test_synthetic_demo_round_trips(tmp_path: Path) -> None:
    """Every field of 1500 ticks, every event and waypoint, and the metadata read back equal."""
    ticks = [synthetic_tick(i) for i in range(1500)]
    events = [
        EventRecord(10_000_000 * i, EventLevel.WARN, "guard", f"guard ü {i}") for i in range(5)
    ]
    waypoints = [synthetic_waypoint(i, 1_000_000_000 + i) for i in range(3)]
    path = _record(tmp_path / "demo.mcap", ticks, events, waypoints, task="pick", note="shelf 3")
    assert path == tmp_path / "demo.mcap" and not (tmp_path / "demo.mcap.part").exists()
    rec = load_recording(path)
    assert len(rec.ticks) == len(ticks)
    for got, want in zip(rec.ticks, ticks, strict=True):
        assert_records_equal(got, want)
    ours = [e for e in rec.events if e.kind != "recording"]
    assert len(ours) == len(events)
    for got_e, want_e in zip(ours, events, strict=True):
        assert_records_equal(got_e, want_e)
    assert [e.kind for e in rec.events].count("recording") == 2  # start and stop
    for got_w, want_w in zip(rec.waypoints, waypoints, strict=True):
        assert_records_equal(got_w, want_w)
    session = rec.metadata[META_SESSION]
    assert session["task"] == "pick" and session["note"] == "shelf 3"
    assert rec.description() == DESC
    assert json.loads(rec.metadata[META_PARAMS]["params"]) == json.loads(
        ControllerParams().model_dump_json()
    )
    assert json.loads(rec.metadata[META_ROBOT]["dh_d_m"]) == list(DESC.arm.d_m)
    assert "shoulder_pan_joint" in rec.urdf


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
maybe_nan = st.one_of(finite, st.just(float("nan")))


def _vec(n: int, elements: st.SearchStrategy[float] = finite) -> st.SearchStrategy[np.ndarray]:
    return st.lists(elements, min_size=n, max_size=n).map(np.array)


@st.composite
def ticks(draw: st.DrawFn) -> TickRecord:
    kwargs: dict[str, object] = {"t_ns": draw(st.integers(0, (2**31 - 1) * 10**9))}
    for f in fields(TickRecord):
        if f.name == "t_ns":
            continue
        default = TickRecord(0).__getattribute__(f.name)
        if isinstance(default, np.ndarray):
            kwargs[f.name] = draw(_vec(default.shape[0], maybe_nan))
        elif isinstance(default, bool):
            kwargs[f.name] = draw(st.booleans())
        elif isinstance(default, float):
            kwargs[f.name] = draw(maybe_nan)
        elif isinstance(default, str):
            kwargs[f.name] = draw(st.text(max_size=20))
    return TickRecord(**kwargs)  # type: ignore[arg-type]


@settings(max_examples=15, deadline=None)
@given(
    tick_list=st.lists(ticks(), min_size=1, max_size=8, unique_by=lambda t: t.t_ns),
    labels=st.lists(st.text(max_size=30), max_size=3),
    texts=st.lists(st.text(max_size=50), max_size=3),
)
def test_arbitrary_records_round_trip(
    tmp_path_factory: pytest.TempPathFactory,
    tick_list: list[TickRecord],
    labels: list[str],
    texts: list[str],
) -> None:
    """Any finite or NaN value, any text (unicode) and any time ≥ 0 survives a round trip."""
    tick_list.sort(key=lambda t: t.t_ns)
    waypoints = [synthetic_waypoint(i, 5 + i) for i in range(len(labels))]
    for w, label in zip(waypoints, labels, strict=True):
        w.label = label
    events = [EventRecord(7 + i, EventLevel.ERROR, f"k{i}", t) for i, t in enumerate(texts)]
    path = _record(tmp_path_factory.mktemp("rt") / "x.mcap", tick_list, events, waypoints)
    rec = load_recording(path)
    assert len(rec.ticks) == len(tick_list)
    for got, want in zip(rec.ticks, tick_list, strict=True):
        assert_records_equal(got, want)
    for got_w, want_w in zip(rec.waypoints, waypoints, strict=True):
        assert_records_equal(got_w, want_w)
    ours = [e for e in rec.events if e.kind != "recording"]
    assert [(e.kind, e.text, e.level, e.t_ns) for e in ours] == [
        (e.kind, e.text, e.level, e.t_ns) for e in events
    ]


def test_lower_rate_keeps_events_and_waypoints(tmp_path: Path) -> None:
    """rate_hz=100 of a 500 Hz stream keeps one tick in five, but every event and waypoint."""
    ticks_500 = [synthetic_tick(i) for i in range(1000)]  # 2 s
    events = [
        EventRecord(t.t_ns, EventLevel.INFO, "mode", str(i)) for i, t in enumerate(ticks_500[:50])
    ]
    waypoints = [synthetic_waypoint(i, ticks_500[i].t_ns) for i in range(7)]
    path = _record(tmp_path / "slow.mcap", ticks_500, events, waypoints, rate_hz=100.0)
    rec = load_recording(path)
    assert len(rec.ticks) == 200
    kept = {t.t_ns for t in rec.ticks}
    assert kept == {t.t_ns for t in ticks_500[::5]}
    assert len([e for e in rec.events if e.kind == "mode"]) == 50
    assert len(rec.waypoints) == 7


def test_never_overwrites(tmp_path: Path) -> None:
    """create() refuses an existing NAME.mcap or NAME.mcap.part and leaves it untouched."""
    existing = tmp_path / "a.mcap"
    existing.write_bytes(b"keep me")
    (tmp_path / "b.mcap.part").write_bytes(b"keep me too")
    from teachapp.errors import RecordingError

    for name in ("a.mcap", "b.mcap", "b"):
        with pytest.raises(RecordingError, match="never overwrites"):
            DemoRecorder.create(tmp_path / name, description=DESC, params=ControllerParams())
    assert existing.read_bytes() == b"keep me"
    assert (tmp_path / "b.mcap.part").read_bytes() == b"keep me too"


def test_final_name_taken_during_recording_gets_a_new_name(tmp_path: Path) -> None:
    """If NAME.mcap appears while recording, close() keeps it and writes NAME-1.mcap."""
    rec = DemoRecorder.create(
        tmp_path / "c.mcap", description=DESC, params=ControllerParams(), fsync=False
    )
    rec.log_tick(synthetic_tick(0))
    (tmp_path / "c.mcap").write_bytes(b"someone else's")
    path = rec.close()
    assert path == tmp_path / "c-1.mcap"
    assert (tmp_path / "c.mcap").read_bytes() == b"someone else's"
    assert len(load_recording(path).ticks) == 1
    assert rec.close() == path  # idempotent


def test_full_queue_drops_and_reports(tmp_path: Path) -> None:
    """With a queue of 10 ticks, a burst drops ticks without blocking and logs 'queue_full'."""
    rec = DemoRecorder.create(
        tmp_path / "q.mcap",
        description=DESC,
        params=ControllerParams(),
        fsync=False,
        queue_ticks=10,
        blocking=False,
    )
    for i in range(3000):  # far faster than the writer thread encodes
        rec.log_tick(synthetic_tick(i))
    dropped = rec.dropped_ticks
    path = rec.close()
    loaded = load_recording(path)
    assert dropped > 0
    assert len(loaded.ticks) == 3000 - dropped
    reported = [e for e in loaded.events if e.kind == "queue_full"]
    assert reported and sum(int(e.text.split(": ")[1].split()[0]) for e in reported) == dropped


def test_unencodable_records_are_skipped_and_reported(tmp_path: Path) -> None:
    """A tick with a wrong-sized array or an out-of-range time is skipped, reported once as an
    error event, and the rest of the recording is intact."""
    good = [synthetic_tick(i) for i in range(10)]
    bad_shape = synthetic_tick(10)
    bad_shape.q_rad = np.zeros(5)
    bad_time = synthetic_tick(11)
    bad_time.t_ns = 2**62
    path = _record(tmp_path / "bad.mcap", [*good[:5], bad_shape, bad_time, bad_shape, *good[5:]])
    rec = load_recording(path)
    assert [t.t_ns for t in rec.ticks] == [t.t_ns for t in good]
    errors = [e for e in rec.events if e.level == EventLevel.ERROR]
    assert len(errors) == 2 and all("cannot be encoded" in e.text for e in errors)


def test_info_index_reader_agrees_with_a_full_decode(tmp_path: Path) -> None:
    """`info` (message indexes, sparse chunks only) lists the same events and waypoints as a
    full decode of the file, across many chunks."""
    from teachapp.recording.info import recording_info

    ticks_list = [synthetic_tick(i) for i in range(3000)]
    events = [
        EventRecord(t.t_ns, EventLevel.INFO, "mode", f"e{i}")
        for i, t in enumerate(ticks_list[::97])
    ]
    waypoints = [synthetic_waypoint(i, t.t_ns) for i, t in enumerate(ticks_list[::400])]
    path = _record(tmp_path / "idx.mcap", ticks_list, events, waypoints, chunk_bytes=16 * 1024)
    full = load_recording(path)
    info = recording_info(path)
    assert [(e.t_ns, e.kind, e.text) for e in info.events] == [
        (e.t_ns, e.kind, e.text) for e in full.events
    ]
    assert len(info.waypoints) == len(full.waypoints) == len(waypoints)
    for a, b in zip(info.waypoints, full.waypoints, strict=True):
        assert_records_equal(a, b)
    assert info.modes_visited == ["ur", "pull", "push"]


def test_auto_blocking_follows_the_clock(tmp_path: Path) -> None:
    """blocking=None: a producer whose control clock runs far faster than the wall clock (a
    headless simulation) waits for room and loses nothing; one paced in real time (500 Hz)
    with a one-tick queue drops instead of waiting."""
    import time

    fast = DemoRecorder.create(
        tmp_path / "fast.mcap",
        description=DESC,
        params=ControllerParams(),
        fsync=False,
        queue_ticks=5,
    )
    start = time.monotonic()
    i = 0
    while time.monotonic() - start < 0.6:  # well over 0.2 s of wall time
        fast.log_tick(synthetic_tick(i, period_ns=20_000_000))  # 20 ms of control clock a tick
        i += 1
    assert fast.dropped_ticks == 0
    assert len(load_recording(fast.close()).ticks) == i

    paced = DemoRecorder.create(
        tmp_path / "paced.mcap",
        description=DESC,
        params=ControllerParams(),
        fsync=False,
        queue_ticks=1,
    )
    start = time.monotonic()
    for k in range(200):
        paced.log_tick(synthetic_tick(k))
        delay = start + (k + 1) * 0.002 - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    paced.close()
    assert paced.dropped_ticks > 0
