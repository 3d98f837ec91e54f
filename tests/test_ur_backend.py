"""The UR backend with the real ur_rtde 1.6.5 client against the UR controller emulator (its own
process, its own loopback address): connect checks, state, speedJ, the watchdog, every
injected state halting the control loop with nothing resuming, the recovery sequence."""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from multiprocessing.connection import Connection

import numpy as np
import pytest

from teachapp.control.params import ControllerParams
from teachapp.errors import RobotError
from teachapp.kinematics.mobile_manipulator import RobotDescription, T_base_arm
from teachapp.recording.records import TickRecord
from teachapp.robot.backend import RobotCommand, RobotCondition, RobotState
from teachapp.robot.operator import WrenchProfileHand
from teachapp.robot.sim import SimulatedChimera
from teachapp.robot.ur.backend import URBackend
from teachapp.robot.ur.setup import URSetup
from teachapp.runtime.loop import ControlLoop
from teachapp.runtime.priority import CONTROL_PRIORITY, set_fifo_priority
from tests.ur_emulator_helpers import Emulator, ur_emulator

# Robot emulators and control loops with real-time deadlines (the UR's 40 ms watchdog): `make
# test` runs these modules alone, one test at a time, after the parallel phase.
pytestmark = pytest.mark.realtime

Q0 = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
DESC = RobotDescription.named("ur10e")
PULL = "0,0,15,0,0,0"  # [N] upwards on the tool, Σ_M at the TCP


def t_s(state: RobotState) -> float:
    return state.t_ns * 1e-9


@contextmanager
def real_time() -> Iterator[None]:
    """The calling thread (and the threads ur_rtde starts from it) at the control process's
    SCHED_FIFO priority, as teachapp runs its control thread; normal again afterwards."""
    set_fifo_priority(0, CONTROL_PRIORITY)
    try:
        yield
    finally:
        if hasattr(os, "sched_setscheduler"):
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


@contextmanager
def connected(emu: Emulator, **setup: object) -> Iterator[URBackend]:
    backend = URBackend(DESC, URSetup(host=emu.host, **setup))  # type: ignore[arg-type]
    try:
        with real_time():
            backend.connect()
    except RobotError as exc:
        raise AssertionError(f"connect failed: {exc}\nemulator:\n{emu.log()}") from None
    try:
        with real_time():
            yield backend
    finally:
        backend.disconnect()


@contextmanager
def looping(emu: Emulator) -> Iterator[tuple[ControlLoop, URBackend]]:
    """A control loop on the UR backend, connected by ``loop.start()`` as the runtime does.

    The test's thread runs at the control thread's real-time priority, as in teachapp."""
    backend = URBackend(DESC, URSetup(host=emu.host))
    loop = ControlLoop(DESC, ControllerParams(), backend)
    try:
        with real_time():
            loop.start()
    except RobotError as exc:
        raise AssertionError(f"connect failed: {exc}\nemulator:\n{emu.log()}") from None
    try:
        with real_time():
            yield loop, backend
    finally:
        loop.close()


def feed(backend: URBackend, qd: np.ndarray, until_s: float) -> list[RobotState]:
    """Read and command every ~2 ms until the robot's clock passes ``until_s``."""
    states = []
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        state = backend.read_state()
        states.append(state)
        if t_s(state) >= until_s:
            break
        backend.send_command(RobotCommand(qd_rad_s=qd))
        time.sleep(0.002)
    return states


def run_loop(loop: ControlLoop, until_s: float, wall_s: float = 30.0) -> list[TickRecord]:
    """Tick every ~2 ms until the robot's clock passes ``until_s`` (or ``wall_s`` passed: a lost
    link's clock stands still)."""
    ticks = []
    deadline = time.monotonic() + wall_s
    while time.monotonic() < deadline:
        tick = loop.tick()
        ticks.append(tick)
        if tick.t_ns * 1e-9 >= until_s:
            break
        time.sleep(0.002)
    return ticks


def test_connect_reads_state_uploads_script_arms_watchdog_tares() -> None:
    """connect(): the state is the emulator's (start pose, OK, fixed base at the origin), the
    control script runs once, the watchdog is armed at 25 Hz and the FT sensor tared."""
    with ur_emulator() as emu, connected(emu) as backend:
        state = backend.read_state()
        np.testing.assert_allclose(state.q_rad, Q0)
        assert state.status.ok and not state.protective_stop
        np.testing.assert_array_equal(state.base_pose_world, np.zeros(3))
        assert backend.period_s == pytest.approx(0.002)
        assert emu.wait_for("zero_ftsensor()")
        assert emu.count("program 'rtde_control' running") == 1
        assert emu.count("watchdog on") == 0  # armed by the first command, not before
        backend.send_command(RobotCommand.zero())
        assert emu.wait_for("watchdog on input_int_register_0 at 25 Hz")


def test_speedj_moves_the_arm_at_the_commanded_speed() -> None:
    """send_command(q̇) is applied as sent (fixed base: no base motion) and joint 6 advances at
    the commanded 0.2 rad/s in the robot's clock."""
    with ur_emulator() as emu, connected(emu) as backend:
        qd = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.2])
        applied = backend.send_command(RobotCommand(qd_rad_s=qd, base_v_m_s=0.3))
        np.testing.assert_array_equal(applied.qd_rad_s, qd)
        assert applied.base_v_m_s == 0.0
        t0 = t_s(backend.read_state())
        states = feed(backend, qd, t0 + 0.8)
        a, b = states[len(states) // 2], states[-1]
        rate = (b.q_rad[5] - a.q_rad[5]) / (t_s(b) - t_s(a))
        assert rate == pytest.approx(0.2, rel=0.03)
        assert not b.protective_stop


def test_hand_wrench_reads_as_the_simulator_reads_it() -> None:
    """A hand wrench on the emulator (Σ_M, at the TCP) reaches the controller as the sensor
    reading the simulator's sensor model gives for the same wrench at the same pose."""
    w_arm = np.array([4.0, -6.0, 12.0, 0.3, -0.2, 0.5])
    spec = ",".join(map(str, w_arm)) + "@3-60"
    with ur_emulator("--hand-wrench", spec) as emu, connected(emu) as backend:
        assert t_s(backend.read_state()) < 2.8, "tared after the hand acted: too slow a start"
        states = feed(backend, np.zeros(6), 3.3)
        got = states[-1].wrench_sensor
    R_base_arm = np.array(T_base_arm(DESC.mount).rotation)
    w_base = np.concatenate([R_base_arm @ w_arm[:3], R_base_arm @ w_arm[3:]])
    hand = WrenchProfileHand(w_base, start_s=0.0, ramp_s=0.0, hold_s=1e9)
    sim = SimulatedChimera(DESC, q0_rad=Q0, operator=hand)
    sim.connect()
    sim.send_command(RobotCommand.zero())
    np.testing.assert_allclose(got, sim.read_state().wrench_sensor, atol=1e-9)


@pytest.mark.strict_timing
def test_watchdog_stops_the_arm_when_teachapp_stops_commanding() -> None:
    """teachapp hanging (no command after moving): the emulator's watchdog stops the program
    within its period, the arm comes to rest and the backend reports the program stopped."""
    with ur_emulator(strict_watchdog=True) as emu, connected(emu) as backend:
        t0 = t_s(backend.read_state())
        qd = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.3])
        moving = feed(backend, qd, t0 + 0.4)[-1]
        assert moving.qd_rad_s[5] == pytest.approx(0.3)
        time.sleep(0.5)  # the hang
        assert emu.wait_for("watchdog: input_int_register_0 not updated")
        state = backend.read_state()
        np.testing.assert_allclose(state.qd_rad_s, np.zeros(6), atol=1e-12)
        assert state.protective_stop
        assert state.status.condition is RobotCondition.PROGRAM_STOPPED


EVENTS = [
    ("protective-stop", RobotCondition.PROTECTIVE_STOP),
    ("safeguard-stop", RobotCondition.SAFEGUARD_STOP),
    ("emergency-stop", RobotCondition.EMERGENCY_STOP),
    ("fault", RobotCondition.FAULT),
    ("reduced-mode", RobotCondition.REDUCED_MODE),
    ("local-mode", RobotCondition.LOCAL_MODE),
    ("program-stop", RobotCondition.PROGRAM_STOPPED),
    ("freedrive", RobotCondition.PROGRAM_STOPPED),
    ("speed-slider", RobotCondition.SPEED_SLIDER),
    ("connection-drop", RobotCondition.CONNECTION_LOST),
]


HAND_S, EVENT_S = 1.5, 2.0  # [s] on the emulator's clock


def _halts_and_holds(
    loop: ControlLoop, backend: URBackend, condition: RobotCondition, log: Callable[[], str]
) -> None:
    """The checks of the injected-state tests on a connected loop (``log``: the emulator's
    output so far, for the messages): the pull moves the arm, the state is reported with its
    condition, every tick from the first halted one on is halted and the arm stays put."""
    # The emulator's clock starts when it is ready; connecting takes ~0.1 s of it (idle
    # machine), so the hand starts pulling well after the tare, and the event comes once the
    # pull moves the arm; from the first halted tick on (100 ticks at least) every tick is halted.
    assert t_s(backend.read_state()) < HAND_S, "tared after the hand acted: too slow a start"
    before = run_loop(loop, EVENT_S - 0.1)
    assert not before[-1].protective_stop, (backend.read_state().status, log())
    assert float(np.abs(before[-1].qd_rad_s).max()) > 1e-3, "the pull must move the arm"
    after = run_loop(loop, EVENT_S + 0.6, wall_s=1.5)
    state = backend.read_state()
    assert state.protective_stop
    assert state.status.condition is condition, state.status
    first = next(k for k, t in enumerate(after) if t.protective_stop)
    halted = after[first:]
    t_halt = halted[0].t_ns * 1e-9
    wall_end = time.monotonic() + 1.5
    # 0.6 s of the robot's clock, not a tick count: a loaded machine ticks slower than 500 Hz.
    while halted[-1].t_ns * 1e-9 < t_halt + 0.6 and time.monotonic() < wall_end:
        halted.append(loop.tick())
        time.sleep(0.002)
    assert all(t.protective_stop for t in halted)  # from the first halted tick on
    # Past any stop ramp; a lost link's clock stands still: then the last 100 ticks.
    late = [t for t in halted if t.t_ns * 1e-9 >= t_halt + 0.4] or halted[-100:]
    assert len(late) >= 10, [t.t_ns for t in halted[-3:]]
    np.testing.assert_allclose(late[-1].q_rad, late[0].q_rad, atol=1e-9)


def _injected_args(event: str) -> tuple[str, ...]:
    return ("--hand-wrench", f"{PULL}@{HAND_S}-60", "--inject", f"{event}@{EVENT_S}")


@pytest.mark.parametrize(("event", "condition"), [e for e in EVENTS if e[0] != "connection-drop"])
def test_injected_state_halts_the_loop_and_nothing_resumes(
    event: str, condition: RobotCondition
) -> None:
    """Hand guiding under a steady pull: the injected state is reported with its condition,
    the control loop commands zero from then on and the arm stays put while the pull goes on."""
    with ur_emulator(*_injected_args(event)) as emu, looping(emu) as (loop, backend):
        _halts_and_holds(loop, backend, condition, emu.log)
        assert "power on" not in emu.log() and "brake release" not in emu.log()


CRASHES = (-signal.SIGSEGV, -signal.SIGABRT)
"""The exit codes of a process that a crash inside a native client library ended."""


def _dropped_in_a_process_of_its_own(host: str, report: Connection) -> None:
    """The control loop of :func:`test_a_dropped_connection_halts_the_loop_and_nothing_resumes`,
    in the process of its own that test starts: sends "ok" or what failed."""
    try:
        backend = URBackend(DESC, URSetup(host=host))
        loop = ControlLoop(DESC, ControllerParams(), backend)
        with real_time():
            loop.start()
            try:
                _halts_and_holds(
                    loop, backend, RobotCondition.CONNECTION_LOST, lambda: "(in the test's log)"
                )
            finally:
                loop.close()
    except BaseException as exc:
        report.send(f"{type(exc).__name__}: {exc}")
    else:
        report.send("ok")


def test_a_dropped_connection_halts_the_loop_and_nothing_resumes() -> None:
    """As above for a connection drop, with the control loop in a process of its own.

    ur_rtde 1.6.5 can crash the process whose link drops (docs/hardware.md, "A lost connection
    can crash the control process"); here that took down a test worker. So the loop runs in a
    child process, and the one other end accepted is that crash (SIGSEGV or SIGABRT), after
    which the emulator's RTDE watchdog must stop the program (the arm at rest). Nothing
    resumes either way."""
    with ur_emulator(*_injected_args("connection-drop")) as emu:
        ctx = multiprocessing.get_context("spawn")
        reader, writer = ctx.Pipe(duplex=False)
        child = ctx.Process(target=_dropped_in_a_process_of_its_own, args=(emu.host, writer))
        child.start()
        writer.close()
        child.join(120.0)
        if child.is_alive():
            child.kill()
            child.join()
            raise AssertionError("the control loop's process did not finish in 120 s")
        try:
            outcome = reader.recv() if reader.poll() else None
        except EOFError:  # the child ended without a word
            outcome = None
        if outcome is None and child.exitcode in CRASHES:
            assert emu.wait_for("stopped: RTDE watchdog", timeout_s=10.0), emu.log()
        else:
            assert outcome == "ok", (outcome, child.exitcode, emu.log())
            assert child.exitcode == 0, child.exitcode
        assert "power on" not in emu.log() and "brake release" not in emu.log()


def test_recovery_only_on_reset_after_urs_5_s() -> None:
    """After a protective stop: unlocked elsewhere (the pendant), teaching still does not
    resume; reset before UR's 5 s is refused; after it: unlock, script uploaded again, watchdog
    armed again, re-tare, and commands move the arm again."""
    with ur_emulator("--inject", "protective-stop@1") as emu, connected(emu) as backend:
        assert t_s(backend.read_state()) < 1.0, "connected after the stop: too slow a start"
        states = feed(backend, np.zeros(6), 1.3)
        watchdog = [line for line in emu.lines if "watchdog" in line]
        assert states[-1].status.condition is RobotCondition.PROTECTIVE_STOP, watchdog
        with pytest.raises(RobotError, match="5 s"):
            backend.reset_protective_stop()
        time.sleep(5.2)
        assert backend.read_state().protective_stop  # still latched: nothing resumes alone
        backend.reset_protective_stop()
        qd = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.2])
        t0 = t_s(backend.read_state())
        end = feed(backend, qd, t0 + 0.5)[-1]
        assert emu.wait_for("dashboard: 'unlock protective stop'")
        assert emu.wait_for("program 'rtde_control' running", n=2)
        assert emu.wait_for("watchdog on input_int_register_0", n=2)
        assert emu.wait_for("zero_ftsensor()", n=2)
        assert emu.count("dashboard: 'unlock protective stop'") == 1
        assert end.status.ok and not end.protective_stop
        assert end.qd_rad_s[5] == pytest.approx(0.2)
        assert "power on" not in emu.log() and "brake release" not in emu.log()


def test_cb3_is_refused() -> None:
    """A CB3 (controller 3.15: 125 Hz, no FT sensor) is refused with a line naming it."""
    with ur_emulator("--controller", "3.15") as emu:
        with pytest.raises(RobotError, match=r"CB3 .*e-series"):
            URBackend(DESC, URSetup(host=emu.host)).connect()
        assert emu.wait_for("dashboard: 'PolyscopeVersion'")
        time.sleep(0.3)
        assert emu.count("program") == 0  # nothing was uploaded


def test_payload_mismatch_is_refused_naming_both_values() -> None:
    """The robot's payload (0 kg) against teachapp's 2.5 kg: refused, one line, both values,
    before any script is uploaded."""
    with ur_emulator() as emu:
        with pytest.raises(RobotError, match=r"robot is set to 0\.000 kg.*2\.500 kg") as err:
            URBackend(DESC, URSetup(host=emu.host, payload_kg=2.5)).connect()
        assert "\n" not in str(err.value)
        assert emu.wait_for("RTDE outputs")  # the receive interface read the payload
        time.sleep(0.3)
        assert emu.count("program 'rtde_control' running") == 0


def test_connect_to_nothing_names_the_address() -> None:
    """No controller at the address: RobotError naming the host and the dashboard port."""
    with pytest.raises(RobotError, match=r"127\.0\.0\.250:29999"):
        URBackend(DESC, URSetup(host="127.0.0.250")).connect()
