"""The whole ``serve`` stack on the UR controller emulator (a test double with its own rules,
docs/hardware.md), fixed base: the enabling input, and a hand wrench against the simulator.

The UR emulator runs with ``--clock program``: its hand wrench and injections count from the
start of teachapp's control script, so a slow start cannot tare a wrench away.
"""

from __future__ import annotations

import time
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.robot.operator import WrenchProfileHand
from teachapp.robot.sim import SimulatedChimera
from teachapp.robot.ur.backend import ur_backend
from teachapp.robot.ur.setup import URSetup
from teachapp.runtime.loop import ControlLoop
from teachapp.safety.config import SafetyConfig
from teachapp.safety.supervisor import SafetySupervisor
from teachapp.webapp.serve import TeachServer, start_teach_server
from teachapp.webapp.session import serve_default_params
from tests.ur_emulator_helpers import ur_emulator

# Robot emulators and control loops with real-time deadlines (the UR's 40 ms watchdog): `make
# test` runs these modules alone, one test at a time, after the parallel phase.
pytestmark = pytest.mark.realtime

DESC = RobotDescription.named("ur10e")
PARAMS = serve_default_params().model_copy(update={"fixed_base": True})
Q0 = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])  # the UR emulator's start pose [rad]
PULL_ARM_N = (0.0, 6.0, 0.0, 0.0, 0.0, 0.0)  # [N, N·m] on the tool at the TCP, Σ_M (= Σ_W here)


def _serve(setup: URSetup, tmp_path: Path, safety: SafetyConfig | None = None) -> TeachServer:
    return start_teach_server(
        desc=DESC,
        params=PARAMS,
        port=0,
        recordings_dir=tmp_path,
        token=None,
        backend_factory=partial(ur_backend, setup),
        safety=safety,
    )


def _samples(ts: TeachServer, until_s: float, timeout_s: float = 30.0) -> list[tuple[float, ...]]:
    """(t [s], |f_ext| [N], |q − q0| [rad], x, y, z [m]) of the ticks seen until the robot
    clock passed ``until_s`` after the first wrench, polled every 20 ms."""
    out: list[tuple[float, ...]] = []
    t_wrench: float | None = None
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        tick = ts.session.last_tick()
        if tick is not None and (not out or tick.t_ns * 1e-9 > out[-1][0]):
            f = float(np.linalg.norm(tick.wrench_ext_base[:3]))
            t = tick.t_ns * 1e-9
            dq = float(np.abs(np.array(tick.q_rad) - Q0).max())
            out.append((t, f, dq, *np.array(tick.tcp_position_world_m).tolist()))
            assert not tick.protective_stop, ts.session.last_event_text
            if t_wrench is None and f > 1.0:
                t_wrench = t
            if t_wrench is not None and t - t_wrench > until_s:
                return out
        time.sleep(0.02)
    raise AssertionError(f"timed out: {out[-3:]}")


def test_with_an_enabling_input_nothing_moves_until_it_is_held(tmp_path: Path) -> None:
    """A 6 N pull from 1 s, digital input 3 held from 4 s (robot clock after the script
    started): while the input is released the arm does not move although the wrench is
    measured; once it is held the arm moves, and the page's text says so."""
    with ur_emulator(
        "--clock", "program", "--hand-wrench=0,6,0,0,0,0@1-60", "--inject", "input3=on@4"
    ) as emu:
        ts = _serve(URSetup(host=emu.host, enable_input=3), tmp_path)
        try:
            samples = _samples(ts, until_s=4.5)
        finally:
            ts.close()
        assert emu.count("injected: input3=on") == 1
    # When the input went on, on the robot clock: the control loop's own event (the first tick
    # that read it held), not the test's polling, which a loaded machine can delay.
    (held,) = [e for e in ts.session.recent_events if e.kind == "enable_input" and "held" in e.text]
    t_held = held.t_ns * 1e-9
    pulled = [s for s in samples if s[1] > 1.0]
    before = [s for s in pulled if s[0] < t_held]
    after = [s for s in pulled if s[0] > t_held + 1.0]
    assert before and before[-1][0] - before[0][0] > 2.0  # pulled for seconds while released
    assert after
    assert max(s[2] for s in before) < 1e-6  # not a micro-radian while released
    assert after[-1][2] > 1e-3
    assert "enabling input held" in ts.session.last_event_text.get("enable_input", "")


def _velocity(samples: list[tuple[float, ...]], t_from: float, t_to: float) -> np.ndarray:
    window = np.array([s for s in samples if t_from <= s[0] <= t_to])
    assert len(window) >= 5
    t = window[:, 0]
    return np.array([np.polyfit(t, window[:, 3 + k], 1)[0] for k in range(3)])


def test_a_hand_wrench_moves_the_tcp_as_the_simulator_does(tmp_path: Path) -> None:
    """Fixed base, the same constant 6 N at the TCP: the TCP velocity from 0.5 s to 1.5 s
    after the wrench arrives, on the UR emulator through the whole serve stack, equals the
    simulator's (ControlLoop, same parameters and supervisor) within 10 % of its magnitude
    and 5° of direction. The emulator ramps speedj at 4 rad/s², the simulator follows the
    command at once: both are in steady state after 0.5 s."""
    # The supervisor's stale-sensor rule (no new FT sample for 3 ticks: the arm halts for
    # 0.2 s) is not what this compares, and this shared machine stalls the control process for
    # more than 6 ms often enough to halt the arm inside the window: 25 ticks (50 ms) here.
    with ur_emulator("--clock", "program", "--hand-wrench=0,6,0,0,0,0@1-60") as emu:
        ts = _serve(URSetup(host=emu.host), tmp_path, SafetyConfig(stale_ticks=25))
        try:
            samples = _samples(ts, until_s=1.6)
        finally:
            ts.close()
    t0 = next(s[0] for s in samples if s[1] > 1.0)
    v_ur = _velocity(samples, t0 + 0.5, t0 + 1.5)

    sim = SimulatedChimera(DESC, q0_rad=Q0)
    sim.set_operator(WrenchProfileHand(np.array(PULL_ARM_N), start_s=0.0, ramp_s=0.0, hold_s=9))
    loop = ControlLoop(
        DESC, PARAMS, sim, supervisor=SafetySupervisor(DESC, SafetyConfig(), sim.period_s)
    )
    loop.start()
    sim_samples = []
    for _ in range(int(1.6 / sim.period_s)):
        tick = loop.tick()
        sim_samples.append((tick.t_ns * 1e-9, 0.0, 0.0, *tick.tcp_position_world_m.tolist()))
    loop.close()
    v_sim = _velocity(sim_samples, 0.5, 1.5)
    assert np.linalg.norm(v_sim) > 0.05  # it moves: 4 N beyond the dead band over 40 N·s/m
    assert np.linalg.norm(v_ur - v_sim) <= 0.10 * np.linalg.norm(v_sim), (v_ur, v_sim)
    cos = float(v_ur @ v_sim) / float(np.linalg.norm(v_ur) * np.linalg.norm(v_sim))
    assert cos > np.cos(np.radians(5.0))
