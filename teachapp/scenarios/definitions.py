"""The paper's experiments (Section 4) as scripted demonstrations on the simulated CHIMERA.

Every scenario starts from the pose of ``CONTROL_SPEC.md`` §4 (q1 chosen so the EE sits on the
base's axis behind the arm base, r ≈ 0.52 m, UR-Mode; the wrist scenario with q5 near t5,hi),
base at the origin of Σ_W facing +x_W, the operator behind it (−x_W). Each ends with a release
and at least 3 s of settling; waypoints are marked at the end of each hold and after settling.

| name            | paper          | the operator                                                  |
|-----------------|----------------|---------------------------------------------------------------|
| straight-pull   | Fig. 5, §4.1   | 30 N along −x_W (straight away from the arm base), 5 s hold   |
| straight-push   | Fig. 6, §4.2   | spring hand moving +x_W at 0.3 m/s for 5 s (toward the arm)   |
| curved-pull     | Fig. 7, §4.3   | 30 N at 35° off −x_W, toward +y_W, 6 s hold                   |
| elbow           | Fig. 8/9, §4.4 | 15 N straight up (+z_W), 5 s hold                             |
| wrist           | Fig. 10/11,4.5 | spring hand pushing +x_W at 3 cm/s and turning about axis 5   |
| pick-place      | (a task)       | spring hand: approach, grip (G), lift, carry in Pull-Mode     |
|                 |                | (the base follows), place, release (G), retreat; a 2 kg part  |

Push-Mode is a pushed trailer: a force of fixed direction jackknifes the base within seconds, so
the push is scripted as a spring hand that follows a straight path, as a person steers
(``CONTROL_SPEC.md`` §4). A pull is stable, so a fixed force is used there.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription
from teachapp.robot.operator import (
    OperatorModel,
    SpringHand,
    WrenchProfileHand,
    keyframe_path,
    linear_path,
)
from teachapp.robot.sim import SimPart, start_pose_behind

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ScenarioSetup:
    """What a run needs: the start pose, the operator, the duration and when to mark."""

    q0_rad: Array
    """Arm start pose [rad]."""
    operator: OperatorModel
    """The operator's hand."""
    duration_s: float
    """Simulated duration [s] (release + ≥ 3 s settling included)."""
    marks: tuple[tuple[float, str], ...]
    """(time [s], label) of the waypoints to mark."""
    released_s: float
    """Time the operator lets go [s]."""
    gripper: tuple[tuple[float, str, bool], ...] = ()
    """(time [s], label, close?) of the gripper actions (``G``): each marks a waypoint."""
    part: SimPart | None = None
    """The part in the simulated cell."""
    part_mass_kg: float = 0.0
    """The part mass the worker declared [kg] (0: none: the sensor would read its weight)."""


@dataclass(frozen=True)
class Scenario:
    """A named scripted demonstration."""

    name: str
    paper: str
    """Which figure / section of the paper it reproduces."""
    description: str
    build: Callable[[RobotDescription], ScenarioSetup]


_SETTLE_S = 4.0  # [s] settling after the release (≥ 3 s)
_START_S = 0.5  # [s] the hand touches the EE


def _profile_setup(desc: RobotDescription, wrench_world: Array, hold_s: float) -> ScenarioSetup:
    hand = WrenchProfileHand(wrench_world, start_s=_START_S, ramp_s=0.5, hold_s=hold_s)
    end = hand.released_s + _SETTLE_S
    marks = ((hand.hold_end_s, "end of hold"), (end - 0.01, "settled"))
    return ScenarioSetup(start_pose_behind(desc), hand, end, marks, hand.released_s)


def _straight_pull(desc: RobotDescription) -> ScenarioSetup:
    return _profile_setup(desc, np.array([-30.0, 0.0, 0.0, 0.0, 0.0, 0.0]), hold_s=5.0)


def _curved_pull(desc: RobotDescription) -> ScenarioSetup:
    angle = np.radians(35.0)  # [rad] off −x_W toward +y_W
    force = 30.0 * np.array([-np.cos(angle), np.sin(angle), 0.0])  # [N]
    return _profile_setup(desc, np.concatenate((force, np.zeros(3))), hold_s=6.0)


def _elbow(desc: RobotDescription) -> ScenarioSetup:
    return _profile_setup(desc, np.array([0.0, 0.0, 15.0, 0.0, 0.0, 0.0]), hold_s=5.0)


def _tcp_world(desc: RobotDescription, q_rad: Array) -> tuple[Array, Array, Array]:
    """(p_tcp, R_world_tcp, axis of joint 5) in Σ_W for the base at the origin (Σ_W = Σ_B)."""
    kin = ArmKinematics(desc).update(q_rad)
    return kin.p_ee_base_m.copy(), kin.R_base_ee.copy(), kin.jac_ee_base[3:, 4].copy()


def _straight_push(desc: RobotDescription) -> ScenarioSetup:
    q0 = start_pose_behind(desc)
    p0, _, _ = _tcp_world(desc, q0)
    move_s = 5.0
    hand = SpringHand(stiffness_n_m=300.0, force_max_n=60.0)
    hand.follow(
        linear_path(p0, np.array([0.3, 0.0, 0.0]), start_s=_START_S, move_s=move_s, hold_s=0.0)
    )
    released = _START_S + move_s
    end = released + _SETTLE_S
    return ScenarioSetup(
        q0, hand, end, ((released, "end of push"), (end - 0.01, "settled")), released
    )


def _wrist(desc: RobotDescription) -> ScenarioSetup:
    q0 = start_pose_behind(desc, q5_rad=-0.8)  # q5 near t5,hi = −0.6
    p0, R0, axis5 = _tcp_world(desc, q0)
    move_s, hold_s = 4.0, 1.0
    hand = SpringHand(
        stiffness_n_m=200.0, stiffness_rot_nm_rad=4.0, force_max_n=40.0, torque_max_nm=0.8
    )
    hand.follow(
        linear_path(
            p0,
            np.array([0.03, 0.0, 0.0]),  # [m/s] toward the base
            start_s=0.2,
            move_s=move_s,
            hold_s=hold_s,
            rotation_axis_world=axis5,  # turning the EE about axis 5 drives q5 toward 0
            rotation_rate_rad_s=0.5,
            R_world_start=R0,
        )
    )
    released = 0.2 + move_s + hold_s
    end = released + _SETTLE_S
    marks = ((released, "end of hold"), (end - 0.01, "settled"))
    return ScenarioSetup(q0, hand, end, marks, released)


PICK_PLACE_PART_KG = 2.0  # [kg] the simulated part's mass
PICK_PLACE_CARRY_M = 0.35  # [m] how far the hand carries the part along −x_W


def _pick_place(desc: RobotDescription) -> ScenarioSetup:
    """Approach, grip, lift, carry (the base follows in Pull-Mode), place, release, retreat.

    The hand keeps the TCP's start orientation; every pose is held 0.8 s so the arm settles
    before the waypoint is marked (at the end of each hold)."""
    q0 = start_pose_behind(desc)
    p0, R0, _ = _tcp_world(desc, q0)
    down = np.array([0.0, 0.0, -0.15])  # [m]
    approach = p0 + np.array([-0.08, 0.0, 0.0])
    grasp = approach + down
    lift = approach
    carry = lift + np.array([-PICK_PLACE_CARRY_M, 0.0, 0.0])
    place = carry + down
    retreat = carry
    frames: list[tuple[float, Array]] = [(_START_S, p0)]
    marks: list[tuple[float, str]] = []
    gripper: list[tuple[float, str, bool]] = []
    t = _START_S
    hold = 0.8  # [s]
    for label, point, move_s in (
        ("approach", approach, 0.8),
        ("grasp", grasp, 1.2),
        ("lift", lift, 1.2),
        ("carry", carry, PICK_PLACE_CARRY_M / 0.15),
        ("place", place, 1.2),
        ("retreat", retreat, 1.2),
    ):
        t += move_s
        frames.append((t, point))
        t += hold
        frames.append((t, point))
        if label == "grasp":
            gripper.append((t, "grip", True))
        elif label == "place":
            gripper.append((t, "release", False))
        else:
            marks.append((t, label))
        t += 0.1 if label in ("grasp", "place") else 0.0
    released = t + 0.2
    hand = SpringHand(stiffness_n_m=400.0, stiffness_rot_nm_rad=8.0, force_max_n=60.0)
    hand.follow(keyframe_path(frames, R_world=R0, release_s=released))
    end = released + 1.5  # [s] the retreat pose is held: a shorter settle suffices
    part = SimPart(
        mass_kg=PICK_PLACE_PART_KG,
        position_world_m=(float(grasp[0]), float(grasp[1]), float(grasp[2])),
    )
    return ScenarioSetup(
        q0,
        hand,
        end,
        tuple(marks),
        released,
        gripper=tuple(gripper),
        part=part,
        part_mass_kg=PICK_PLACE_PART_KG,
    )


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "straight-pull",
            "Fig. 5 (Section 4.1)",
            "the operator pulls the EE straight away from the arm base, holds, releases",
            _straight_pull,
        ),
        Scenario(
            "straight-push",
            "Fig. 6 (Section 4.2)",
            "the operator pushes the EE toward the arm base into the inner circle, releases",
            _straight_push,
        ),
        Scenario(
            "curved-pull",
            "Fig. 7 (Section 4.3)",
            "the operator pulls at an angle so the base turns toward the pull",
            _curved_pull,
        ),
        Scenario(
            "elbow",
            "Fig. 8/9 (Section 4.4)",
            "the operator pulls the EE up so the elbow stretches",
            _elbow,
        ),
        Scenario(
            "wrist",
            "Fig. 10/11 (Section 4.5)",
            "q5 starts near t5,hi; the operator pushes the EE toward the base and turns it",
            _wrist,
        ),
        Scenario(
            "pick-place",
            "a task (issue: from demonstration to a task program)",
            "approach, grip, lift, carry with the base following, place, release, retreat",
            _pick_place,
        ),
    )
}
SCENARIO_NAMES: tuple[str, ...] = tuple(SCENARIOS)
