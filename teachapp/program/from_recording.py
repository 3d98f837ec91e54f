"""The program of a demonstration: one move per standing waypoint, then the action it carries.

    waypoint k (pose q, TCP, base; action a)  ─►  MoveStep(q, TCP, base, joint, UR defaults)
                                                  [GripperStep | WaitStep | SetOutputStep](a)

The TCP pose comes from the waypoint (its position and rotation vector in Σ_M, as quaternion
``xyzw``); teachapp computes it from its own kinematic model when a waypoint is marked, so its
``source`` is ``"model"``. Every move is a joint move at UR's ``movej`` defaults without blend;
the editor changes motion, speed and blend afterwards. The part mass comes from the recording's
``teachapp.user`` metadata key ``part_mass_kg`` (written by ``teachapp simulate pick-place`` and
the page), else 0.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from teachapp.errors import InvalidInputError
from teachapp.geometry.rotation import quat_xyzw_from_matrix
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.program.model import (
    BasePose,
    GripperStep,
    MoveStep,
    Program,
    SetOutputStep,
    Step,
    TcpConfig,
    TcpPose,
    WaitStep,
)
from teachapp.recording.metadata import META_USER, USER_PART_MASS
from teachapp.recording.records import ActionKind, WaypointRecord

META_PART_MASS = USER_PART_MASS
"""``teachapp.user`` key of the declared part mass [kg] (a decimal number)."""


def program_name(stem: str) -> str:
    """An identifier from a recording's name ('pick place-2' → 'pick_place_2')."""
    name = re.sub(r"\W+", "_", stem.removesuffix(".part").removesuffix(".mcap")).strip("_")
    name = name.encode("ascii", "ignore").decode() or "program"
    return name if name[0].isalpha() or name[0] == "_" else f"p_{name}"


def move_of_waypoint(wp: WaypointRecord) -> MoveStep:
    """The joint move to a waypoint's pose."""
    q = [float(v) for v in wp.q_rad]
    R = np.array(pin.exp3(np.asarray(wp.tcp_rotvec_arm_rad, float)))
    quat = quat_xyzw_from_matrix(R.tolist())
    x, y, theta = (float(v) for v in wp.base_pose_world)
    p = tuple(float(v) for v in wp.tcp_position_arm_m)
    return MoveStep(
        label=wp.label,
        q_rad=(q[0], q[1], q[2], q[3], q[4], q[5]),
        tcp_pose=TcpPose(
            position_arm_m=(p[0], p[1], p[2]),
            quat_arm_xyzw=(quat[0], quat[1], quat[2], quat[3]),
            source="model",
        ),
        base_pose_world=BasePose(x_m=x, y_m=y, theta_rad=theta),
    )


def action_of_waypoint(wp: WaypointRecord) -> Step | None:
    """The action step a waypoint carries (None for a plain waypoint)."""
    a = wp.action
    if a.kind is ActionKind.GRIPPER_CLOSE:
        return GripperStep(action="close", label=wp.label)
    if a.kind is ActionKind.GRIPPER_OPEN:
        return GripperStep(action="open", label=wp.label)
    if a.kind is ActionKind.WAIT:
        return WaitStep(seconds=a.wait_s, label=wp.label)
    if a.kind is ActionKind.SET_OUTPUT:
        target = a.output_target
        if target not in ("tool", "cabinet"):
            raise InvalidInputError(f"waypoint {wp.index} sets an output of unknown {target!r}")
        return SetOutputStep(
            target="tool" if target == "tool" else "cabinet",
            index=a.output_index,
            value=a.output_value,
            label=wp.label,
        )
    return None


def program_of_waypoints(
    waypoints: Sequence[WaypointRecord],
    *,
    name: str,
    robot: RobotDescription,
    part_mass_kg: float = 0.0,
    source: str = "",
) -> Program:
    """The program of ``waypoints`` (module docstring)."""
    if not waypoints:
        raise InvalidInputError("the recording has no waypoints: there is no program to make")
    for wp in waypoints:
        values = [*wp.q_rad, *wp.tcp_position_arm_m, *wp.tcp_rotvec_arm_rad, *wp.base_pose_world]
        if len(wp.q_rad) != 6 or not all(math.isfinite(float(v)) for v in values):
            raise InvalidInputError(f"waypoint {wp.index} has non-finite or missing values")
    steps: list[Step] = []
    for wp in waypoints:
        steps.append(move_of_waypoint(wp))
        action = action_of_waypoint(wp)
        if action is not None:
            steps.append(action)
    offset = robot.mount.tcp_offset_flange_m
    return Program(
        name=program_name(name),
        robot=robot,
        tcp=TcpConfig(offset_flange_m=offset),
        part_mass_kg=part_mass_kg,
        source=source,
        steps=steps,
    )


def part_mass_of(metadata: Mapping[str, Mapping[str, str]]) -> float:
    """The declared part mass of a recording [kg] (0 if none or unreadable)."""
    text = metadata.get(META_USER, {}).get(META_PART_MASS, "")
    try:
        mass = float(text)
    except ValueError:
        return 0.0
    return mass if math.isfinite(mass) and 0.0 <= mass <= 50.0 else 0.0


def program_of_recording(recording: Path, *, part_mass_kg: float | None = None) -> Program:
    """The program of a recording's standing waypoints (module docstring)."""
    from teachapp.recording.reader import load_recording

    recording = Path(recording)
    rec = load_recording(recording)
    mass = part_mass_of(rec.metadata) if part_mass_kg is None else part_mass_kg
    return program_of_waypoints(
        rec.standing_waypoints(),
        name=recording.name,
        robot=rec.description(),
        part_mass_kg=mass,
        source=recording.name,
    )


def start_pose_of_recording(recording: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """(q [rad], base pose [m, m, rad]) of a recording's first tick (None without ticks)."""
    from teachapp.recording.reader import load_recording

    rec = load_recording(Path(recording))
    if not rec.ticks:
        return None
    t = rec.ticks[0]
    return np.array(t.q_rad, float), np.array(t.base_pose_world, float)
