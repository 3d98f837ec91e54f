"""The control loop: complete TickRecords, events, waypoints, halt, supervisor wiring."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from teachapp.control.params import ControllerParams
from teachapp.kinematics.dh import dh_frames
from teachapp.kinematics.mobile_manipulator import (
    FRAME_TCP,
    RobotDescription,
    build_mobile_model,
    q_mobile,
)
from teachapp.recording.records import EventRecord, TickRecord, WaypointRecord
from teachapp.robot.operator import WrenchProfileHand
from teachapp.robot.sim import SimulatedChimera, start_pose_behind
from teachapp.runtime.loop import ControlLoop

DESC = RobotDescription.named("chimera-ur10")


class Probe:
    """An in-memory sink."""

    def __init__(self) -> None:
        self.ticks: list[TickRecord] = []
        self.events: list[EventRecord] = []
        self.waypoints: list[WaypointRecord] = []

    def log_tick(self, tick: TickRecord) -> None:
        self.ticks.append(tick)

    def log_event(self, event: EventRecord) -> None:
        self.events.append(event)

    def log_waypoint(self, waypoint: WaypointRecord) -> None:
        self.waypoints.append(waypoint)

    def kinds(self, kind: str) -> list[str]:
        return [e.text for e in self.events if e.kind == kind]


def make_loop(
    wrench_world: np.ndarray | None = None,
    params: ControllerParams | None = None,
    base_pose: np.ndarray | None = None,
    supervisor: object | None = None,
    hold_s: float = 3.0,
) -> tuple[ControlLoop, SimulatedChimera, Probe]:
    sim = SimulatedChimera(DESC, q0_rad=start_pose_behind(DESC), base_pose0_world=base_pose)
    if wrench_world is not None:
        sim.set_operator(WrenchProfileHand(wrench_world, start_s=0.1, ramp_s=0.2, hold_s=hold_s))
    probe = Probe()
    loop = ControlLoop(
        DESC, params or ControllerParams(), sim, sinks=[probe], supervisor=supervisor
    )
    loop.start()
    return loop, sim, probe


@pytest.fixture(scope="module")
def pull_run() -> tuple[ControlLoop, Probe]:
    """An angled pull from a rotated base pose: modes, guards, base motion (2.5 s)."""
    pull = np.array([-25.0, 12.0, 0.0, 0.0, 0.0, 0.0])
    loop, _, probe = make_loop(pull, base_pose=np.array([0.5, -1.0, 0.4]))
    for _ in range(1250):
        loop.tick()
    return loop, probe


def test_every_tick_record_is_complete_and_consistent(pull_run: tuple[ControlLoop, Probe]) -> None:
    """TCP pose in Σ_W matches pinocchio's mobile model; det J, feedback sum and rates agree."""
    _, probe = pull_run
    model = build_mobile_model(DESC)
    data = model.createData()
    tcp_id = model.getFrameId(FRAME_TCP)
    moving = [t for t in probe.ticks if t.mode == "pull" and abs(t.base_twist_base[1]) > 1e-3]
    assert moving, "the angled pull must turn the base"
    for tick in probe.ticks[::97] + moving[:3]:
        pin.framesForwardKinematics(model, data, q_mobile(tick.base_pose_world, tick.q_rad))
        oMtcp = data.oMf[tcp_id]
        np.testing.assert_allclose(tick.tcp_position_world_m, oMtcp.translation, atol=1e-12)
        x, y, z, w = tick.tcp_quat_world_xyzw
        np.testing.assert_allclose(
            pin.Quaternion(w, x, y, z).toRotationMatrix(), oMtcp.rotation, atol=1e-12
        )
        jac = dh_jacobian_det(tick.q_rad)
        assert tick.det_j == pytest.approx(jac, abs=1e-9)
        np.testing.assert_allclose(
            tick.wrench_feedback_base,
            tick.wrench_spring_base + tick.wrench_elbow_base + tick.wrench_wrist_base,
            atol=1e-12,
        )
        assert tick.elbow == pytest.approx(abs(math.sin(tick.q_rad[2])))
        assert tick.wrist == pytest.approx(abs(math.sin(tick.q_rad[4])))
        np.testing.assert_array_equal(tick.wrench_shoulder_base, np.zeros(6))
        assert tick.fault == "" and not tick.protective_stop
    # Applied rates equal the commanded ones here (far from every limit).
    np.testing.assert_allclose(probe.ticks[-1].qd_rad_s, probe.ticks[-1].qd_cmd_rad_s)


def dh_jacobian_det(q: np.ndarray) -> float:
    from teachapp.kinematics.dh import jacobian_geometric_m

    return float(np.linalg.det(jacobian_geometric_m(DESC.arm, q)))


def test_tick_times_advance_by_one_period(pull_run: tuple[ControlLoop, Probe]) -> None:
    """Ticks are stamped with the robot clock, one period apart."""
    _, probe = pull_run
    dt = np.diff([t.t_ns for t in probe.ticks])
    assert np.all(dt == 2_000_000)


def test_mode_and_guard_changes_are_events(pull_run: tuple[ControlLoop, Probe]) -> None:
    """Each mode change is one 'mode' event that matches the ticks' mode sequence."""
    _, probe = pull_run
    modes = [probe.ticks[0].mode]
    for t in probe.ticks:
        if t.mode != modes[-1]:
            modes.append(t.mode)
    texts = probe.kinds("mode")
    assert len(texts) == len(modes)
    assert texts[0].startswith(f"mode start -> {modes[0]}")
    for text, mode in zip(texts[1:], modes[1:], strict=True):
        assert f"-> {mode}" in text
    engaged = sum(
        1
        for i in range(1, len(probe.ticks))
        if probe.ticks[i].elbow_guard_active and not probe.ticks[i - 1].elbow_guard_active
    )
    assert sum("elbow guard engaged" in s for s in probe.kinds("guard")) == engaged


def test_protective_stop_raised_and_reset_are_events() -> None:
    """Without the elbow guard a strong vertical pull stops the robot; reset is an event too."""
    params = ControllerParams(elbow_guard=False)
    loop, sim, probe = make_loop(np.array([0.0, 0.0, 25.0, 0.0, 0.0, 0.0]), params=params)
    for _ in range(1500):
        tick = loop.tick()
        if tick.protective_stop:
            break
    assert tick.protective_stop
    assert np.all(tick.qd_rad_s == 0.0)
    [raised] = probe.kinds("protective_stop")
    assert "speed" in raised or "singularity" in raised
    sim.set_operator(None)
    loop.reset_protective_stop()
    loop.tick()
    assert probe.kinds("protective_stop")[-1] == "protective stop reset"


def test_waypoints_carry_the_ur_tcp_pose_and_removal_is_an_event() -> None:
    """Waypoints hold q and the TCP pose in Σ_M (DH forward kinematics); removal is logged."""
    loop, _, probe = make_loop(np.array([-20.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    for _ in range(300):
        loop.tick()
    wp0 = loop.mark_waypoint("first")
    for _ in range(100):
        loop.tick()
    wp1 = loop.mark_waypoint()
    flange = dh_frames(DESC.arm, wp1.q_rad)[6]
    np.testing.assert_allclose(wp1.tcp_position_arm_m, flange[:3, 3], atol=1e-12)
    np.testing.assert_allclose(pin.exp3(wp1.tcp_rotvec_arm_rad), flange[:3, :3], atol=1e-12)
    assert (wp0.index, wp1.index, wp0.label) == (0, 1, "first")
    assert probe.waypoints == [wp0, wp1]
    assert loop.remove_last_waypoint() == 1
    assert loop.remove_last_waypoint() == 0
    assert loop.remove_last_waypoint() is None
    assert probe.kinds("waypoint_removed") == ["waypoint 1 removed", "waypoint 0 removed"]
    assert loop.mark_waypoint().index == 2  # indices are never reused


def test_halt_commands_zero_until_resume() -> None:
    """After halt() the robot holds still although the operator pulls; resume() moves it again."""
    loop, _, probe = make_loop(np.array([-20.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    for _ in range(100):
        loop.tick()
    loop.halt()
    for _ in range(50):
        tick = loop.tick()
    assert np.all(tick.qd_rad_s == 0.0) and np.any(tick.qd_cmd_rad_s != 0.0)
    loop.resume()
    assert np.any(loop.tick().qd_rad_s != 0.0)
    assert [e.kind for e in probe.events].count("halt") == 2


def test_set_params_takes_effect_on_the_next_tick() -> None:
    """Turning the elbow guard off at run time removes its wrench."""
    loop, _, _ = make_loop(np.array([0.0, 0.0, 15.0, 0.0, 0.0, 0.0]))
    tick = loop.tick()
    while not tick.elbow_guard_active:
        tick = loop.tick()
    loop.set_params(ControllerParams(elbow_guard=False))
    tick = loop.tick()
    assert not tick.elbow_guard_active and np.all(tick.wrench_elbow_base == 0.0)


class NanHand:
    def wrench_world(self, t_s: float, p: np.ndarray, R: np.ndarray) -> np.ndarray:
        return np.full(6, np.nan)


def test_a_rejected_input_commands_zero_through_the_supervisor() -> None:
    """With the safety supervisor, a NaN FT reading gives a fault and a zero command, no stop."""
    from teachapp.safety.config import SafetyConfig
    from teachapp.safety.supervisor import SafetySupervisor

    sim = SimulatedChimera(DESC, q0_rad=start_pose_behind(DESC))
    sim.set_operator(NanHand())
    supervisor = SafetySupervisor(DESC, SafetyConfig(), sim.period_s)
    probe = Probe()
    loop = ControlLoop(DESC, ControllerParams(), sim, sinks=[probe], supervisor=supervisor)
    loop.start()
    for _ in range(5):
        tick = loop.tick()
    assert tick.fault != "" and not tick.protective_stop
    assert np.all(tick.qd_rad_s == 0.0)
    assert any(e.kind == "fault" for e in probe.events)


def test_without_a_supervisor_a_nan_reading_ends_in_a_protective_stop() -> None:
    """No filtering: the NaN reaches the command, and the robot refuses it (protective stop)."""
    sim = SimulatedChimera(DESC, q0_rad=start_pose_behind(DESC), operator=NanHand())
    loop = ControlLoop(DESC, ControllerParams(), sim)
    loop.start()
    loop.tick()
    assert loop.tick().protective_stop


def _world_velocity_error(compensate: bool) -> tuple[float, float]:
    """(max |v_EE,W − predicted|, max |θ̇ ẑ × p_E|) over an angled pull, from Σ_W positions.

    Predicted: the base's translation plus the admittance velocity, R(θ) (ẋ, 0, 0) +
    R(θ) B_v⁻¹ (f_ext + f̃_fb): nothing sideways from the base's rotation.
    """
    params = ControllerParams(rotation_compensation=compensate)
    pull = np.array([-22.0, 16.0, 0.0, 0.0, 0.0, 0.0])
    loop, sim, probe = make_loop(pull, params=params, base_pose=np.array([0.3, 0.2, 0.5]))
    for _ in range(1000):
        loop.tick()
    dt = sim.period_s
    worst, sideways = 0.0, 0.0
    for a, b in zip(probe.ticks[:-1], probe.ticks[1:], strict=True):
        omega = a.base_twist_base[1]
        if a.mode != "pull" or abs(omega) < 0.05:
            continue
        th = a.base_pose_world[2]
        R = np.array([[math.cos(th), -math.sin(th), 0], [math.sin(th), math.cos(th), 0], [0, 0, 1]])
        measured = (b.tcp_position_world_m - a.tcp_position_world_m) / dt
        f = (a.wrench_ext_base + a.wrench_feedback_base)[:3]
        predicted = R @ (np.array([a.base_twist_base[0], 0.0, 0.0]) + f / 40.0)
        worst = max(worst, float(np.linalg.norm(measured - predicted)))
        p_base = R.T @ (a.tcp_position_world_m - np.r_[a.base_pose_world[:2], 0.0])
        sideways = max(sideways, float(np.linalg.norm(np.cross([0, 0, omega], p_base))))
    return worst, sideways


def test_base_rotation_does_not_push_the_ee_sideways_in_the_world_frame() -> None:
    """Eq. 8, measured in Σ_W: with compensation the EE moves as pulled plus the base's
    translation; without it, it also swings with θ̇ ẑ × p_E."""
    err_on, swing = _world_velocity_error(compensate=True)
    err_off, _ = _world_velocity_error(compensate=False)
    assert swing > 0.05  # the base really turns: ≥ 5 cm/s of swing to cancel
    assert err_on < 0.05 * swing
    assert err_off > 0.5 * swing
