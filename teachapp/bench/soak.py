"""The soak run: many simulated minutes of random hand guidance at 500 Hz, recording on.

What it runs (``teachapp bench safety``; ``--quick`` for a one-minute smoke run)::

    RandomHand ─wrench─▶ SimulatedChimera ─▶ FaultInjectingBackend ─state─▶ ControlLoop
                                              (random faults, 2/min)     (SafetySupervisor,
                                                                          guards on)
                                                       │ ticks, events, waypoints
                                                       ├──▶ DemoRecorder (MCAP, blocking mode)
                                                       └──▶ SoakProbe (counts, NaN check)

What it checks and prints (never asserts: it is a benchmark):

- NaN: every float of every TickRecord is finite, and no command holding NaN/inf reaches the
  simulator (audited by the fault-injecting wrapper, outside the supervisor), while sensor and
  state faults are injected about twice a simulated minute;
- protective stops raised by the simulated UR (speed, singularity): should be 0 with guards on;
- memory: process RSS (psutil) after a warm-up (2 simulated minutes, 1 in runs under 5) and
  at the end; the growth is the figure;
- lost messages: ticks, events and waypoints handed to the recorder vs read back from the
  finished file (counted per topic by the mcap library's own reader, streaming);
- throughput: simulated seconds per wall second, and whether the recorder kept up (the
  recorder runs in blocking mode here, so a loop faster than real time waits for the writer
  instead of dropping: every message is written, and the rate says whether 500 Hz real time
  would keep up).

The operator is a spring hand with random targets (a person steering): each segment of
0.5–3 s moves the target 2–30 cm (and up to 0.5 rad) from where the TCP is, with a force cap
drawn in [10, 80] N (one segment in ten: a hard yank capped at 150 N); one in five is a release,
about one in seven pulls the TCP 0.6 m up (stretching the elbow), one in ten twists the wrist
by 1.5 rad (torque capped at 5 N·m).
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from teachapp.recording.records import EventRecord, TickRecord, WaypointRecord
from teachapp.safety.faults import FaultInjectingBackend, random_schedule

Array = NDArray[np.float64]

_TICK_ARRAYS = (
    "q_rad",
    "qd_rad_s",
    "qd_cmd_rad_s",
    "base_pose_world",
    "base_twist_base",
    "tcp_position_world_m",
    "tcp_quat_world_xyzw",
    "wrench_ext_base",
    "wrench_feedback_base",
    "wrench_spring_base",
    "wrench_elbow_base",
    "wrench_wrist_base",
    "wrench_shoulder_base",
)
_TICK_FLOATS = ("r_m", "beta_rad", "f_radial_n", "f_mir_n", "tau_mir_nm", "elbow", "wrist")


class RandomHand:
    """Spring hand with random targets relative to the TCP (module docstring). Seeded."""

    def __init__(self, seed: int = 0, stiffness_n_m: float = 300.0) -> None:
        self.rng = np.random.default_rng(seed)
        self.k = stiffness_n_m  # [N/m]
        self.k_rot = 5.0  # [N·m/rad]
        self.torque_max = 5.0  # [N·m]
        self._segment_end_s = -1.0
        self._target: tuple[Array, Array] | None = None
        self._force_max = 0.0

    def _new_segment(self, t_s: float, p: Array, R: Array) -> None:
        rng = self.rng
        self._segment_end_s = t_s + float(rng.uniform(0.5, 3.0))
        kind = rng.random()
        if kind < 0.2:  # let go
            self._target = None
            return
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        offset = direction * float(rng.uniform(0.02, 0.3))
        angle = float(rng.uniform(0.0, 0.5))  # [rad]
        if kind < 0.35:  # stretch the elbow: pull 0.6 m up
            offset = np.array([0.0, 0.0, 0.6])
        elif kind < 0.45:  # twist the wrist hard
            offset[:] = 0.0
            angle = 1.5
        rotvec = rng.normal(size=3)
        rotvec *= angle / max(float(np.linalg.norm(rotvec)), 1e-12)
        self._target = (p + offset, pin.exp3(rotvec) @ R)
        self._force_max = 150.0 if rng.random() < 0.1 else float(rng.uniform(10.0, 80.0))

    def wrench_world(self, t_s: float, p_tcp_world_m: Array, R_world_tcp: Array) -> Array:
        if t_s >= self._segment_end_s:
            self._new_segment(t_s, np.array(p_tcp_world_m), np.array(R_world_tcp))
        out = np.zeros(6)
        if self._target is None:
            return out
        p_target, R_target = self._target
        f = self.k * (p_target - p_tcp_world_m)
        norm = float(np.linalg.norm(f))
        out[:3] = f * (self._force_max / norm) if norm > self._force_max else f
        tau = self.k_rot * pin.log3(R_target @ R_world_tcp.T)
        norm = float(np.linalg.norm(tau))
        out[3:] = tau * (self.torque_max / norm) if norm > self.torque_max else tau
        return out


@dataclass
class SoakProbe:
    """A TickSink that counts what the loop produced and checks every float for NaN."""

    ticks: int = 0
    events: int = 0
    waypoints: int = 0
    nonfinite_ticks: int = 0
    """Ticks with a NaN/inf anywhere and no fault flagged: must stay 0."""
    nonfinite_flagged_ticks: int = 0
    """Ticks with a NaN/inf in the (faulty) measurement the supervisor rejected."""
    protective_stop_ticks: int = 0
    protective_stops: int = 0
    fault_ticks: int = 0
    event_kinds: dict[str, int] = field(default_factory=dict)
    logged_events: list[tuple[int, str, str]] = field(default_factory=list)
    max_abs_qd: Array = field(default_factory=lambda: np.zeros(6))
    min_elbow: float = 1.0
    min_wrist: float = 1.0
    min_shoulder_m: float = math.inf
    _stopped: bool = False

    def log_tick(self, tick: TickRecord) -> None:
        self.ticks += 1
        finite = all(bool(np.all(np.isfinite(getattr(tick, n)))) for n in _TICK_ARRAYS)
        finite = finite and all(math.isfinite(getattr(tick, n)) for n in _TICK_FLOATS)
        if not finite:  # a NaN the supervisor flagged is the measurement, recorded as it came
            if tick.fault:
                self.nonfinite_flagged_ticks += 1
            else:
                self.nonfinite_ticks += 1
        if tick.protective_stop:
            self.protective_stop_ticks += 1
            if not self._stopped:
                self.protective_stops += 1
        self._stopped = tick.protective_stop
        if tick.fault:
            self.fault_ticks += 1
        np.maximum(self.max_abs_qd, np.abs(tick.qd_rad_s), out=self.max_abs_qd)
        self.min_elbow = min(self.min_elbow, tick.elbow)
        self.min_wrist = min(self.min_wrist, tick.wrist)
        self.min_shoulder_m = min(self.min_shoulder_m, abs(tick.shoulder_m))

    def log_event(self, event: EventRecord) -> None:
        self.events += 1
        self.event_kinds[event.kind] = self.event_kinds.get(event.kind, 0) + 1
        self.logged_events.append((event.t_ns, event.kind, event.text))

    def log_waypoint(self, waypoint: WaypointRecord) -> None:
        self.waypoints += 1


@dataclass
class SoakResult:
    sim_s: float
    wall_s: float
    guard_profile: str
    probe: SoakProbe
    rss_start_mb: float
    rss_warm_mb: float
    warm_ticks: int
    rss_end_mb: float
    read_back: dict[str, int]
    events_missing: int
    events_extra: dict[str, int]
    file_mb: float
    recorder_error: str
    faults_injected: int
    nonfinite_sent: int
    """Commands with NaN/inf that reached the simulator (audited outside the supervisor)."""

    @property
    def rss_growth_mb(self) -> float:
        return self.rss_end_mb - self.rss_warm_mb


def read_back(path: Path) -> tuple[dict[str, int], list[tuple[int, str, str]]]:
    """(messages per topic, events as (t_ns, kind, text)) of a finished MCAP file, streamed by
    the mcap library's own reader (events decoded by the recording's CDR decoder)."""
    from mcap.reader import make_reader

    from teachapp.recording.messages import decode_log
    from teachapp.recording.topics import TOPIC_EVENTS

    counts: dict[str, int] = {}
    events: list[tuple[int, str, str]] = []
    with open(path, "rb") as stream:
        for _schema, channel, message in make_reader(stream).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == TOPIC_EVENTS:
                e = decode_log(message.data)
                events.append((e.t_ns, e.kind, e.text))
    return counts, events


def missing_events(
    logged: list[tuple[int, str, str]], read: list[tuple[int, str, str]]
) -> tuple[int, dict[str, int]]:
    """(logged events not found in the file, kinds of the file's extra events) — multisets."""
    from collections import Counter

    left = Counter(read)
    missing = 0
    for e in logged:
        if left[e] > 0:
            left[e] -= 1
        else:
            missing += 1
    extra: dict[str, int] = {}
    for (_t, kind, _text), n in left.items():
        if n > 0:
            extra[kind] = extra.get(kind, 0) + n
    return missing, extra


def _rss_mb() -> float:
    import psutil

    return float(psutil.Process().memory_info().rss) / 2**20


def run_soak(
    sim_s: float,
    *,
    seed: int = 0,
    waypoint_every_s: float = 20.0,
    faults_per_min: float = 2.0,
) -> SoakResult:
    """Run the soak for ``sim_s`` simulated seconds (module docstring); prints progress.

    ``faults_per_min``: sensor and state faults injected at random times (every kind of
    :mod:`teachapp.safety.faults`, 2–100 ms each); 0 for none.
    """
    from teachapp.control.params import ControllerParams
    from teachapp.kinematics.mobile_manipulator import RobotDescription
    from teachapp.recording.writer import DemoRecorder
    from teachapp.robot.sim import SimulatedChimera
    from teachapp.runtime.loop import ControlLoop
    from teachapp.safety.config import SafetyConfig
    from teachapp.safety.supervisor import SafetySupervisor

    desc = RobotDescription.named()
    params = ControllerParams(guard_profile="barrier")  # the safer guards, as for serve
    sim = SimulatedChimera(desc)
    sim.set_operator(RandomHand(seed))
    schedule = (
        random_schedule(np.random.default_rng(seed + 1), sim_s, rate_per_s=faults_per_min / 60.0)
        if faults_per_min > 0.0
        else []
    )
    backend = FaultInjectingBackend(sim, schedule, keep_log=False)
    supervisor = SafetySupervisor(desc, SafetyConfig(), sim.period_s)
    probe = SoakProbe()
    rss_start = _rss_mb()
    with tempfile.TemporaryDirectory(prefix="teachapp-soak-") as tmp:
        recorder = DemoRecorder.create(
            Path(tmp) / "soak.mcap",
            description=desc,
            params=params,
            task="soak",
            fsync=False,
            blocking=True,
        )
        loop = ControlLoop(desc, params, backend, sinks=[recorder, probe], supervisor=supervisor)
        loop.start()
        n_ticks = round(sim_s / sim.period_s)
        per_minute = round(60.0 / sim.period_s)
        # RSS baseline after the recorder's buffers have grown to size: 2 min (1 in short runs).
        warm_tick = per_minute * (2 if n_ticks >= 5 * per_minute else 1)
        every_wp = round(waypoint_every_s / sim.period_s)
        t0 = time.perf_counter()
        rss_warm = rss_start
        for k in range(1, n_ticks + 1):
            loop.tick()
            if k % every_wp == 0:
                loop.mark_waypoint(f"soak {k // every_wp}")
            if k % per_minute == 0 or k == n_ticks:
                if k == warm_tick:
                    rss_warm = _rss_mb()
                wall = time.perf_counter() - t0
                print(
                    f"  soak: {k * sim.period_s / 60.0:5.1f} of {sim_s / 60.0:.1f} simulated min, "
                    f"{wall:6.1f} s wall, RSS {_rss_mb():6.1f} MB, "
                    f"protective stops {probe.protective_stops}, NaN ticks {probe.nonfinite_ticks}",
                    flush=True,
                )
        if n_ticks < warm_tick:
            rss_warm = rss_start
        loop.close()
        path = recorder.close()
        wall_s = time.perf_counter() - t0
        rss_end = _rss_mb()
        error = "" if recorder.error is None else repr(recorder.error)
        counts, events = read_back(path)
        missing, extra = missing_events(probe.logged_events, events)
        file_mb = path.stat().st_size / 2**20
    return SoakResult(
        sim_s=n_ticks * sim.period_s,
        wall_s=wall_s,
        guard_profile=str(params.guard_profile),
        probe=probe,
        rss_start_mb=rss_start,
        rss_warm_mb=rss_warm,
        warm_ticks=min(warm_tick, n_ticks),
        rss_end_mb=rss_end,
        read_back=counts,
        events_missing=missing,
        events_extra=extra,
        file_mb=file_mb,
        recorder_error=error,
        faults_injected=len(schedule),
        nonfinite_sent=backend.nonfinite_sent,
    )
