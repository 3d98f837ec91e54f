"""The robot boundary: what the controller needs from a robot, simulated or real.

A backend has the shape a real UR (RTDE) + MiR backend will have::

    backend.connect()
    state = backend.read_state()          # measured: joints, base, FT sensor, stop flag
    applied = backend.send_command(cmd)   # what was actually applied, after the robot's limits
    backend.stop()                        # halt now (operator stop)
    backend.reset_protective_stop()
    backend.disconnect()

The controller never talks to a backend: the control loop reads a :class:`RobotState`, runs the
pure controller step and sends a :class:`RobotCommand`. A real backend therefore needs no change
of the controller.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(slots=True)
class RobotState:
    """One measurement of the whole robot."""

    t_ns: int
    """Robot clock [ns] (simulated time in the simulator)."""
    q_rad: Array
    """Arm joint positions q1..q6 [rad], UR order and sign."""
    qd_rad_s: Array
    """Arm joint velocities [rad/s]."""
    base_pose_world: Array
    """Base pose (x [m], y [m], θ [rad]) in Σ_W (odometry)."""
    base_twist_base: Array
    """Base velocity in Σ_B: (ẋ [m/s], θ̇ [rad/s]); non-holonomic, so ẏ = 0."""
    wrench_sensor: Array
    """Force-torque sensor reading in the sensor frame Σ_S, torque about the sensor origin
    [N, N·m], linear first. May hold NaN on a faulty sensor: validate before use."""
    wrench_seq: int = 0
    """Sequence number of the FT sample; unchanged when no new sample arrived (stale data)."""
    protective_stop: bool = False
    """The robot is in a protective stop and ignores motion commands until reset."""
    stop_reason: str = ""
    """Why the protective stop fired (readable), '' when not stopped."""


@dataclass(slots=True)
class RobotCommand:
    """A velocity command for one control tick."""

    qd_rad_s: Array = field(default_factory=lambda: np.zeros(6))
    """Arm joint velocities [rad/s]."""
    base_v_m_s: float = 0.0
    """Base forward speed ẋ in Σ_B [m/s]."""
    base_omega_rad_s: float = 0.0
    """Base turn rate θ̇ [rad/s]."""

    @staticmethod
    def zero() -> RobotCommand:
        return RobotCommand()


class RobotBackend(ABC):
    """Abstract robot backend (simulated CHIMERA, or a real UR + MiR)."""

    @abstractmethod
    def connect(self) -> None:
        """Open the connection; raises :class:`teachapp.errors.RobotError` on failure."""

    @abstractmethod
    def read_state(self) -> RobotState:
        """The latest measurement."""

    @abstractmethod
    def send_command(self, command: RobotCommand) -> RobotCommand:
        """Send a velocity command; returns what was actually applied after the robot's limits
        (zero during a protective stop)."""

    @abstractmethod
    def stop(self) -> None:
        """Halt arm and base now (operator stop); later commands move the robot again."""

    @abstractmethod
    def reset_protective_stop(self) -> None:
        """Clear a protective stop (the user confirmed it is safe)."""

    @abstractmethod
    def disconnect(self) -> None:
        """Close the connection; idempotent."""

    @property
    @abstractmethod
    def period_s(self) -> float:
        """The robot's control period [s] (2 ms at 500 Hz for a UR e-series)."""
