"""The shoulder guard wired into the controller step (teachapp extension, not in the paper).

Oracles: the closed form S(q) = a2 cos q2 + a3 cos(q2+q3) + d5 sin(q2+q3+q4) and its finite
difference along the commanded q̇; Eq. 9 of the paper (w̃_fb = w̃_s + w̃_q3 + w̃_q5) when the guard
is off; the simulator's own protective stop and measured |S| in closed loop.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from teachapp.control.params import ControllerParams
from teachapp.control.step import Controller
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.records import EventRecord, TickRecord, WaypointRecord
from teachapp.robot.operator import WrenchProfileHand
from teachapp.robot.sim import SimulatedChimera, start_pose_behind
from teachapp.runtime.loop import ControlLoop
from teachapp.safety.config import SafetyConfig
from teachapp.safety.supervisor import SafetySupervisor

DESC = RobotDescription.named("chimera-ur10")
ARM = DESC.arm
T_S = ControllerParams().t_shoulder_m  # 0.15 m
K_S = ControllerParams().k_shoulder_n_m  # 300 N/m


def shoulder_closed_form_m(q: np.ndarray) -> float:
    """S(q) [m], written out from the DH parameters (CONTROL_SPEC.md §2.2)."""
    q2, q3, q4 = float(q[1]), float(q[2]), float(q[3])
    return ARM.a2 * math.cos(q2) + ARM.a3 * math.cos(q2 + q3) + ARM.d5 * math.sin(q2 + q3 + q4)


class Probe:
    """An in-memory sink."""

    def __init__(self) -> None:
        self.ticks: list[TickRecord] = []
        self.events: list[EventRecord] = []

    def log_tick(self, tick: TickRecord) -> None:
        self.ticks.append(tick)

    def log_event(self, event: EventRecord) -> None:
        self.events.append(event)

    def log_waypoint(self, waypoint: WaypointRecord) -> None:
        pass


# --- the guard alone, at random poses near the shoulder singularity -------------------------
GUARD_ONLY = ControllerParams(
    shoulder_guard=True,
    elbow_guard=False,
    wrist_guard=False,
    r_inner_m=1e-3,  # UR-Mode everywhere that matters: no spring, no base motion
    r_outer_m=10.0,
)


@settings(max_examples=80, deadline=None)
@given(
    q1=st.floats(-3.0, 3.0),
    q2=st.floats(-3.0, 0.0),
    phi=st.floats(-math.pi, math.pi),
    s_target=st.floats(-0.95 * T_S, 0.95 * T_S),
    elbow_branch=st.booleans(),
    q5=st.floats(-2.4, -0.7),
    q6=st.floats(-3.0, 3.0),
    profile=st.sampled_from(["linear", "barrier"]),
)
def test_shoulder_guard_alone_increases_abs_s(
    q1, q2, phi, s_target, elbow_branch, q5, q6, profile
) -> None:
    """With the shoulder guard on, zero operator wrench and no other guard or spring, at poses
    with |S| < t_S, the step's q̇ moves P56 away from the cylinder: d|S|/dt > 0, with dS/dq · q̇
    by central differences of the closed-form S(q).

    Poses are built to have S ≈ s_target: φ = q2+q3+q4 drawn, q3 solved from
    a2 cos q2 + a3 cos(q2+q3) = s_target − d5 sin φ. Excluded: |S| < 2 mm (sign of S undefined,
    and det J ∝ S), |sin q3| < 0.2 and (by the drawn range) |sin q5| < 0.6, where J⁻¹ is so
    ill-conditioned that the finite difference is not a trustworthy oracle. The law itself needs
    no such restriction: ω = 0, so P56 moves with the EE, horizontally along e_ρ.
    """
    c = (s_target - ARM.d5 * math.sin(phi) - ARM.a2 * math.cos(q2)) / ARM.a3
    assume(abs(c) <= 1.0)
    q23 = math.acos(c) * (1.0 if elbow_branch else -1.0)
    q3 = math.remainder(q23 - q2, 2.0 * math.pi)
    q4 = math.remainder(phi - q23, 2.0 * math.pi)
    q = np.array([q1, q2, q3, q4, q5, q6])
    s = shoulder_closed_form_m(q)
    assume(2e-3 < abs(s) < T_S and abs(math.sin(q3)) > 0.2)

    controller = Controller(DESC, GUARD_ONLY.model_copy(update={"guard_profile": profile}))
    command, diag = controller.step(q, np.zeros(6))
    assert not diag.jacobian_singular
    assert diag.shoulder_guard_active
    assert not diag.elbow_guard_active and not diag.wrist_guard_active
    np.testing.assert_allclose(diag.wrench_feedback_base, diag.wrench_shoulder_base, atol=1e-12)
    assert diag.wrench_shoulder_base[2] == 0.0  # horizontal
    assert command.base_v_m_s == 0.0 and command.base_omega_rad_s == 0.0

    qd = np.asarray(command.qd_rad_s, dtype=float)
    h = 1e-7 / max(1.0, float(np.abs(qd).max()))
    ds_dt = (shoulder_closed_form_m(q + h * qd) - shoulder_closed_form_m(q - h * qd)) / (2 * h)
    assert math.copysign(1.0, s) * ds_dt > 0.0


def test_shoulder_guard_off_by_default_is_the_papers_step() -> None:
    """Default parameters: the guard is off, its wrench is zero at a pose deep inside t_S, and
    w̃_fb = w̃_s + w̃_q3 + w̃_q5 exactly (Eq. 9); with the guard on at the same pose and wrench,
    the command differs (so the switch is what removes it)."""
    assert ControllerParams().shoulder_guard is False
    q = start_pose_behind(DESC, q2_rad=-1.2, q3_rad=1.5, q4_rad=-1.0, q5_rad=-1.2)
    wrench = np.array([5.0, -3.0, 2.0, 0.1, 0.0, -0.2])
    off = Controller(DESC, ControllerParams())
    on = Controller(DESC, ControllerParams(shoulder_guard=True, t_shoulder_m=1.0))
    cmd_off, d_off = off.step(q, wrench)
    cmd_on, d_on = on.step(q, wrench)
    assert abs(d_off.shoulder_m) < 1.0  # inside the (widened) threshold
    assert not d_off.shoulder_guard_active and d_on.shoulder_guard_active
    assert np.all(d_off.wrench_shoulder_base == 0.0)
    total = d_off.wrench_spring_base + d_off.wrench_elbow_base + d_off.wrench_wrist_base
    np.testing.assert_allclose(d_off.wrench_feedback_base, total, rtol=0, atol=1e-12)
    assert not np.allclose(cmd_on.qd_rad_s, cmd_off.qd_rad_s)


def test_straight_pull_scenario_unchanged_with_the_guard_off() -> None:
    """The paper's straight pull run with the default parameters and with the guard off but
    absurd shoulder parameters (t_S = 5 m, k_S = 10⁵ N/m) gives bit-identical ticks: off means
    the guard takes no part; every tick's shoulder wrench is zero and the guard never engages."""
    from teachapp.scenarios.runner import run_scenario

    odd = ControllerParams(t_shoulder_m=5.0, k_shoulder_n_m=1e5)
    a = run_scenario("straight-pull", keep_ticks=True)
    b = run_scenario("straight-pull", keep_ticks=True, params=odd)
    ticks_a, ticks_b = a.stats.ticks, b.stats.ticks
    assert len(ticks_a) == len(ticks_b) > 0
    for ta, tb in zip(ticks_a, ticks_b, strict=True):
        assert np.array_equal(ta.q_rad, tb.q_rad)
        assert np.array_equal(ta.base_pose_world, tb.base_pose_world)
        assert not ta.shoulder_guard_active
        assert not np.any(ta.wrench_shoulder_base)


# --- closed loop ----------------------------------------------------------------------------
PUSH_N = 10.0  # [N] toward axis 1, horizontal
HOLD_S = 5.0  # [s]


def push_toward_axis_1(shoulder_guard: bool) -> tuple[float, int, Probe]:
    """(min |S| [m], ticks in protective stop, probe): r_i = 0.2 m, the EE (behind the arm base
    on the base's x axis) pushed with 10 N along +x, toward axis 1, for 5 s."""
    sim = SimulatedChimera(DESC, q0_rad=start_pose_behind(DESC))
    hand = np.array([PUSH_N, 0.0, 0.0, 0.0, 0.0, 0.0])
    sim.set_operator(WrenchProfileHand(hand, start_s=0.1, ramp_s=0.2, hold_s=HOLD_S))
    params = ControllerParams(r_inner_m=0.2, shoulder_guard=shoulder_guard)
    probe = Probe()
    loop = ControlLoop(DESC, params, sim, sinks=[probe])
    loop.start()
    for _ in range(round((HOLD_S + 0.5) / sim.period_s)):
        loop.tick()
    loop.close()
    s_min = min(abs(t.shoulder_m) for t in probe.ticks)
    stops = sum(t.protective_stop for t in probe.ticks)
    return s_min, stops, probe


def test_closed_loop_shoulder_guard_keeps_s_off_the_singularity() -> None:
    """Closed loop (SimulatedChimera + ControlLoop, r_i = 0.2 m, 10 N toward axis 1): with the
    shoulder guard, |S| stays above 0.1 m (the linear guard's balance t_S − F/k_S = 0.117 m for
    the full 10 N along e_ρ, less a margin) without a protective stop, the tick records carry
    its wrench and the loop emits 'shoulder guard engaged'; without it |S| falls below 0.05 m
    (or the robot stops)."""
    s_min_on, stops_on, probe = push_toward_axis_1(True)
    assert stops_on == 0
    assert s_min_on > 0.1
    assert T_S - PUSH_N / K_S > 0.1  # the stated minimum is below the closed-form balance
    active = [t for t in probe.ticks if t.shoulder_guard_active]
    assert active and all(np.linalg.norm(t.wrench_shoulder_base[:2]) > 0.0 for t in active)
    assert all(abs(t.shoulder_m) < T_S for t in active)
    assert any("shoulder guard engaged" in e.text for e in probe.events if e.kind == "guard")

    s_min_off, stops_off, _ = push_toward_axis_1(False)
    assert s_min_off < 0.05 or stops_off > 0


def test_halt_makes_the_supervisor_start_from_rest() -> None:
    """halt() tells the supervisor the robot stopped (stop_now): its limiter forgets the last
    (moving) command at once, and after halt() + resume() with no tick in between the first
    command obeys the acceleration limit from rest, |q̇| ≤ q̈_max · dt per joint. (The simulator
    also reports q̇ = 0 after its stop, which the limiter detects by itself; the first check is
    the one that holds for a backend whose reported q̇ lags.)"""
    sim = SimulatedChimera(DESC, q0_rad=start_pose_behind(DESC))
    sim.set_operator(WrenchProfileHand(np.array([0.0, 15.0, 0.0, 0.0, 0.0, 0.0]), ramp_s=0.2))
    config = SafetyConfig()
    supervisor = SafetySupervisor(DESC, config, sim.period_s)
    loop = ControlLoop(DESC, ControllerParams(), sim, supervisor=supervisor)
    loop.start()
    for _ in range(400):
        tick = loop.tick()
    qd_moving = np.abs(tick.qd_rad_s)
    accel_step = np.array(config.joint_accel_max_rad_s2) * sim.period_s
    assert np.any(qd_moving > 2.0 * accel_step)  # it was moving faster than one step from rest
    assert any(supervisor.limiter.u_prev)
    loop.halt()
    assert not any(supervisor.limiter.u_prev)
    loop.resume()
    tick = loop.tick()
    assert np.all(np.abs(tick.qd_rad_s) <= accel_step * (1 + 1e-9))
    loop.close()
