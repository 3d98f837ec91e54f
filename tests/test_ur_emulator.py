"""The UR controller emulator against the real ur_rtde 1.6.5 client (and raw RTDE where the
client cannot show a rule without crashing). Every emulator runs in its own process on its own
loopback address."""

from __future__ import annotations

import itertools
import socket
import struct
import subprocess
import sys
import time

import pytest
import rtde_control
import rtde_receive

from teachapp.emulators.ur import rtde
from teachapp.emulators.ur.arm import EmulatedArm
from teachapp.emulators.ur.config import EmulatorConfig, HandWrench, Injection
from teachapp.errors import InvalidInputError
from tests.ur_emulator_helpers import REPO, ur_emulator

# Robot emulators and control loops with real-time deadlines (the UR's 40 ms watchdog): `make
# test` runs these modules alone, one test at a time, after the parallel phase.
pytestmark = pytest.mark.realtime

Q0 = [0.0, -1.9, 1.9, -1.57, -1.57, 0.0]
VARS = ["timestamp", "actual_q", "actual_qd", "actual_TCP_force", "safety_status_bits"]
VARS += ["robot_mode", "runtime_state"]


def _receive(host: str) -> rtde_receive.RTDEReceiveInterface:
    return rtde_receive.RTDEReceiveInterface(host, 500.0, VARS)


def _wait_emulator_time(rx: rtde_receive.RTDEReceiveInterface, t_s: float) -> None:
    deadline = time.monotonic() + 30.0
    while rx.getTimestamp() < t_s and time.monotonic() < deadline:
        time.sleep(0.01)


def test_receive_interface_handshake_and_state() -> None:
    """The real receive interface negotiates, sets up its recipe, starts and reads the state the
    emulator holds: the start pose, normal safety, robot mode RUNNING, no program."""
    with ur_emulator() as emu:
        rx = _receive(emu.host)
        try:
            assert rx.getActualQ() == pytest.approx(Q0)
            assert rx.getSafetyStatusBits() == 1  # bit 0: normal mode
            assert rx.getRobotMode() == 7
            assert rx.getRuntimeState() == 1  # STOPPED: nothing runs yet
            t0 = rx.getTimestamp()
            _wait_emulator_time(rx, t0 + 0.2)
            assert rx.getTimestamp() > t0  # data keeps flowing
        finally:
            rx.disconnect()


def _raw_client(host: str) -> socket.socket:
    sock = socket.create_connection((host, rtde.PORT), timeout=5.0)
    sock.sendall(rtde.pack(rtde.MSG_PROTOCOL_VERSION, struct.pack(">H", 2)))
    kind, payload = rtde.recv_packet(sock)
    assert (kind, payload) == (rtde.MSG_PROTOCOL_VERSION, b"\x01")
    return sock


def test_unknown_output_is_not_found_and_held_input_is_in_use() -> None:
    """RTDE recipes: an unknown output name answers NOT_FOUND; an input register another
    connection holds answers IN_USE; a free one gets recipe id 1 and its type."""
    with ur_emulator() as emu:
        a, b = _raw_client(emu.host), _raw_client(emu.host)
        try:
            a.sendall(rtde.pack(rtde.MSG_SETUP_OUTPUTS, struct.pack(">d", 10.0) + b"actual_q,nope"))
            kind, payload = rtde.recv_packet(a)
            assert kind == rtde.MSG_SETUP_OUTPUTS
            assert payload[1:].decode() == "VECTOR6D,NOT_FOUND"
            a.sendall(rtde.pack(rtde.MSG_SETUP_INPUTS, b"input_int_register_0"))
            assert rtde.recv_packet(a) == (rtde.MSG_SETUP_INPUTS, b"\x01INT32")
            b.sendall(rtde.pack(rtde.MSG_SETUP_INPUTS, b"input_int_register_0"))
            assert rtde.recv_packet(b)[1][1:] == b"IN_USE"
        finally:
            a.close()
            b.close()


def test_control_interface_speedj_integrates_at_the_commanded_speed() -> None:
    """speedJ(0.2 rad/s on joint 1, a = 1 rad/s²): in emulator time the speed ramps at no more
    than a and then q1 advances at 0.2 rad/s; speedStop brings it to rest."""
    with ur_emulator() as emu:
        rx = _receive(emu.host)
        ctl = rtde_control.RTDEControlInterface(emu.host, 500.0)
        try:
            samples = []
            for _ in range(600):
                t = ctl.initPeriod()
                ctl.speedJ([0.2, 0, 0, 0, 0, 0], 1.0, 0.002)
                samples.append((rx.getTimestamp(), rx.getActualQ()[0], rx.getActualQd()[0]))
                ctl.waitPeriod(t)
            ctl.speedStop(5.0)
            (t1, q1, qd1), (t2, q2, qd2) = samples[-200], samples[-1]
            assert qd1 == pytest.approx(0.2) and qd2 == pytest.approx(0.2)
            assert (q2 - q1) / (t2 - t1) == pytest.approx(0.2, rel=0.02)
            ramp = [(t, qd) for t, _, qd in samples if 0.0 < qd < 0.19]
            (ta, qa), (tb, qb) = ramp[0], ramp[-1]
            assert tb - ta > 0.1  # 0.2 rad/s at 1 rad/s² takes 0.2 s
            assert (qb - qa) / (tb - ta) <= 1.0 * 1.05  # getters may straddle one package
            _wait_emulator_time(rx, rx.getTimestamp() + 0.2)
            assert rx.getActualQd() == pytest.approx([0.0] * 6)
        finally:
            ctl.stopScript()
            ctl.disconnect()
            rx.disconnect()


def test_speed_over_the_joint_limit_is_a_protective_stop() -> None:
    """The emulator's rule: speedJ above UR10e joint 1's 120°/s (2.09 rad/s) raises a protective
    stop (status bit 2), the arm does not move and the program stops."""
    with ur_emulator() as emu:
        rx = _receive(emu.host)
        ctl = rtde_control.RTDEControlInterface(emu.host, 500.0)
        try:
            ctl.speedJ([2.5, 0, 0, 0, 0, 0], 1.0, 0.002)
            assert emu.wait_for("PROTECTIVE STOP")
            _wait_emulator_time(rx, rx.getTimestamp() + 0.05)
            assert rx.isProtectiveStopped()
            assert rx.getActualQ() == pytest.approx(Q0)
            assert rx.getRuntimeState() == 1
        finally:
            ctl.disconnect()
            rx.disconnect()


@pytest.mark.strict_timing
def test_watchdog_stops_the_arm_when_commands_stop() -> None:
    """setWatchdog(25 Hz), speedJ fed, then nothing: the emulator stops the program (all
    watchdogs removed) and the arm comes to rest."""
    with ur_emulator(strict_watchdog=True) as emu:
        rx = _receive(emu.host)
        ctl = rtde_control.RTDEControlInterface(emu.host, 500.0)
        try:
            assert ctl.setWatchdog(25.0)
            for _ in range(150):
                t = ctl.initPeriod()
                ctl.speedJ([0.0, 0, 0, 0, 0, 0.3], 4.0, 0.002)
                ctl.waitPeriod(t)
            assert rx.getActualQd()[5] == pytest.approx(0.3)
            assert emu.wait_for("watchdog: input_int_register_0 not updated")
            _wait_emulator_time(rx, rx.getTimestamp() + 0.1)
            assert rx.getActualQd() == pytest.approx([0.0] * 6)
            assert rx.getRuntimeState() == 1
        finally:
            ctl.disconnect()
            rx.disconnect()


def test_hand_wrench_and_zero_ft_sensor() -> None:
    """--hand-wrench W@0-4 reads as actual_TCP_force; zeroFtSensor while it acts makes the
    reading 0, and after T1 the reading is −W (the zero offset stays)."""
    w = [5.0, -3.0, -20.0, 0.5, 0.0, -1.0]
    with ur_emulator("--hand-wrench", ",".join(map(str, w)) + "@0-4") as emu:
        rx = _receive(emu.host)
        ctl = rtde_control.RTDEControlInterface(emu.host, 500.0)
        try:
            assert rx.getTimestamp() < 3.5, "the emulator started too slowly for this test"
            assert rx.getActualTCPForce() == pytest.approx(w)
            assert ctl.zeroFtSensor()
            _wait_emulator_time(rx, rx.getTimestamp() + 0.05)
            assert rx.getActualTCPForce() == pytest.approx([0.0] * 6, abs=1e-12)
            _wait_emulator_time(rx, 4.1)
            assert rx.getActualTCPForce() == pytest.approx([-v for v in w])
        finally:
            ctl.stopScript()
            ctl.disconnect()
            rx.disconnect()


def test_cb3_runs_rtde_at_125_hz() -> None:
    """--controller 3.15 is a CB3: consecutive data packages are 8 ms apart in controller
    time, and its actual_TCP_force stays zero under a hand wrench (no FT sensor)."""
    with ur_emulator("--controller", "3.15", "--hand-wrench", "0,0,-20,0,0,0@0-60") as emu:
        rx = rtde_receive.RTDEReceiveInterface(emu.host, 125.0, VARS)
        try:
            stamps = set()
            while len(stamps) < 20:
                stamps.add(round(rx.getTimestamp(), 6))
                time.sleep(0.001)
            s = sorted(stamps)
            steps = [b - a for a, b in itertools.pairwise(s)]
            assert min(steps) >= 0.008 - 1e-6
            assert rx.getActualTCPForce() == pytest.approx([0.0] * 6)
        finally:
            rx.disconnect()


def test_specs_are_parsed_or_refused() -> None:
    """--hand-wrench and --inject texts: valid ones parse, bad ones say what is valid."""
    assert HandWrench.parse("1,2,3,4,5,6@1-2").wrench_base == (1, 2, 3, 4, 5, 6)
    assert Injection.parse("protective-stop@3").t_s == 3.0
    for bad in ("1,2,3@1-2", "1,2,3,4,5,6@2-1", "x"):
        with pytest.raises(InvalidInputError, match="FX,FY,FZ"):
            HandWrench.parse(bad)
    with pytest.raises(InvalidInputError, match="protective-stop"):
        Injection.parse("explode@1")


def test_emulator_cli_bad_input_is_one_line_and_exit_2() -> None:
    """``teachapp emulator ur --inject bogus@1``: one line on stderr, exit 2, no traceback."""
    proc = subprocess.run(
        [sys.executable, "-m", "teachapp", "emulator", "ur", "--inject", "bogus@1"],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"},
        timeout=60,
    )
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(("tolerance_s", "stopped_after_s"), [(0.0, 0.06), (0.25, 0.31)])
def test_the_watchdog_stops_the_program_after_its_period_and_the_tolerance(
    tolerance_s: float, stopped_after_s: float
) -> None:
    """No input for 0.06 s stops the program at 25 Hz (UR's rule); a tolerance of 0.25 s (the
    tests' option for a shared machine) lets it run until 0.04 + 0.25 s have passed."""
    lines: list[str] = []
    arm = EmulatedArm(EmulatorConfig(watchdog_tolerance_s=tolerance_s), lines.append)
    assert arm.start_program("rtde_control")
    arm.set_watchdog("input_int_register_0", 25.0)
    time.sleep(0.06)
    arm.step(0.002)
    assert arm.program_running == (tolerance_s > 0.0), lines
    time.sleep(max(0.0, stopped_after_s - 0.06))
    arm.step(0.002)
    assert not arm.program_running, lines
    assert any("watchdog: input_int_register_0 not updated" in line for line in lines)
