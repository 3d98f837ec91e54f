"""The mobile-base boundary: what a robot backend needs from a differential-drive base.

An arm backend (UR over RTDE) composes with an optional base (MiR over rosbridge) through this
protocol, so that neither knows the other's transport::

    base.connect()
    reading = base.read()               # latest odometry and state, never blocks
    base.send_twist(v_m_s, omega_rad_s) # latest wins; sent at the base's own rate
    base.stop()                         # zero twist now
    base.disconnect()                   # zero twist, close; idempotent
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True, slots=True)
class BaseReading:
    """One reading of the base, as last received."""

    t_ns: int
    """Local monotonic time the reading was received [ns]."""
    pose_world: tuple[float, float, float]
    """Odometry pose (x [m], y [m], θ [rad]) in the odometry frame, taken as Σ_W."""
    v_m_s: float
    """Measured forward speed ẋ in Σ_B [m/s]."""
    omega_rad_s: float
    """Measured turn rate θ̇ [rad/s]."""
    connected: bool
    """The connection to the base is up."""
    ready: bool
    """The base accepts velocity commands (not paused, stopped, faulted, out of its mode)."""
    state_text: str
    """The base's own state, readable (e.g. ``"Ready"``, ``"Emergency stop"``)."""


class MobileBase(Protocol):
    """A differential-drive base commanded by twist."""

    def connect(self) -> None:
        """Open the connection; raises :class:`teachapp.errors.RobotError` on failure."""

    def read(self) -> BaseReading:
        """The latest reading; never blocks."""

    def send_twist(self, v_m_s: float, omega_rad_s: float) -> None:
        """Command forward speed [m/s] and turn rate [rad/s]; never blocks, latest wins."""

    def stop(self) -> None:
        """Command a zero twist now."""

    def disconnect(self) -> None:
        """Command a zero twist and close; idempotent."""
