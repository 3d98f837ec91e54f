"""``robot-check --mir-host`` for a MiR base: read its state and odometry, command nothing.

The base is opened read-only (:class:`~teachapp.robot.mir.base.MirBase` with ``command=False``):
``/cmd_vel`` is never advertised, so a check cannot move the base or disturb whoever drives it.
"""

from __future__ import annotations

import time

from teachapp.errors import RobotError
from teachapp.robot.mir.base import MirBase

ODOM_SAMPLE_S = 0.5
"""How long the odometry is watched after the first message [s]."""


def check_mir(host: str, port: int = 9090) -> list[str]:
    """Lines to print; raises :class:`RobotError` (one line) when the base cannot be reached,
    sends no odometry or state, or is not ready to be hand guided (names its state)."""
    base = MirBase(host, port, command=False)
    base.connect()  # RobotError: refused, no websocket, no /odom or /robot_state
    try:
        first = base.read()
        time.sleep(ODOM_SAMPLE_S)
        reading = base.read()
    finally:
        base.disconnect()
    x, y, theta = reading.pose_world
    lines = [
        f"base: {base.where} (rosbridge; not an interface MiR documents)",
        f"base state: {reading.state_text}",
        f"base odometry: x {x:.3f} m, y {y:.3f} m, θ {theta:.3f} rad; "
        f"v {reading.v_m_s:.3f} m/s, ω {reading.omega_rad_s:.3f} rad/s",
    ]
    if reading.t_ns == first.t_ns:
        raise RobotError(f"{base.where}: /odom stopped within {ODOM_SAMPLE_S:g} s")
    if not reading.connected:
        raise RobotError(f"{base.where}: {reading.state_text}")
    if not reading.ready:
        raise RobotError(f"the MiR at {host}: {reading.state_text}")
    return lines
