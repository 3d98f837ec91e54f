"""The rosbridge messages of a MiR base, as JSON-ready dicts (ROS 1 field names).

Usage::

    msg = twist_stamped(0.2, 0.0, t_unix_s=time.time())        # → /cmd_vel
    pose, v, omega = odometry_fields(odom_msg)                   # ← /odom
    state = RobotStateReading.from_message(state_msg)            # ← /robot_state

The robot state is the DFKI ``mir_robot`` driver's ``mir_msgs/RobotState``
(``robot_state`` uint8, ``robot_state_string``); the constants below are that message's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

from teachapp.errors import RobotError

TOPIC_CMD_VEL: Final = "/cmd_vel"
TOPIC_ODOM: Final = "/odom"
TOPIC_ROBOT_STATE: Final = "/robot_state"
TYPE_TWIST_STAMPED: Final = "geometry_msgs/TwistStamped"
TYPE_ODOMETRY: Final = "nav_msgs/Odometry"
TYPE_ROBOT_STATE: Final = "mir_msgs/RobotState"

STATE_READY: Final = 3
STATE_PAUSE: Final = 4
STATE_EXECUTING: Final = 5
STATE_EMERGENCY_STOP: Final = 10
STATE_MANUAL_CONTROL: Final = 11
STATE_ERROR: Final = 12
STATE_NAMES: Final[dict[int, str]] = {
    0: "None",
    1: "Starting",
    2: "ShuttingDown",
    STATE_READY: "Ready",
    STATE_PAUSE: "Pause",
    STATE_EXECUTING: "Executing",
    6: "Aborted",
    7: "Completed",
    8: "Docked",
    9: "Docking",
    STATE_EMERGENCY_STOP: "EmergencyStop",
    STATE_MANUAL_CONTROL: "ManualControl",
    STATE_ERROR: "Error",
}
"""mir_msgs/RobotState constants (DFKI ``mir_msgs/msg/RobotState.msg``)."""


def twist_stamped(v_m_s: float, omega_rad_s: float, t_unix_s: float) -> dict[str, Any]:
    """geometry_msgs/TwistStamped: forward speed [m/s] along x of the base, turn rate [rad/s]
    about z, stamped with ROS (wall-clock) time ``t_unix_s`` [s]."""
    secs = int(t_unix_s)
    return {
        "header": {
            "stamp": {"secs": secs, "nsecs": int((t_unix_s - secs) * 1e9)},
            "frame_id": "",
        },
        "twist": {
            "linear": {"x": float(v_m_s), "y": 0.0, "z": 0.0},
            "angular": {"x": 0.0, "y": 0.0, "z": float(omega_rad_s)},
        },
    }


def odometry_fields(msg: Any) -> tuple[tuple[float, float, float], float, float]:
    """((x [m], y [m], θ [rad]), v [m/s], ω [rad/s]) of a nav_msgs/Odometry message.

    θ is the rotation about z of the pose quaternion (x, y, z, w):
    θ = atan2(2 (w z + x y), 1 − 2 (y² + z²)). Raises :class:`RobotError` on a message without
    these fields or with a non-finite value.
    """
    try:
        pose = msg["pose"]["pose"]
        p, o = pose["position"], pose["orientation"]
        twist = msg["twist"]["twist"]
        x, y = float(p["x"]), float(p["y"])
        qx, qy, qz, qw = float(o["x"]), float(o["y"]), float(o["z"]), float(o["w"])
        v, omega = float(twist["linear"]["x"]), float(twist["angular"]["z"])
    except (KeyError, TypeError, ValueError) as exc:
        raise RobotError(f"MiR /odom: not a nav_msgs/Odometry message ({exc!r})") from None
    theta = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    values = (x, y, theta, v, omega)
    if not all(math.isfinite(value) for value in values):
        raise RobotError(f"MiR /odom: non-finite value in {values}")
    return (x, y, theta), v, omega


@dataclass(frozen=True, slots=True)
class RobotStateReading:
    """One mir_msgs/RobotState: the constant and the robot's own text for it."""

    state: int
    text: str

    @staticmethod
    def from_message(msg: Any) -> RobotStateReading:
        """Parse a mir_msgs/RobotState dict; raises :class:`RobotError` if it is not one."""
        try:
            state = int(msg["robot_state"])
        except (KeyError, TypeError, ValueError) as exc:
            raise RobotError(f"MiR /robot_state: not a mir_msgs/RobotState ({exc!r})") from None
        text = msg.get("robot_state_string") if isinstance(msg, dict) else None
        if not isinstance(text, str) or not text:
            text = STATE_NAMES.get(state, f"state {state}")
        return RobotStateReading(state, text)
