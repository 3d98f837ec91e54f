"""The new ``serve`` / emulator options refuse bad values with a readable message, and the
emulator's digital inputs and program clock act as documented (in-process, no network)."""

from __future__ import annotations

import pytest

from teachapp.cli.robot_options import NO_ENABLE_INPUT_WARNING
from teachapp.cli.robot_options import robot_factory as _robot
from teachapp.emulators.ur.arm import EmulatedArm
from teachapp.emulators.ur.config import EmulatorConfig, Event, HandWrench, Injection
from teachapp.errors import InvalidInputError, RobotError
from teachapp.robot.ur.setup import URSetup


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("sim", None, 0.0, "10.0.0.2", 9090, None), "--mir-host needs --robot ur"),
        (("sim", None, 0.0, None, 9090, 3), "--enable-input needs --robot ur"),
        (("ur", "10.0.0.1", 0.0, None, 9090, 18), "--enable-input 18"),
        (("ur", "10.0.0.1", 0.0, None, 9090, -1), "--enable-input -1"),
        (("ur", "10.0.0.1", 0.0, "10.0.0.2", 0, None), "--mir-port 0"),
        (("ur", None, 0.0, "10.0.0.2", 9090, None), "--ur-host"),
    ],
)
def test_bad_robot_options_are_refused_naming_the_option(
    args: tuple[object, ...], message: str
) -> None:
    """Each bad combination raises InvalidInputError (exit 2, one line) naming the option."""
    with pytest.raises(InvalidInputError, match=message):
        _robot(*args)  # type: ignore[arg-type]


def test_the_page_notice_names_the_base_and_warns_without_an_enabling_input() -> None:
    """Fixed base without --enable-input: the notice warns; with the MiR and an input: it names
    the base and the input, and the backend gets the input."""
    factory, _, notice = _robot("ur", "10.0.0.1", 0.0, None, 9090, None)
    assert notice.startswith("fixed base") and NO_ENABLE_INPUT_WARNING in notice
    factory, text, notice = _robot("ur", "10.0.0.1", 0.0, "10.0.0.2", 9091, 3)
    assert "UR on MiR" in notice and "digital input 3" in notice and "⚠" not in notice
    assert "10.0.0.2:9091" in (text or "")
    assert factory.args[0].enable_input == 3
    with pytest.raises(RobotError, match="--enable-input 20"):
        URSetup(host="h", enable_input=20)


def test_injected_digital_inputs_switch_their_bit_at_their_time() -> None:
    """inputN=on@T / inputN=off@T set and clear bit N of actual_digital_input_bits at T."""
    assert Injection.parse("input3=on@1.5") == Injection(Event.INPUT, 1.5, 3, True)
    for bad in ("input8=on@1", "input3=maybe@1", "input@1"):
        with pytest.raises(InvalidInputError, match="inputN=on"):
            Injection.parse(bad)
    config = EmulatorConfig(
        injections=(Injection.parse("input3=on@0.009"), Injection.parse("input3=off@0.029"))
    )
    arm = EmulatedArm(config, log=lambda _: None)
    seen = []
    for _ in range(25):
        arm.step(0.002)
        seen.append(int(arm.outputs()["actual_digital_input_bits"]))  # type: ignore[call-overload]
    assert seen[3] == 0 and seen[4] == 1 << 3 and seen[13] == 1 << 3 and seen[14] == 0


def test_program_clock_counts_from_the_first_program_start() -> None:
    """--clock program: a hand wrench at 0.1–1 s is absent before any program ran, however long
    the emulator waited, and present 0.1 s after the program started."""
    config = EmulatorConfig(clock="program", hand_wrenches=(HandWrench.parse("0,5,0,0,0,0@0.1-1"),))
    arm = EmulatedArm(config, log=lambda _: None)
    for _ in range(500):  # 1 s before any program
        arm.step(0.002)
    assert arm.outputs()["actual_TCP_force"] == (0.0,) * 6
    assert arm.start_program("rtde_control")
    for _ in range(60):
        arm.step(0.002)
    assert tuple(arm.outputs()["actual_TCP_force"])[1] == 5.0  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="--clock"):
        EmulatorConfig(clock="wall")
