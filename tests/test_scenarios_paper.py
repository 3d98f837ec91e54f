"""The paper's experiments (Section 4) on the simulated CHIMERA: the behaviour of each figure.

One run per scenario (module-scoped fixtures), several properties checked on each.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from teachapp.recording.records import TickRecord
from teachapp.scenarios.runner import ScenarioResult, run_scenario

R_I, R_O, T3, T5_HI = 0.48, 0.8, 1.2, -0.6  # Table 1


def run(name: str, guards: bool = True) -> ScenarioResult:
    return run_scenario(name, guards=guards, keep_ticks=True)


def after(result: ScenarioResult, t_s: float) -> list[TickRecord]:
    return [t for t in result.ticks if t.t_ns * 1e-9 >= t_s]


@pytest.fixture(scope="module")
def pull() -> ScenarioResult:
    return run("straight-pull")


@pytest.fixture(scope="module")
def push() -> ScenarioResult:
    return run("straight-push")


@pytest.fixture(scope="module")
def curved() -> ScenarioResult:
    return run("curved-pull")


@pytest.fixture(scope="module")
def elbow_on() -> ScenarioResult:
    return run("elbow")


@pytest.fixture(scope="module")
def elbow_off() -> ScenarioResult:
    return run("elbow", guards=False)


@pytest.fixture(scope="module")
def wrist_on() -> ScenarioResult:
    return run("wrist")


@pytest.fixture(scope="module")
def wrist_off() -> ScenarioResult:
    return run("wrist", guards=False)


def test_straight_pull_backs_the_base_toward_the_operator_without_turning(
    pull: ScenarioResult,
) -> None:
    """Fig. 5: UR → Pull; the base moves along −x_W (toward the operator), θ stays ≈ 0."""
    assert pull.stats.modes[:2] == ["ur", "pull"]
    x, y, _ = pull.ticks[-1].base_pose_world
    assert x < -1.5 and abs(y) < 1e-3
    assert pull.stats.theta_max_abs_rad < 1e-3
    assert not pull.protective_stops


def test_after_the_pull_is_released_the_base_stops_and_the_ee_returns_to_r_o(
    pull: ScenarioResult,
) -> None:
    """Released: base twist zero at once; r falls back to the outer circle (spring, Eq. 10)."""
    settled = after(pull, pull.released_s + 0.01)
    assert all(t.base_twist_base[0] == 0.0 and t.base_twist_base[1] == 0.0 for t in settled)
    assert settled[-1].r_m == pytest.approx(R_O, abs=1e-3)
    assert max(t.r_m for t in pull.ticks) > R_O + 0.1  # it really was outside
    assert [w.label for w in pull.stats.waypoints] == ["end of hold", "settled"]


def test_straight_push_moves_the_base_away_and_the_ee_returns_to_r_i(push: ScenarioResult) -> None:
    """Fig. 6: UR → Push; base along +x_W (away from the operator), straight; released → r_i."""
    assert push.stats.modes[:2] == ["ur", "push"]
    x, y, _ = push.ticks[-1].base_pose_world
    assert x > 1.0 and abs(y) < 1e-3 and push.stats.theta_max_abs_rad < 1e-3
    settled = after(push, push.released_s + 0.01)
    assert all(t.base_twist_base[0] == 0.0 for t in settled)
    assert settled[-1].r_m == pytest.approx(R_I, abs=1e-3)
    assert min(t.r_m for t in push.ticks) < R_I - 0.03


def test_curved_pull_turns_the_base_toward_the_pull_ever_slower(curved: ScenarioResult) -> None:
    """Fig. 7: the base turns so its rear faces the pull; |θ̇| falls as it lines up."""
    hold = [t for t in curved.ticks if t.mode == "pull" and t.t_ns * 1e-9 < curved.released_s]
    omega = np.array([t.base_twist_base[1] for t in hold])
    theta = np.array([t.base_pose_world[2] for t in hold])
    pull_dir = math.radians(180.0 - 35.0)  # the hand pulls toward 145° in Σ_W
    misalign = np.abs(
        np.array([math.remainder(th + math.pi - pull_dir, 2 * math.pi) for th in theta])
    )
    assert theta[-1] < -0.3  # rear (θ + π) turned from 180° toward 145°
    assert misalign[-1] < 0.5 * misalign[0]
    peak = int(np.argmax(np.abs(omega)))
    assert abs(omega[-1]) < 0.5 * abs(omega[peak])
    tail = np.abs(omega[peak:])
    assert np.all(np.diff(tail[:: max(1, len(tail) // 20)]) <= 1e-9)  # monotone decay


def test_a_vertical_pull_never_moves_the_base(elbow_on: ScenarioResult) -> None:
    """The elbow scenario pulls straight up: the base never moves (§3.3, horizontal force only)."""
    # Only the round-off of the sensor transform (~1e-16 N) reaches the projection.
    assert elbow_on.stats.base_travel_m < 1e-12
    assert all(abs(t.f_mir_n) < 1e-12 and abs(t.tau_mir_nm) < 1e-12 for t in elbow_on.ticks)


def test_elbow_guard_keeps_clear_of_the_stretched_elbow_and_settles_at_t3(
    elbow_on: ScenarioResult,
) -> None:
    """Fig. 8a/9: guard on — no stop, |q3| stays well away from 0, released → |q3| = t3."""
    assert not elbow_on.protective_stops
    q3 = np.array([t.q_rad[2] for t in elbow_on.ticks])
    assert np.min(np.abs(q3)) > 0.5
    assert abs(q3[-1]) == pytest.approx(T3, abs=0.01)
    assert any(t.elbow_guard_active for t in elbow_on.ticks)


def test_without_the_elbow_guard_the_arm_runs_into_a_protective_stop(
    elbow_off: ScenarioResult, elbow_on: ScenarioResult
) -> None:
    """Fig. 8b: guard off — q̇3 grows as q3 → 0 until the UR speed limit stops the robot."""
    [stop] = elbow_off.protective_stops
    assert "joint" in stop or "singularity" in stop
    min_off = min(abs(t.q_rad[2]) for t in elbow_off.ticks)
    min_on = min(abs(t.q_rad[2]) for t in elbow_on.ticks)
    assert min_off < 0.6 * min_on
    before_stop = [t for t in elbow_off.ticks if not t.protective_stop]
    qd3 = np.abs([t.qd_cmd_rad_s[2] for t in before_stop])
    assert qd3[-1] > 3.0 * np.median(qd3[qd3 > 0])


def test_wrist_guard_holds_q5_off_zero_and_settles_at_t5_hi(wrist_on: ScenarioResult) -> None:
    """Fig. 10a: guard on — no stop, |q5| stays clear of 0, released → q5 = t5,hi."""
    assert not wrist_on.protective_stops
    q5 = np.array([t.q_rad[4] for t in wrist_on.ticks])
    assert np.max(q5) < -0.3
    assert q5[-1] == pytest.approx(T5_HI, abs=0.01)
    # While engaged the guard's torque opposes the operator's (Section 4.5): negative dot product.
    engaged = [t for t in wrist_on.ticks if t.wrist_guard_active and np.any(t.wrench_ext_base)]
    assert engaged
    dots = [float(t.wrench_ext_base[3:] @ t.wrench_wrist_base[3:]) for t in engaged]
    assert np.median(dots) < 0.0


def test_without_the_wrist_guard_q5_runs_toward_zero_into_a_protective_stop(
    wrist_off: ScenarioResult, wrist_on: ScenarioResult
) -> None:
    """Fig. 10b: guard off — q5 approaches 0, wrist rates blow up, the robot stops."""
    [stop] = wrist_off.protective_stops
    assert "joint" in stop or "singularity" in stop
    assert wrist_off.stats.min_wrist < 0.5 * wrist_on.stats.min_wrist


def test_a_fixed_direction_push_jackknifes_the_base() -> None:
    """Push-Mode is a pushed trailer: a 20 N push of fixed direction turns the base away from
    straight within seconds (CONTROL_SPEC.md §4), where the spring-hand push stays straight."""
    from teachapp.control.params import ControllerParams
    from teachapp.kinematics.mobile_manipulator import RobotDescription
    from teachapp.robot.operator import WrenchProfileHand
    from teachapp.robot.sim import SimulatedChimera
    from teachapp.runtime.loop import ControlLoop

    desc = RobotDescription.named("chimera-ur10")
    hand = WrenchProfileHand(np.array([20.0, 0, 0, 0, 0, 0]), start_s=0.2, ramp_s=0.3, hold_s=6.0)
    sim = SimulatedChimera(desc, operator=hand)
    loop = ControlLoop(desc, ControllerParams(), sim)
    loop.start()
    thetas = [abs(loop.tick().base_pose_world[2]) for _ in range(3000)]
    assert max(thetas[:500]) < 1e-3  # straight at first: only integration error seeds it
    assert max(thetas) > 0.3
