"""UR's safety status, robot mode and runtime state as a :class:`RobotStatus`.

Bits of ``safety_status_bits`` (UR's RTDE guide): 0 normal, 1 reduced, 2 protective stopped,
3 recovery, 4 safeguard stopped, 5 system emergency stopped, 6 robot emergency stopped,
7 emergency stopped, 8 violation, 9 fault, 10 stopped due to safety. ``robot_mode`` 7 is
RUNNING (powered, brakes released); ``runtime_state`` 2 is PLAYING (a program runs).
"""

from __future__ import annotations

from teachapp.robot.backend import RobotCondition, RobotStatus

BIT_REDUCED = 1
BIT_PROTECTIVE = 2
BIT_SAFEGUARD = 4
BITS_ESTOP = (5, 6, 7)
BITS_FAULT = (8, 9)
ROBOT_MODE_RUNNING = 7
RUNTIME_PLAYING = 2
SPEED_SCALING_TOLERANCE = 0.01
"""A change of the speed scaling larger than this is a speed-slider change [-]."""

ROBOT_MODE_NAMES = {
    -1: "NO_CONTROLLER",
    0: "DISCONNECTED",
    1: "CONFIRM_SAFETY",
    2: "BOOTING",
    3: "POWER_OFF",
    4: "POWER_ON",
    5: "IDLE",
    6: "BACKDRIVE",
    7: "RUNNING",
    8: "UPDATING_FIRMWARE",
}


def _bit(bits: int, k: int) -> bool:
    return bool((bits >> k) & 1)


def ur_status(
    safety_status_bits: int,
    robot_mode: int,
    runtime_state: int,
    speed_scaling: float,
    speed_scaling_ref: float,
    *,
    need_program: bool = True,
) -> RobotStatus:
    """The most severe condition the UR reports (e-stop first), or OK.

    ``speed_scaling_ref`` is the speed scaling when teaching started; ``need_program``: the
    control script must be running (False for ``robot-check``, which runs none).
    """
    b = safety_status_bits
    s = speed_scaling
    if any(_bit(b, k) for k in BITS_ESTOP):
        return RobotStatus(
            RobotCondition.EMERGENCY_STOP,
            "emergency stop pressed: release it and power on the arm on the pendant",
            s,
        )
    if any(_bit(b, k) for k in BITS_FAULT):
        return RobotStatus(
            RobotCondition.FAULT, "safety fault or violation: see the pendant's log", s
        )
    if _bit(b, BIT_PROTECTIVE):
        return RobotStatus(
            RobotCondition.PROTECTIVE_STOP,
            "protective stop: inspect the cause, then press P (unlock after UR's 5 s)",
            s,
        )
    if _bit(b, BIT_SAFEGUARD):
        return RobotStatus(
            RobotCondition.SAFEGUARD_STOP,
            "safeguard stop: a safeguard input is open (light curtain, door, enabling device)",
            s,
        )
    if robot_mode != ROBOT_MODE_RUNNING:
        name = ROBOT_MODE_NAMES.get(robot_mode, str(robot_mode))
        return RobotStatus(
            RobotCondition.FAULT,
            f"robot mode {name}: power on and release the brakes on the pendant "
            "(teachapp never does)",
            s,
        )
    if _bit(b, BIT_REDUCED):
        return RobotStatus(
            RobotCondition.REDUCED_MODE, "reduced mode: the robot's safety limits changed", s
        )
    if need_program and runtime_state != RUNTIME_PLAYING:
        return RobotStatus(
            RobotCondition.PROGRAM_STOPPED,
            "the control program stopped (pendant, freedrive or watchdog)",
            s,
        )
    if abs(speed_scaling - speed_scaling_ref) > SPEED_SCALING_TOLERANCE:
        return RobotStatus(
            RobotCondition.SPEED_SLIDER,
            f"speed scaling changed from {speed_scaling_ref:.2f} to {speed_scaling:.2f} "
            "(speed slider)",
            s,
        )
    return RobotStatus(RobotCondition.OK, "", s)
