"""Fault injection through the real control loop: SimulatedChimera wrapped by
FaultInjectingBackend, ControlLoop with the SafetySupervisor, a pulling operator.

Oracles: the fault schedule itself (which ticks are corrupted, counted independently from the
wrapper's log of the true clock), the configured stale count and settling time, and the audit
of every command that reached the simulator (taken outside the supervisor).
"""

from __future__ import annotations

import errno
import math
import time

import numpy as np
import pytest

from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.records import EventRecord, TickRecord, WaypointRecord
from teachapp.robot.backend import RobotCommand
from teachapp.robot.sim import SimulatedChimera, start_pose_behind
from teachapp.runtime.loop import ControlLoop
from teachapp.safety.config import SafetyConfig
from teachapp.safety.faults import Fault, FaultInjectingBackend, random_schedule
from teachapp.safety.supervisor import SafetySupervisor

DESC = RobotDescription.named()
CFG = SafetyConfig()
SETTLE_TICKS = math.ceil(CFG.settle_s * 500.0 - 1e-9)  # 100 at 500 Hz


class UpwardPull:
    """25 N up (after 0.05 s): the arm keeps moving, so a zero command is visible."""

    def wrench_world(self, t_s: float, p_tcp_world_m, R_world_tcp) -> np.ndarray:
        return np.array([0.0, 0.0, 25.0, 0.0, 0.0, 0.0]) if t_s > 0.05 else np.zeros(6)


class Events:
    def __init__(self) -> None:
        self.events: list[EventRecord] = []

    def log_tick(self, tick: TickRecord) -> None:
        pass

    def log_event(self, event: EventRecord) -> None:
        self.events.append(event)

    def log_waypoint(self, waypoint: WaypointRecord) -> None:
        pass


def _is_zero(cmd: RobotCommand | None) -> bool:
    assert cmd is not None
    return bool(
        np.all(np.asarray(cmd.qd_rad_s) == 0.0)
        and cmd.base_v_m_s == 0.0
        and cmd.base_omega_rad_s == 0.0
    )


def _run(faults: list[Fault], seconds: float, supervised: bool = True):
    sim = SimulatedChimera(DESC, q0_rad=start_pose_behind(DESC))
    sim.set_operator(UpwardPull())
    backend = FaultInjectingBackend(sim, faults)
    sink = Events()
    supervisor = SafetySupervisor(DESC, CFG, sim.period_s) if supervised else None
    loop = ControlLoop(DESC, ControllerParams(), backend, sinks=[sink], supervisor=supervisor)
    loop.start()
    zero, ticks = [], []
    for _ in range(round(seconds / sim.period_s)):
        ticks.append(loop.tick())
        zero.append(_is_zero(backend.last_command))
    return backend, np.array(zero), ticks, sink.events


def _safety_events(events: list[EventRecord]) -> list[str]:
    return [e.kind for e in events if e.kind in ("fault", "fault_cleared") and "safety" in e.text]


def _fault_ticks(backend: FaultInjectingBackend, kind: str) -> np.ndarray:
    return np.array([kind in a for a in backend.log.active])


@pytest.mark.parametrize("kind", ["nan", "inf", "spike", "nan_joint"])
def test_corrupt_sample_stops_in_its_own_tick(kind: str) -> None:
    """A 20 ms burst of corrupt samples while moving: every corrupt tick sends an exact zero to
    the simulator, nothing non-finite reaches it, no protective stop; control resumes exactly
    SETTLE_TICKS valid ticks after the burst; one fault and one fault_cleared event."""
    backend, zero, ticks, events = _run([Fault(kind, 1.0, 0.02)], 2.0)  # type: ignore[arg-type]
    bad = _fault_ticks(backend, kind)
    assert bad.sum() == 10
    assert zero[bad].all()
    assert not zero[np.flatnonzero(bad)[0] - 1], "the robot was not moving before the fault"
    last_bad = int(np.flatnonzero(bad)[-1])
    after = zero[last_bad + 1 :]
    assert after[: SETTLE_TICKS - 1].all() and not after[SETTLE_TICKS - 1]
    assert backend.nonfinite_sent == 0
    assert not any(t.protective_stop for t in ticks)
    assert _safety_events(events) == ["fault", "fault_cleared"]


def _unchanged_run_lengths(values: list[int]) -> list[int]:
    """For each read: for how many reads in a row the value has not increased (0 = fresh)."""
    out, run = [], 0
    for i, v in enumerate(values):
        run = run + 1 if i > 0 and v <= values[i - 1] else 0
        out.append(run)
    return out


def test_sensor_dropout_stops_after_the_stale_count() -> None:
    """FT samples stop for 50 ms: the command stays live while the sample is at most 3 ticks
    old and is zero from the 4th repeated tick to the end of the dropout, then for the settling
    time (sequence numbers counted independently from the wrapper)."""
    backend, zero, ticks, events = _run([Fault("dropout", 1.0, 0.05)], 2.0)
    drop = _fault_ticks(backend, "dropout")
    first = int(np.flatnonzero(drop)[0])
    n = int(drop.sum())
    assert n == 25
    # During the dropout the held sample is k ticks old at its k-th tick (k = 1..n).
    for k in range(1, n + 1):
        assert zero[first + k - 1] == (k > CFG.stale_ticks), f"dropout tick {k}"
    after = zero[first + n :]
    assert after[: SETTLE_TICKS - 1].all() and not after[SETTLE_TICKS - 1]
    assert [t.fault for t in ticks[first + CFG.stale_ticks : first + n]] == ["stale_sensor"] * (
        n - CFG.stale_ticks
    )
    assert _safety_events(events) == ["fault", "fault_cleared"]


def test_frozen_clock_stops_after_the_stale_count() -> None:
    """The robot clock freezes for 0.1 s: zero exactly on the reads whose clock has not advanced
    for more than 3 reads (counted here from the clock values the loop saw)."""
    _, zero, ticks, _ = _run([Fault("frozen_clock", 1.0, 0.1)], 1.6)
    seen = [t.t_ns for t in ticks]
    runs = _unchanged_run_lengths(seen)
    frozen = np.array([r > CFG.stale_ticks for r in runs])
    assert frozen.sum() > 0
    assert zero[frozen].all()
    first_bad = int(np.flatnonzero(frozen)[0])
    assert not zero[first_bad - 1]


def test_without_supervisor_a_nan_burst_reaches_the_robot() -> None:
    """Control for the tests above: the same NaN burst with no supervisor sends non-finite
    commands to the simulator, which raises its protective stop."""
    backend, _, ticks, _ = _run([Fault("nan", 1.0, 0.02)], 1.2, supervised=False)
    assert backend.nonfinite_sent > 0
    assert ticks[-1].protective_stop


def test_random_faults_for_20_s_never_let_a_nan_through() -> None:
    """20 s with faults of every kind at random times (seeded): nothing non-finite reaches the
    simulator, commands stay within the supervisor's speed box, no protective stop, and every
    tick with a corrupt value (NaN, inf, spike, NaN joint) sends an exact zero."""
    faults = random_schedule(np.random.default_rng(7), 20.0, rate_per_s=1.0)
    backend, zero, ticks, events = _run(faults, 20.0)
    corrupt = np.array(
        [any(k in a for k in ("nan", "inf", "spike", "nan_joint")) for a in backend.log.active]
    )
    assert corrupt.sum() > 50
    assert zero[corrupt].all()
    assert backend.nonfinite_sent == 0
    qd_box = np.array(DESC.arm.qd_max_rad_s) * CFG.joint_speed_fraction
    assert np.all(backend.max_abs_qd_sent <= qd_box * (1 + 1e-9))
    assert not any(t.protective_stop for t in ticks)
    kinds = _safety_events(events)
    assert (
        kinds.count("fault") == kinds.count("fault_cleared")
        or kinds.count("fault") == kinds.count("fault_cleared") + 1
    )


# --- a full disk while recording --------------------------------------------------------------
class FullDisk:
    """A binary file that accepts ``budget`` bytes, then fails like a full disk (ENOSPC)."""

    def __init__(self, raw, budget: int) -> None:
        self._raw = raw
        self.budget = budget
        self.written = 0

    def write(self, data) -> int:
        room = self.budget - self.written
        if len(data) > room:
            if room > 0:
                self._raw.write(bytes(data[:room]))
                self.written += room
            raise OSError(errno.ENOSPC, "No space left on device")
        self.written += len(data)
        return self._raw.write(data)

    def __getattr__(self, name: str):
        return getattr(self._raw, name)


def test_full_disk_keeps_what_was_recorded(tmp_path, monkeypatch) -> None:
    """The disk fills up (ENOSPC) after 60 kB while the loop records: the control loop keeps
    ticking (no exception reaches it), close() raises a RecordingError that names `recover`, the
    .part survives, and recover() turns it into a readable recording whose ticks are exactly the
    first ticks the loop produced (a prefix, none altered), at least half of those that fit."""
    from teachapp.errors import RecordingError
    from teachapp.recording import part_file as part_file_module
    from teachapp.recording import writer as writer_module
    from teachapp.recording.reader import load_recording
    from teachapp.recording.recover import recover

    budget = 60_000  # [B]
    disks: list[FullDisk] = []
    real_open = open

    def small_disk_open(file, mode="r", *args, **kwargs):  # the .part's descriptor → its stream
        f = real_open(file, mode, *args, **kwargs)
        if "w" in mode:
            disks.append(FullDisk(f, budget))
            return disks[-1]
        return f

    monkeypatch.setattr(part_file_module, "open", small_disk_open, raising=False)
    sim = SimulatedChimera(DESC, q0_rad=start_pose_behind(DESC))
    sim.set_operator(UpwardPull())
    rec = writer_module.DemoRecorder.create(
        tmp_path / "demo.mcap",
        description=DESC,
        params=ControllerParams(),
        fsync=False,
        chunk_bytes=4096,
        flush_period_s=0.01,
        blocking=True,
    )
    loop = ControlLoop(
        DESC, ControllerParams(), sim, sinks=[rec], supervisor=SafetySupervisor(DESC, CFG, 0.002)
    )
    loop.start()
    produced = [loop.tick().t_ns for _ in range(3000)]  # 6 s: far more than 60 kB
    # The writer thread lags the loop on a busy machine: go on ticking until it has met the full
    # disk (the deadline only bounds a hang), then a little longer, to see the loop keep going.
    deadline = time.monotonic() + 60.0  # [s]
    while rec.error is None and time.monotonic() < deadline:
        produced.extend(loop.tick().t_ns for _ in range(100))
    produced.extend(loop.tick().t_ns for _ in range(100))
    assert disks and disks[0].written == budget, "the disk never filled up"
    assert isinstance(rec.error, OSError) and rec.error.errno == errno.ENOSPC
    with pytest.raises(RecordingError, match="recover"):
        rec.close()
    part = tmp_path / "demo.mcap.part"
    assert part.exists() and part.stat().st_size == budget
    monkeypatch.undo()
    recovered = load_recording(recover(part))
    got = [t.t_ns for t in recovered.ticks]
    assert got == produced[: len(got)]
    # How many ticks fit: the bytes per tick of an unconstrained recording of the same run.
    full = writer_module.DemoRecorder.create(
        tmp_path / "full.mcap",
        description=DESC,
        params=ControllerParams(),
        fsync=False,
        blocking=True,
    )
    sim2 = SimulatedChimera(DESC, q0_rad=start_pose_behind(DESC))
    sim2.set_operator(UpwardPull())
    loop2 = ControlLoop(
        DESC, ControllerParams(), sim2, sinks=[full], supervisor=SafetySupervisor(DESC, CFG, 0.002)
    )
    loop2.start()
    for _ in range(3000):
        loop2.tick()
    bytes_per_tick = full.close().stat().st_size / 3000
    assert len(got) >= 0.5 * budget / bytes_per_tick
