"""Programs for the editor's tests: moves at poses of teachapp's own kinematic model."""

from __future__ import annotations

import numpy as np

from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.program.editing import taught_pose
from teachapp.program.model import GripperStep, MoveStep, Program, WaitStep

DESC = RobotDescription()

Q_A = np.array([0.52, -1.52, 0.28, -1.35, -1.42, 0.31])  # [rad] elbow bent 0.28 rad
Q_B = np.array([0.14, -1.55, 0.27, -0.36, -1.9, 0.05])  # [rad] elbow bent 0.27 rad
"""A joint move from Q_A to Q_B keeps clear of every singularity; the TCP's straight line
between their poses goes 0.095 rad deeper into the elbow guard's zone than its ends (the arm
stretches towards the elbow singularity q3 = 0 halfway): a linear move there is refused."""
Q_C = np.array([0.3, -1.7, 1.2, -1.2, -1.57, 0.0])  # [rad] well inside the workspace


def move(
    q_rad: np.ndarray,
    label: str = "",
    base: tuple[float, float, float] = (0, 0, 0),
    desc: RobotDescription = DESC,
    **fields: float,
) -> MoveStep:
    """A joint move to ``q_rad`` taught with the base at ``base`` (x, y, θ) on ``desc``;
    ``fields``: the step's other fields (speed, acceleration, …)."""
    tcp, base_pose = taught_pose(desc, q_rad, base)
    return MoveStep(
        label=label,
        q_rad=tuple(float(v) for v in q_rad),  # type: ignore[arg-type]
        tcp_pose=tcp,
        base_pose_world=base_pose,
        **fields,  # type: ignore[arg-type]
    )


def pick_program() -> Program:
    """move A "above" · gripper close · move B "across" · wait 1 s · move C "home"."""
    return Program(
        name="pick",
        robot=DESC,
        steps=[
            move(Q_A, "above"),
            GripperStep(action="close"),
            move(Q_B, "across"),
            WaitStep(seconds=1.0),
            move(Q_C, "home"),
        ],
    )
