"""Crash safety: a recorder killed with SIGKILL loses at most the last second; recover() and
``teachapp recover`` turn what is left into a finished file."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from teachapp.control.params import ControllerParams
from teachapp.errors import RecordingError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.metadata import META_SUMMARY
from teachapp.recording.paths import find_leftover_parts
from teachapp.recording.reader import load_recording
from teachapp.recording.recover import recover
from teachapp.recording.synthetic import synthetic_tick, synthetic_waypoint
from teachapp.recording.writer import DemoRecorder

DESC = RobotDescription.named("chimera-ur10")

RECORDER_SCRIPT = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    import numpy as np
    from teachapp.control.params import ControllerParams
    from teachapp.kinematics.mobile_manipulator import RobotDescription
    from teachapp.recording.records import EventLevel, EventRecord
    from teachapp.recording.synthetic import synthetic_tick
    from teachapp.recording.writer import DemoRecorder

    rec = DemoRecorder.create(Path(sys.argv[1]), description=RobotDescription.named(),
                              params=ControllerParams(), task="killed")
    period_s = 0.002  # 500 Hz, in real time
    start = time.monotonic()
    i = 0
    print("ready", flush=True)
    while True:
        tick = synthetic_tick(i)
        tick.t_ns = time.time_ns()  # wall clock, so the parent can compare with its kill time
        tick.q_rad[0] = float(i)  # a counter: gaps would show
        rec.log_tick(tick)
        if i % 100 == 0:
            rec.log_event(EventRecord(tick.t_ns, EventLevel.INFO, "mode", f"event {i // 100}"))
        i += 1
        delay = start + i * period_s - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    """
)


def test_sigkill_loses_at_most_the_last_second(tmp_path: Path) -> None:
    """A subprocess recording at 500 Hz in real time is SIGKILLed after ~3 s; the recovered
    file holds every tick and event logged more than one second before the kill, gap-free."""
    script = tmp_path / "recorder.py"
    script.write_text(RECORDER_SCRIPT)
    target = tmp_path / "killed.mcap"
    proc = subprocess.Popen(
        [sys.executable, str(script), str(target)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(3.0)
        kill_ns = time.time_ns()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    part = tmp_path / "killed.mcap.part"
    assert part.exists() and not target.exists()
    assert find_leftover_parts(tmp_path) == [part]
    with pytest.raises(RecordingError, match="recover"):
        load_recording(part)
    recovered = recover(part)
    assert recovered == target and not part.exists()
    rec = load_recording(recovered)
    counters = [int(t.q_rad[0]) for t in rec.ticks]
    assert counters == list(range(len(counters))), "ticks must be gap-free from the start"
    assert rec.ticks[-1].t_ns >= kill_ns - 1_000_000_000, "lost more than the last second"
    events = [e for e in rec.events if e.kind == "mode"]
    assert [e.text for e in events] == [f"event {k}" for k in range(len(events))]
    assert events[-1].t_ns >= kill_ns - 1_000_000_000 - 200_000_000  # one event per 0.2 s
    assert rec.metadata[META_SUMMARY]["recovered"] == "true"
    assert rec.metadata[META_SUMMARY]["clean_close"] == "false"
    assert "shoulder_pan_joint" in rec.urdf and rec.metadata["teachapp.session"]["task"] == "killed"


def _finished(tmp_path: Path, n: int = 2000) -> Path:
    with DemoRecorder.create(
        tmp_path / "full.mcap",
        description=DESC,
        params=ControllerParams(),
        fsync=False,
        chunk_bytes=16 * 1024,  # many small chunks, as the real-time writer makes
    ) as rec:
        for i in range(n):
            rec.log_tick(synthetic_tick(i))
            if i % 400 == 0:
                rec.log_waypoint(synthetic_waypoint(i // 400, synthetic_tick(i).t_ns))
    return rec.path


@pytest.mark.parametrize("fraction", [0.3, 0.6, 0.95])
def test_truncated_file_recovers_a_prefix(tmp_path: Path, fraction: float) -> None:
    """Cutting a finished file anywhere: load refuses it (clearly), recover() gives a finished
    file whose ticks are exactly a prefix of the originals; the truncated file is kept."""
    original = load_recording(_finished(tmp_path))
    data = (tmp_path / "full.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    with pytest.raises(RecordingError, match="truncated"):
        load_recording(cut)
    partial = load_recording(cut, allow_truncated=True)
    assert not partial.complete
    out = recover(cut)
    assert out.name == "cut.recovered.mcap" and cut.exists()
    rec = load_recording(out)
    assert len(rec.ticks) == len(partial.ticks)
    for got, want in zip(rec.ticks, original.ticks, strict=False):
        assert got.t_ns == want.t_ns and np.array_equal(got.q_rad, want.q_rad)
    assert len(rec.ticks) < len(original.ticks)


def test_recover_never_overwrites(tmp_path: Path) -> None:
    """Recovering NAME.mcap.part when NAME.mcap exists writes NAME-1.mcap, not over NAME.mcap."""
    full = _finished(tmp_path, 300)
    part = tmp_path / "full.mcap.part"
    part.write_bytes(full.read_bytes()[:-100])
    out = recover(part)
    assert out == tmp_path / "full-1.mcap"
    assert 0 < len(load_recording(out).ticks) <= 300
    assert load_recording(full).ticks  # untouched


def test_cli_recover_writes_a_bag_directory(tmp_path: Path) -> None:
    """`teachapp recover X.part --rosbag2` gives X.mcap plus a metadata.yaml that rosbags'
    bag-directory reader accepts; a second metadata.yaml is refused, not overwritten."""
    from rosbags.rosbag2 import Reader as BagReader

    from teachapp.cli.main import main
    from teachapp.recording.rosbag2 import write_rosbag2_metadata

    full = _finished(tmp_path, 500)
    bag = tmp_path / "bag"
    bag.mkdir()
    part = bag / "demo.mcap.part"
    part.write_bytes(full.read_bytes()[:-50])
    assert main(["recover", str(part), "--rosbag2"]) == 0
    out = bag / "demo.mcap"
    assert out.exists() and (bag / "metadata.yaml").exists()
    with BagReader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts["/teach/state"] == len(load_recording(out).ticks) > 0
    before = (bag / "metadata.yaml").read_text()
    with pytest.raises(RecordingError, match="exists"):
        write_rosbag2_metadata(out)
    assert (bag / "metadata.yaml").read_text() == before
    assert main(["recover", str(tmp_path / "nothing.mcap.part")]) == 2


def test_normal_exit_without_close_finishes_the_file(tmp_path: Path) -> None:
    """A program that ends (normally, or by an exception) without close() still leaves a
    finished NAME.mcap holding every tick it logged."""
    script = tmp_path / "forgetful.py"
    script.write_text(
        textwrap.dedent(
            """
            import sys
            from pathlib import Path
            from teachapp.control.params import ControllerParams
            from teachapp.kinematics.mobile_manipulator import RobotDescription
            from teachapp.recording.synthetic import synthetic_tick
            from teachapp.recording.writer import DemoRecorder

            rec = DemoRecorder.create(Path(sys.argv[1]), description=RobotDescription.named(),
                                      params=ControllerParams(), blocking=True)
            for i in range(700):
                rec.log_tick(synthetic_tick(i))
            raise RuntimeError("the app crashed with an exception, not a kill")
            """
        )
    )
    target = tmp_path / "forgot.mcap"
    result = subprocess.run(
        [sys.executable, str(script), str(target)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 1 and "RuntimeError" in result.stderr
    assert target.exists() and not (tmp_path / "forgot.mcap.part").exists()
    assert len(load_recording(target).ticks) == 700
