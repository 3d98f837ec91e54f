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
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from teachapp.errors import RobotError

Array = NDArray[np.float64]


class RobotCondition(StrEnum):
    """What the robot itself reports about its readiness to move (a real robot's states)."""

    OK = "ok"
    PROTECTIVE_STOP = "protective stop"
    SAFEGUARD_STOP = "safeguard stop"
    EMERGENCY_STOP = "emergency stop"
    FAULT = "fault"
    REDUCED_MODE = "reduced mode"
    LOCAL_MODE = "local mode"
    PROGRAM_STOPPED = "program stopped"
    SPEED_SLIDER = "speed slider changed"
    CONNECTION_LOST = "connection lost"
    BASE_NOT_READY = "base not ready"


@dataclass(frozen=True, slots=True)
class RobotStatus:
    """The robot's own state: :attr:`condition` is OK, or what halts teaching and why.

    A backend of a real robot latches the first condition that is not OK: the loop halts
    (``RobotState.protective_stop`` is True) and nothing resumes until
    :meth:`RobotBackend.reset_protective_stop` succeeds. The simulator reports OK always.
    """

    condition: RobotCondition = RobotCondition.OK
    text: str = ""
    """Readable: what the robot reported and what to do (e.g. which device)."""
    speed_scaling: float = 1.0
    """The robot's speed scaling (UR: speed slider × its own scaling) [-]."""

    @property
    def ok(self) -> bool:
        return self.condition is RobotCondition.OK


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
    enable_held: bool | None = None
    """The enabling input (``serve --enable-input N``) is held: the robot may move; False: it
    is released and the backend commands zero; None: no enabling input is configured."""
    status: RobotStatus = RobotStatus()
    """The robot's own state (real robots; see :class:`RobotStatus`). Whenever its condition is
    not OK, ``protective_stop`` is True too, so the control loop halts on every such state."""
    gripper_closed: bool = False
    """The gripper is closed (False on a backend without a gripper teachapp drives)."""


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

    def set_gripper(self, closed: bool) -> None:
        """Close (True) or open the gripper; RobotError on a backend that has none it drives."""
        raise RobotError(f"{type(self).__name__} has no gripper teachapp can drive")

    def set_digital_output(self, target: str, index: int, value: bool) -> None:
        """Set tool or cabinet digital output ``index``; RobotError where teachapp cannot."""
        raise RobotError(f"{type(self).__name__} cannot set {target} digital outputs")

    def set_part_mass(self, mass_kg: float) -> None:
        """The mass of the part the gripper picks [kg], declared by the operator: a robot with a
        payload setting of its own (a UR) includes it while the gripper holds the part. Nothing
        here (the simulator's part has its own mass; the loop compensates the declared one)."""
        return None

    def part_position_world(self) -> NDArray[np.float64] | None:
        """Where the part the gripper picks up is, in Σ_W [m], if this backend knows (the
        simulator's :class:`~teachapp.robot.sim.SimPart`); None: no part it knows of."""
        return None

    @property
    @abstractmethod
    def period_s(self) -> float:
        """The robot's control period [s] (2 ms at 500 Hz for a UR e-series)."""


class WrappedBackend(RobotBackend):
    """``inner`` with every call passed through: a subclass overrides only what it changes (a
    pacing to the wall clock, injected faults, a test's imperfect actuator)."""

    def __init__(self, inner: RobotBackend) -> None:
        self.inner = inner

    def connect(self) -> None:
        self.inner.connect()

    def read_state(self) -> RobotState:
        return self.inner.read_state()

    def send_command(self, command: RobotCommand) -> RobotCommand:
        return self.inner.send_command(command)

    def stop(self) -> None:
        self.inner.stop()

    def reset_protective_stop(self) -> None:
        self.inner.reset_protective_stop()

    def disconnect(self) -> None:
        self.inner.disconnect()

    def set_gripper(self, closed: bool) -> None:
        self.inner.set_gripper(closed)

    def set_digital_output(self, target: str, index: int, value: bool) -> None:
        self.inner.set_digital_output(target, index, value)

    def set_part_mass(self, mass_kg: float) -> None:
        self.inner.set_part_mass(mass_kg)

    def part_position_world(self) -> NDArray[np.float64] | None:
        return self.inner.part_position_world()

    @property
    def period_s(self) -> float:
        return self.inner.period_s
