"""What one control tick, one waypoint and one event hand to a recorder.

These records are the contract between the control loop (which fills them) and the recording,
the view and the exporters (which read them). Every vector says its frame and unit; wrenches are
(force [N], torque [N·m]) with the torque about the EE point, linear before angular.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum, StrEnum
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def _zeros(n: int) -> Array:
    return np.zeros(n)


@dataclass(slots=True)
class TickRecord:
    """The state of the whole system after one control tick."""

    t_ns: int
    """Control clock [ns] (simulated time for the simulator)."""
    q_rad: Array = field(default_factory=lambda: _zeros(6))
    """Measured arm joint positions q1..q6 [rad]."""
    qd_rad_s: Array = field(default_factory=lambda: _zeros(6))
    """Measured (applied) arm joint velocities [rad/s]."""
    qd_cmd_rad_s: Array = field(default_factory=lambda: _zeros(6))
    """Joint velocities the controller asked for, before backend limits [rad/s]."""
    base_pose_world: Array = field(default_factory=lambda: _zeros(3))
    """Base pose (x [m], y [m], θ [rad]) in Σ_W."""
    base_twist_base: Array = field(default_factory=lambda: _zeros(2))
    """Base velocity in Σ_B: (ẋ [m/s], θ̇ [rad/s])."""
    tcp_position_world_m: Array = field(default_factory=lambda: _zeros(3))
    """TCP position in Σ_W [m]."""
    tcp_quat_world_xyzw: Array = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    """TCP orientation in Σ_W, quaternion (x, y, z, w)."""
    wrench_ext_base: Array = field(default_factory=lambda: _zeros(6))
    """Operator wrench at the EE in Σ_B, torque about the EE point [N, N·m]."""
    wrench_feedback_base: Array = field(default_factory=lambda: _zeros(6))
    """Total haptic feedback wrench w̃_fb (spring + elbow + wrist + …) in Σ_B [N, N·m]."""
    wrench_spring_base: Array = field(default_factory=lambda: _zeros(6))
    """Virtual spring wrench w̃_s (Eq. 10) [N, N·m]."""
    wrench_elbow_base: Array = field(default_factory=lambda: _zeros(6))
    """Elbow guard wrench w̃_q3 (Eq. 11–12) [N, N·m]."""
    wrench_wrist_base: Array = field(default_factory=lambda: _zeros(6))
    """Wrist guard wrench w̃_q5 (Eq. 13–21) [N, N·m]."""
    wrench_shoulder_base: Array = field(default_factory=lambda: _zeros(6))
    """Shoulder guard wrench (teachapp extension; zero with the paper's controller) [N, N·m]."""
    mode: str = "ur"
    """Zone mode: 'ur', 'pull' or 'push' (§3.1)."""
    r_m: float = 0.0
    """Horizontal distance of the EE from the arm base [m]."""
    beta_rad: float = 0.0
    """Angle of the EE about the arm base in Σ_B [rad]."""
    f_radial_n: float = 0.0
    """Radial part of the horizontal operator force f_r [N]."""
    f_mir_n: float = 0.0
    """Force projected to the base F_mir [N] (Eq. 7, corrected)."""
    tau_mir_nm: float = 0.0
    """Torque projected to the base τ_mir [N·m]."""
    elbow_guard_active: bool = False
    wrist_guard_active: bool = False
    shoulder_guard_active: bool = False
    elbow: float = 1.0
    """|sin q3| [-]."""
    wrist: float = 1.0
    """|sin q5| [-]."""
    shoulder_m: float = 1.0
    """S [m]."""
    det_j: float = 0.0
    """det J of the flange Jacobian [m³]."""
    protective_stop: bool = False
    """The backend is in a protective stop."""
    fault: str = ""
    """Active safety fault ('' when none), e.g. 'nan_wrench', 'stale_sensor'."""
    gripper_closed: bool = False
    """The gripper is closed (the last field of ``/teach/state``; False in files older than
    format version 3, which had no gripper)."""


class ActionKind(StrEnum):
    """What a waypoint does at its pose besides being reached (``Waypoint.action``)."""

    NONE = ""
    """A pose only."""
    GRIPPER_CLOSE = "gripper_close"
    GRIPPER_OPEN = "gripper_open"
    WAIT = "wait"
    SET_OUTPUT = "set_output"


@dataclass(frozen=True, slots=True)
class WaypointAction:
    """The action a waypoint carries (format version 3; older waypoints carry none)."""

    kind: ActionKind = ActionKind.NONE
    wait_s: float = 0.0
    """``wait``: how long [s]."""
    output_target: str = ""
    """``set_output``: 'tool' or 'cabinet'."""
    output_index: int = 0
    """``set_output``: the output number."""
    output_value: bool = False
    """``set_output``: the value set."""

    def describe(self) -> str:
        """A short readable text ('' for no action)."""
        k = self.kind
        if k is ActionKind.GRIPPER_CLOSE:
            return "close gripper"
        if k is ActionKind.GRIPPER_OPEN:
            return "open gripper"
        if k is ActionKind.WAIT:
            return f"wait {self.wait_s:g} s"
        if k is ActionKind.SET_OUTPUT:
            return f"{self.output_target} output {self.output_index} = {int(self.output_value)}"
        return ""


NO_ACTION = WaypointAction()


@dataclass(slots=True)
class WaypointRecord:
    """A waypoint the worker marked."""

    index: int
    """0-based, in the order marked."""
    label: str
    t_ns: int
    """Control clock when marked [ns]."""
    q_rad: Array
    """Arm joint positions [rad], UR order and sign."""
    tcp_position_arm_m: Array
    """TCP position in the arm base frame Σ_M [m] (what a UR reports as the TCP pose)."""
    tcp_rotvec_arm_rad: Array
    """TCP orientation in Σ_M as a rotation vector (axis · angle) [rad], UR's convention."""
    base_pose_world: Array
    """Base pose (x [m], y [m], θ [rad]) in Σ_W."""
    action: WaypointAction = NO_ACTION
    """What the worker did at this pose (gripper, wait, output); none for a plain waypoint."""


class EventLevel(IntEnum):
    """Severity, with the values of rcl_interfaces/msg/Log."""

    DEBUG = 10
    INFO = 20
    WARN = 30
    ERROR = 40
    FATAL = 50


@dataclass(slots=True)
class EventRecord:
    """Something a user should see: a mode change, a guard engaging, a protective stop, …"""

    t_ns: int
    level: EventLevel
    kind: str
    """Machine-readable kind: 'mode', 'guard', 'protective_stop', 'recording', 'waypoint',
    'waypoint_removed', 'fault', 'queue_full', 'bias', …"""
    text: str
    """One readable line."""
    removed_waypoint_index: int | None = None
    """Set on a ``waypoint_removed`` event only: the index of the waypoint withdrawn (a recorder
    writes it as a ``WaypointRemoval`` message); None otherwise. Never parsed from ``text``."""


class TickSink(Protocol):
    """Anything that takes the control loop's output (a recorder, a view, a test probe).

    Implementations must return quickly: they are called on the control thread.
    """

    def log_tick(self, tick: TickRecord) -> None: ...

    def log_event(self, event: EventRecord) -> None: ...

    def log_waypoint(self, waypoint: WaypointRecord) -> None: ...
