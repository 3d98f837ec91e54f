"""Run one scripted scenario on the simulated CHIMERA, headless (fast) or at wall-clock pace.

Usage::

    from teachapp.scenarios.runner import run_scenario

    result = run_scenario("straight-pull")                  # headless, guards on
    result = run_scenario("elbow", guards=False, keep_ticks=True, sinks=[recorder])
    print(result.summary())   # modes, base travel, closest approach to each singularity, stops

``guards=False`` turns the elbow and wrist guards off (Fig. 8b, 10b). ``realtime=True`` ticks
through :class:`teachapp.runtime.realtime.RealtimeRunner` at the simulator's rate.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from teachapp.control.params import ControllerParams
from teachapp.errors import InvalidInputError
from teachapp.kinematics.arm_models import DEFAULT_MODEL
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.records import EventRecord, TickRecord, TickSink, WaypointRecord
from teachapp.robot.sim import SimConfig, SimulatedChimera
from teachapp.runtime.loop import ControlLoop
from teachapp.scenarios.definitions import SCENARIO_NAMES, SCENARIOS

if TYPE_CHECKING:  # the wall-clock runner loads only for realtime=True
    from teachapp.runtime.realtime import JitterStats


@dataclass
class ScenarioStats:
    """A :class:`TickSink` that keeps the numbers of the one-line summary (cheap per tick)."""

    keep_ticks: bool = False
    ticks: list[TickRecord] = field(default_factory=list)
    events: list[EventRecord] = field(default_factory=list)
    waypoints: list[WaypointRecord] = field(default_factory=list)
    modes: list[str] = field(default_factory=list)
    base_travel_m: float = 0.0
    theta_max_abs_rad: float = 0.0
    min_elbow: float = math.inf
    min_wrist: float = math.inf
    min_shoulder_m: float = math.inf
    max_qd_cmd_rad_s: float = 0.0
    last: TickRecord | None = None
    _prev_xy: tuple[float, float] | None = None

    def log_tick(self, tick: TickRecord) -> None:
        if self.keep_ticks:
            self.ticks.append(tick)
        if not self.modes or self.modes[-1] != tick.mode:
            self.modes.append(tick.mode)
        x, y, th = tick.base_pose_world.tolist()
        prev = self._prev_xy
        if prev is not None:
            self.base_travel_m += math.hypot(x - prev[0], y - prev[1])
        self._prev_xy = (x, y)
        # `if new > best` keeps the old value for NaN, as max()/min() did, without the calls.
        if abs(th) > self.theta_max_abs_rad:
            self.theta_max_abs_rad = abs(th)
        if tick.elbow < self.min_elbow:
            self.min_elbow = tick.elbow
        if tick.wrist < self.min_wrist:
            self.min_wrist = tick.wrist
        if abs(tick.shoulder_m) < self.min_shoulder_m:
            self.min_shoulder_m = abs(tick.shoulder_m)
        peak = max(map(abs, tick.qd_cmd_rad_s.tolist()))
        if peak > self.max_qd_cmd_rad_s:
            self.max_qd_cmd_rad_s = peak
        self.last = tick

    def log_event(self, event: EventRecord) -> None:
        self.events.append(event)

    def log_waypoint(self, waypoint: WaypointRecord) -> None:
        self.waypoints.append(waypoint)


@dataclass
class ScenarioResult:
    """What a run produced."""

    name: str
    guards: bool
    model: str
    duration_s: float
    """Simulated time [s]."""
    wall_s: float
    """Wall-clock time of the run [s]."""
    released_s: float
    """When the operator let go [s]."""
    stats: ScenarioStats
    params: ControllerParams
    jitter: JitterStats | None = None
    """Timing of the wall-clock runner (``realtime=True`` only)."""
    first_tick_unix_s: float = math.nan
    """Wall-clock time (``time.time()``, Unix epoch) when the first tick began [s]."""
    tick_wall_ns: list[int] = field(default_factory=list)
    """Wall time of each headless ``ControlLoop.tick`` (sinks included) [ns]; empty when
    ``realtime=True``."""

    @property
    def protective_stops(self) -> list[str]:
        """Texts of the protective-stop events raised."""
        return [
            e.text
            for e in self.stats.events
            if e.kind == "protective_stop" and "reset" not in e.text
        ]

    @property
    def ticks(self) -> list[TickRecord]:
        return self.stats.ticks

    @property
    def realtime_factor(self) -> float:
        return self.duration_s / self.wall_s if self.wall_s > 0 else math.inf

    def summary(self) -> str:
        """One line: modes visited, base travel, closest approach to each singularity, stops."""
        s = self.stats
        guards = "guards on" if self.guards else "guards off"
        stops = self.protective_stops
        stop_text = f"{len(stops)} ({stops[0]})" if stops else "0"
        return (
            f"{self.name} [{guards}, {self.model}]: modes {'>'.join(s.modes)}; base travel "
            f"{s.base_travel_m:.2f} m, |θ| max {s.theta_max_abs_rad:.3f} rad; closest |sin q3| "
            f"{s.min_elbow:.3f}, |sin q5| {s.min_wrist:.3f}, |S| {s.min_shoulder_m:.3f} m; "
            f"protective stops {stop_text}; {self.duration_s:.1f} s simulated in "
            f"{self.wall_s:.2f} s ({self.realtime_factor:.0f}x real time)"
        )


def scenario_params(params: ControllerParams | None, guards: bool) -> ControllerParams:
    """The parameters of a run: ``params`` (Table 1 by default), guards off if asked."""
    params = params or ControllerParams()
    if not guards:
        params = params.model_copy(update={"elbow_guard": False, "wrist_guard": False})
    return params


def run_scenario(
    name: str,
    *,
    guards: bool = True,
    model: str = DEFAULT_MODEL,
    params: ControllerParams | None = None,
    realtime: bool = False,
    sinks: Iterable[TickSink] = (),
    keep_ticks: bool = False,
    progress: Callable[[float, float], None] | None = None,
    desc: RobotDescription | None = None,
) -> ScenarioResult:
    """Run scenario ``name`` (one of :data:`SCENARIO_NAMES`) and return its result.

    ``progress(t_s, duration_s)`` is called about once per simulated second.
    """
    if name not in SCENARIOS:
        raise InvalidInputError(f"unknown scenario {name!r}; valid: {', '.join(SCENARIO_NAMES)}")
    desc = desc or RobotDescription.named(model)
    run_params = scenario_params(params, guards)
    setup = SCENARIOS[name].build(desc)
    if realtime and setup.gripper:
        raise InvalidInputError(f"scenario {name!r} uses the gripper: run it without --realtime")
    sim = SimulatedChimera(desc, q0_rad=setup.q0_rad, config=SimConfig(), part=setup.part)
    sim.set_operator(setup.operator)
    stats = ScenarioStats(keep_ticks=keep_ticks)
    loop = ControlLoop(desc, run_params, sim, sinks=[stats, *sinks])
    loop.start()
    if setup.part_mass_kg > 0.0:
        loop.set_part_mass(setup.part_mass_kg)
    gripper = sorted(setup.gripper)
    n_ticks = round(setup.duration_s / sim.period_s)
    marks = sorted(setup.marks)
    wall0 = time.perf_counter()
    first_tick_unix_s = time.time()
    jitter = None
    tick_wall_ns = [0] * (0 if realtime else n_ticks)
    clock = time.perf_counter_ns
    try:
        if realtime:
            jitter = _run_realtime(loop, sim, n_ticks, marks, progress, setup.duration_s)
        else:
            next_progress = 1.0
            for i in range(n_ticks):
                t0_ns = clock()
                tick = loop.tick()
                tick_wall_ns[i] = clock() - t0_ns
                t_s = tick.t_ns * 1e-9
                while marks and t_s >= marks[0][0]:
                    loop.mark_waypoint(marks.pop(0)[1])
                while gripper and t_s >= gripper[0][0]:
                    _, label, closed = gripper.pop(0)
                    loop.set_gripper(closed, label)
                if progress is not None and t_s >= next_progress:
                    progress(t_s, setup.duration_s)
                    next_progress += 1.0
            for _, label in marks:
                loop.mark_waypoint(label)
    finally:
        loop.close()
    wall = time.perf_counter() - wall0
    return ScenarioResult(
        name=name,
        guards=guards,
        model=desc.arm.name,
        duration_s=n_ticks * sim.period_s,
        wall_s=wall,
        released_s=setup.released_s,
        stats=stats,
        params=run_params,
        jitter=jitter,
        first_tick_unix_s=first_tick_unix_s,
        tick_wall_ns=tick_wall_ns,
    )


def _run_realtime(
    loop: ControlLoop,
    sim: SimulatedChimera,
    n_ticks: int,
    marks: list[tuple[float, str]],
    progress: Callable[[float, float], None] | None,
    duration_s: float,
) -> JitterStats:
    from teachapp.runtime.realtime import RealtimeRunner

    runner = RealtimeRunner(loop, rate_hz=1.0 / sim.period_s)
    end_ns = n_ticks * round(sim.period_s * 1e9)
    runner.start()
    next_progress = 1.0
    try:
        while True:
            time.sleep(0.02)
            if runner.error is not None:
                raise runner.error
            tick = runner.latest_tick
            if tick is None:
                continue
            t_s = tick.t_ns * 1e-9
            while marks and t_s >= marks[0][0]:
                runner.mark_waypoint(marks.pop(0)[1]).result(timeout=1.0)
            if progress is not None and t_s >= next_progress:
                progress(t_s, duration_s)
                next_progress += 1.0
            if tick.t_ns >= end_ns:
                break
    finally:
        runner.stop()
    for _, label in marks:
        loop.mark_waypoint(label)
    return runner.stats()
