"""The wall-clock runner: ticks on its own thread, thread-safe entry points, statistics, AsyncSink.

No assertion here depends on how fast this machine is: only on what happened and in which order.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np

from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.records import EventLevel, EventRecord, TickRecord, WaypointRecord
from teachapp.robot.backend import RobotState
from teachapp.robot.sim import SimulatedChimera
from teachapp.runtime.loop import ControlLoop
from teachapp.runtime.realtime import AsyncSink, RealtimeRunner

DESC = RobotDescription.named("chimera-ur10")


def make_loop() -> ControlLoop:
    loop = ControlLoop(DESC, ControllerParams(), SimulatedChimera(DESC))
    loop.start()
    return loop


def wait_for(predicate: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.005)
    return False


def test_runner_ticks_and_runs_requests_on_the_control_thread() -> None:
    """Ticks happen; submitted calls run on the control thread and return through a Future."""
    runner = RealtimeRunner(make_loop(), rate_hz=500.0)
    runner.start()
    try:
        assert wait_for(lambda: runner.latest_tick is not None and runner.latest_tick.t_ns > 0)
        name = runner.submit(lambda loop: threading.current_thread().name).result(timeout=5)
        assert name == "teachapp-control"
        wp = runner.mark_waypoint("w").result(timeout=5)
        assert wp.label == "w" and wp.index == 0
        assert runner.remove_last_waypoint().result(timeout=5) == 0
        runner.halt().result(timeout=5)
        assert runner.loop.halted
    finally:
        runner.stop()
    assert not runner.running and runner.error is None
    stats = runner.stats()
    assert stats.ticks >= 1
    assert stats.period_p99_s >= stats.period_median_s >= 0.0
    assert stats.lateness_max_s >= stats.lateness_p99_s >= stats.lateness_median_s
    assert stats.missed_deadlines <= stats.ticks
    assert "ticks at 500 Hz" in stats.summary()


def test_submit_without_a_running_thread_runs_at_once() -> None:
    """Before start(), entry points act directly on the loop."""
    runner = RealtimeRunner(make_loop())
    assert runner.mark_waypoint("x").result(timeout=1).label == "x"


class FailingBackend(SimulatedChimera):
    def read_state(self) -> RobotState:
        if self.t_s > 0.01:
            raise RuntimeError("link lost")
        return super().read_state()

    def stop(self) -> None:
        self.stopped = True
        super().stop()


def test_an_error_in_a_tick_ends_the_thread_and_stops_the_robot() -> None:
    """The exception is kept in runner.error and the backend is told to stop."""
    backend = FailingBackend(DESC)
    loop = ControlLoop(DESC, ControllerParams(), backend)
    loop.start()
    runner = RealtimeRunner(loop)
    runner.start()
    assert wait_for(lambda: not runner.running)
    assert isinstance(runner.error, RuntimeError)
    assert getattr(backend, "stopped", False)
    runner.stop()


class Recorder:
    def __init__(self, gate: threading.Event | None = None) -> None:
        self.gate = gate
        self.items: list[object] = []

    def log_tick(self, tick: TickRecord) -> None:
        if self.gate is not None:
            self.gate.wait()
        self.items.append(tick)

    def log_event(self, event: EventRecord) -> None:
        self.items.append(event)

    def log_waypoint(self, waypoint: WaypointRecord) -> None:
        self.items.append(waypoint)


def test_async_sink_delivers_everything_in_order() -> None:
    """All records arrive, in the order they were logged."""
    inner = Recorder()
    sink = AsyncSink(inner)
    ticks = [TickRecord(t_ns=i) for i in range(50)]
    event = EventRecord(t_ns=0, level=EventLevel.INFO, kind="mode", text="x")
    for tick in ticks[:25]:
        sink.log_tick(tick)
    sink.log_event(event)
    for tick in ticks[25:]:
        sink.log_tick(tick)
    sink.close()
    assert inner.items == [*ticks[:25], event, *ticks[25:]]
    assert sink.dropped == 0


def test_async_sink_never_blocks_the_caller_and_counts_drops() -> None:
    """With the consumer stuck, logging returns at once and the overflow is counted."""
    gate = threading.Event()
    sink = AsyncSink(Recorder(gate), maxsize=10)
    for i in range(100):
        sink.log_tick(TickRecord(t_ns=i))  # would deadlock here if it blocked
    assert sink.dropped >= 100 - 10 - 1
    gate.set()
    sink.close()


def test_runner_loop_moves_a_commanded_robot() -> None:
    """A runner over a loop whose hand pulls moves the simulated arm (ticks are real)."""
    from teachapp.robot.operator import SpringHand

    sim = SimulatedChimera(DESC)
    hand = SpringHand(stiffness_n_m=300.0)
    p0, _ = sim.tcp_pose_world()
    hand.set_target(p0 + np.array([-0.05, 0.0, 0.0]))  # from another thread, as the browser does
    sim.set_operator(hand)
    loop = ControlLoop(DESC, ControllerParams(), sim)
    loop.start()
    runner = RealtimeRunner(loop)
    runner.start()
    try:
        assert wait_for(lambda: runner.latest_tick is not None and runner.latest_tick.t_ns > 2e8)
    finally:
        runner.stop()
    tick = runner.latest_tick
    assert tick is not None and tick.tcp_position_world_m[0] < p0[0] - 0.01


def test_reset_stats_restarts_the_count_and_the_thread_is_exposed() -> None:
    """reset_stats() forgets start-up ticks; the control thread is visible while running."""
    runner = RealtimeRunner(make_loop(), rate_hz=500.0)
    assert runner.thread is None
    runner.start()
    try:
        assert runner.thread is not None and runner.thread.name == "teachapp-control"
        assert wait_for(lambda: runner.stats().ticks >= 20)
        before = runner.stats().ticks
        runner.reset_stats()
        assert runner.stats().ticks < before
    finally:
        runner.stop()
    assert runner.thread is None


def test_a_tick_held_up_20_ms_counts_as_over_5_ms_late() -> None:
    """A request that keeps the control thread busy for 20 ms makes the next tick start at least
    15 ms after its deadline: the statistics count it among the ticks over 5 ms late, and as a
    missed deadline, and the maximum lateness is at least that."""
    runner = RealtimeRunner(make_loop(), rate_hz=500.0)
    runner.start()
    try:
        assert wait_for(lambda: runner.stats().ticks >= 20)
        runner.reset_stats()
        runner.submit(lambda loop: time.sleep(0.020)).result(timeout=2.0)
        assert wait_for(lambda: runner.stats().ticks >= 5)
        st = runner.stats()
        assert st.late_over_5ms >= 1
        assert st.missed_deadlines >= 1
        assert st.lateness_max_s >= 0.015
    finally:
        runner.stop()
