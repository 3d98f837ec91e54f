"""What teachapp expects of the UR (payload, TCP, rates) and the checks made at connect."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from teachapp.errors import RobotError

E_SERIES_RATE_HZ = 500.0
"""RTDE rate of an e-series controller [Hz] (CB3: 125 Hz)."""
ENABLE_INPUT_MAX = 17
"""The highest bit of ``actual_digital_input_bits`` (tool input 1)."""
DIGITAL_OUTPUTS: dict[str, tuple[int, int]] = {"tool": (16, 2), "cabinet": (0, 8)}
"""Output target (the program's names) → (its first bit of ``actual_digital_output_bits``, the
number of outputs): tool 0–1 are bits 16–17, the cabinet's standard outputs 0–7 bits 0–7
(UR's RTDE guide)."""


@dataclass(frozen=True, slots=True)
class URSetup:
    """teachapp's model of the arm's tool and how it talks to the UR."""

    host: str
    payload_kg: float = 0.0
    """Payload mass teachapp assumes [kg]; the robot's setting must match it."""
    payload_cog_flange_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Payload centre of gravity in the flange frame [m]."""
    speedj_accel_rad_s2: float = 4.0
    """Acceleration of every ``speedJ`` (leading joint) [rad/s²]."""
    speed_stop_decel_rad_s2: float = 10.0
    """Deceleration of ``speedStop`` [rad/s²]."""
    watchdog_hz: float = 25.0
    """RTDE watchdog: the script stops when no command arrives for 1/f [Hz] (≥ 20)."""
    payload_tol_kg: float = 0.05
    cog_tol_m: float = 0.01
    tcp_tol_m: float = 0.002
    tcp_tol_rad: float = 0.01
    standstill_rad_s: float = 0.005
    """All |q̇| below this is standstill, for a tare [rad/s]."""
    enable_input: int | None = None
    """The enabling input: hand guiding moves the robot only while this digital input is held
    (bit of ``actual_digital_input_bits``: 0–7 standard, 8–15 configurable, 16–17 tool);
    None: no enabling input (the page and docs/hardware.md warn)."""
    digital_outputs: bool = False
    """Open ur_rtde's IO interface at connect, so that :meth:`URBackend.set_digital_output`
    and :meth:`URBackend.set_gripper` switch the UR's outputs (``teachapp run --robot ur``)."""
    gripper_tool_output: int | None = None
    """The tool digital output (0–1) that drives the gripper; None: no gripper teachapp drives."""
    gripper_close_value: bool = True
    """The level of :attr:`gripper_tool_output` that closes the gripper."""
    part_mass_kg: float = 0.0
    """The part the gripper picks [kg]: closing it sets the robot's payload to
    :attr:`payload_kg` plus this, opening it back to :attr:`payload_kg` (at
    :attr:`payload_cog_flange_m`), as the exported URScript's ``set_payload`` does."""

    def __post_init__(self) -> None:
        if self.enable_input is not None and not 0 <= self.enable_input <= ENABLE_INPUT_MAX:
            raise RobotError(
                f"--enable-input {self.enable_input}: a digital input 0..{ENABLE_INPUT_MAX} "
                "(0–7 standard, 8–15 configurable, 16–17 tool)"
            )
        if self.gripper_tool_output is not None and self.gripper_tool_output not in (0, 1):
            raise RobotError(
                f"gripper tool output {self.gripper_tool_output}: a tool output is 0 or 1"
            )
        if not (math.isfinite(self.watchdog_hz) and self.watchdog_hz >= 20.0):
            raise RobotError(f"watchdog_hz must be ≥ 20 Hz, got {self.watchdog_hz}")


def polyscope_major(version_text: str) -> tuple[int, str]:
    """(major, "x.y.z") of the dashboard's ``PolyscopeVersion`` answer."""
    m = re.search(r"(\d+)\.(\d+)\.(\d+)", version_text)
    if m is None:
        raise RobotError(f"the UR dashboard answered {version_text!r} to PolyscopeVersion")
    return int(m.group(1)), m.group(0)


def refuse_cb3(host: str, major: int, version: str) -> None:
    """Raise for a CB3 (major 3): no FT sensor, 125 Hz."""
    if major <= 3:
        raise RobotError(
            f"the UR at {host} is a CB3 (software {version}): teachapp needs a UR e-series "
            "(500 Hz RTDE, built-in force-torque sensor); an external FT sensor is future work"
        )


def check_payload(
    setup: URSetup, payload_kg: float, cog_m: tuple[float, ...] | list[float]
) -> None:
    """Refuse when the robot's payload or CoG differ from teachapp's (one line, both values)."""
    d_cog = math.dist(cog_m, setup.payload_cog_flange_m)
    if abs(payload_kg - setup.payload_kg) > setup.payload_tol_kg or d_cog > setup.cog_tol_m:
        ours = f"{setup.payload_kg:.3f} kg at CoG {_v(setup.payload_cog_flange_m)} m"
        raise RobotError(
            f"payload mismatch: the robot is set to {payload_kg:.3f} kg at CoG {_v(cog_m)} m, "
            f"teachapp's model has {ours}; set the payload on the robot (its actual_TCP_force "
            "is compensated with the robot's setting)"
        )


def check_tcp(
    setup: URSetup, tcp_robot: list[float], tcp_model_m: tuple[float, float, float]
) -> None:
    """Refuse when the robot's TCP offset differs from the model's (flange orientation)."""
    d = math.dist(tcp_robot[:3], tcp_model_m)
    rot = math.hypot(*tcp_robot[3:6])
    if d > setup.tcp_tol_m or rot > setup.tcp_tol_rad:
        raise RobotError(
            f"TCP mismatch: the robot's TCP is {_v(tcp_robot)} (m, rad), teachapp's model has "
            f"{_v(tcp_model_m)} m with the flange orientation; set the TCP on the robot or "
            "in the model"
        )


def _v(values: tuple[float, ...] | list[float]) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in values) + ")"
