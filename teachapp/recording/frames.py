"""The frame tree of a recording, taken from the URDF it embeds.

``/tf_static`` carries every fixed joint of the URDF (base → arm_base, flange → tcp, flange →
ft_sensor, the DH frames, …); ``/tf`` carries, each tick, world → base (the odometry) and one
transform per arm joint, parent link → child link = origin · Rot(axis, q). A viewer that loads
``/robot_description`` and follows ``/tf`` (Foxglove, RViz) therefore poses the whole robot.

URDF ``rpy`` is fixed-axis roll-pitch-yaw: R = Rz(yaw) · Ry(pitch) · Rx(roll).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from xml.parsers import expat

import numpy as np

from teachapp.errors import RecordingError
from teachapp.geometry.rotation import (
    quat_xyzw_about_axis,
    quat_xyzw_about_z,
    quat_xyzw_from_rpy,
    quat_xyzw_multiply,
)
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.messages import ArmEdge, Transform
from teachapp.recording.topics import FRAME_BASE, FRAME_WORLD

Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]

URDF_SOURCE_VISUAL = "teachapp.kinematics.visual.robot_urdf"
URDF_SOURCE_FALLBACK = "teachapp.recording.frames.kinematic_urdf (no meshes)"


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    type: str
    parent: str
    child: str
    xyz_m: Vec3
    quat_xyzw: Quat
    axis: Vec3


def _floats3(text: str | None, default: Vec3) -> Vec3:
    if not text:
        return default
    parts = text.split()
    if len(parts) != 3:
        raise RecordingError(f"URDF vector {text!r} does not have three numbers")
    return (float(parts[0]), float(parts[1]), float(parts[2]))


_JOINT_PARTS = ("parent", "child", "origin", "axis")


def parse_urdf_joints(urdf: str) -> list[UrdfJoint]:
    """The joints of a URDF (name, type, parent and child link, origin, axis).

    Every ``<joint>`` element at any depth, in document order, read from the first ``parent``,
    ``child``, ``origin`` and ``axis`` element directly inside it; a ``<joint>`` without a parent
    or child link (a transmission's) is skipped. Read with expat, the parser ElementTree is
    built on, names as ElementTree gives them (``{namespace}tag``), without building the tree
    (and without importing ElementTree, ≈ 5 ms at every recording's start).
    """
    joints_found: list[tuple[dict[str, str], dict[str, dict[str, str]]]] = []
    open_parts: list[dict[str, dict[str, str]] | None] = []  # per open element: a joint's parts

    def start(tag: str, attrs: dict[str, str]) -> None:
        owner = open_parts[-1] if open_parts else None
        if owner is not None and tag in _JOINT_PARTS:
            owner.setdefault(tag, attrs)
        if tag == "joint":
            parts: dict[str, dict[str, str]] = {}
            joints_found.append((attrs, parts))
            open_parts.append(parts)
        else:
            open_parts.append(None)

    parser = expat.ParserCreate(namespace_separator="}")
    parser.StartElementHandler = start
    parser.EndElementHandler = lambda tag: open_parts.pop()
    try:
        parser.Parse(urdf, True)
    except expat.ExpatError as exc:
        raise RecordingError(f"the robot URDF is not valid XML: {exc}") from None
    joints: list[UrdfJoint] = []
    for attrs, parts in joints_found:
        if "parent" not in parts or "child" not in parts:
            continue
        origin = parts.get("origin", {})
        xyz = _floats3(origin.get("xyz"), (0.0, 0.0, 0.0))
        rpy = _floats3(origin.get("rpy"), (0.0, 0.0, 0.0))
        axis = _floats3(parts.get("axis", {}).get("xyz"), (1.0, 0.0, 0.0))
        joints.append(
            UrdfJoint(
                name=attrs.get("name", ""),
                type=attrs.get("type", "fixed"),
                parent=parts["parent"].get("link", ""),
                child=parts["child"].get("link", ""),
                xyz_m=xyz,
                quat_xyzw=quat_xyzw_from_rpy(*rpy),
                axis=axis,
            )
        )
    return joints


class FrameTree:
    """Static and per-tick transforms of the URDF of a recording."""

    def __init__(self, urdf: str, arm_joint_names: Sequence[str]) -> None:
        joints = parse_urdf_joints(urdf)
        by_name = {j.name: j for j in joints}
        missing = [n for n in arm_joint_names if n not in by_name]
        if missing:
            raise RecordingError(f"the robot URDF lacks the arm joints {missing}")
        self.arm_joints = [by_name[n] for n in arm_joint_names]
        arm = set(arm_joint_names)
        self.static: list[Transform] = [
            Transform(j.parent, j.child, j.xyz_m, j.quat_xyzw) for j in joints if j.name not in arm
        ]
        """Every other joint at its zero position (fixed joints are all a recording's URDF has)."""
        self._axes: list[tuple[float, ...]] = []
        for j in self.arm_joints:
            norm = math.sqrt(sum(c * c for c in j.axis))
            if norm == 0.0:
                raise RecordingError(f"URDF joint {j.name!r} has a zero axis")
            self._axes.append(tuple(c / norm for c in j.axis))

    @property
    def arm_edges(self) -> list[ArmEdge]:
        """The arm joints as the per-tick encoder takes them (origin, rotation, unit axis)."""
        return [
            ArmEdge(j.parent, j.child, j.xyz_m, j.quat_xyzw, (a[0], a[1], a[2]))
            for j, a in zip(self.arm_joints, self._axes, strict=True)
        ]

    def tick_transforms(
        self, base_pose_world: Sequence[float] | np.ndarray, q_rad: Sequence[float] | np.ndarray
    ) -> list[Transform]:
        """world → base, then parent → child of each arm joint at q [rad]."""
        x, y, theta = (float(v) for v in base_pose_world)
        out = [Transform(FRAME_WORLD, FRAME_BASE, (x, y, 0.0), quat_xyzw_about_z(theta))]
        for joint, axis, q in zip(self.arm_joints, self._axes, q_rad, strict=True):
            rot = quat_xyzw_about_axis(axis, float(q))
            out.append(
                Transform(
                    joint.parent, joint.child, joint.xyz_m, quat_xyzw_multiply(joint.quat_xyzw, rot)
                )
            )
        return out


def _fmt(v: float) -> str:
    return repr(float(v))


def kinematic_urdf(desc: RobotDescription) -> str:
    """A URDF without meshes, from our DH table: the fallback when the visual model is missing.

    Links ``base``, ``arm_base``, ``link_1`` … ``link_6``, ``flange``, ``tcp``, ``ft_sensor``;
    joint k+1 sits at Tz(d_k)·Tx(a_k)·Rx(α_k) in link k and turns about its z.
    """
    arm, mount = desc.arm, desc.mount
    ax, ay, az = mount.anchor_base_m
    lines = ['<?xml version="1.0"?>', f'<robot name="{arm.name}_on_diff_drive">']
    links = [
        FRAME_BASE,
        "arm_base",
        *(f"link_{k}" for k in range(1, 7)),
        "flange",
        "tcp",
        "ft_sensor",
    ]
    lines += [f'  <link name="{name}"/>' for name in links]

    def joint(
        name: str, kind: str, parent: str, child: str, xyz: Vec3, rpy: Vec3, extra: str = ""
    ) -> None:
        lines.append(
            f'  <joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{" ".join(map(_fmt, xyz))}" rpy="{" ".join(map(_fmt, rpy))}"/>'
            f"{extra}</joint>"
        )

    joint(
        "base_to_arm_base",
        "fixed",
        FRAME_BASE,
        "arm_base",
        (ax, ay, az),
        (0.0, 0.0, mount.mount_yaw_rad),
    )
    parent, xyz, rpy = "arm_base", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    for k in range(6):
        limit = (
            f'<axis xyz="0 0 1"/><limit lower="{_fmt(arm.q_min_rad[k])}" '
            f'upper="{_fmt(arm.q_max_rad[k])}" velocity="{_fmt(arm.qd_max_rad_s[k])}" '
            'effort="100"/>'
        )
        joint(arm.joint_names[k], "revolute", parent, f"link_{k + 1}", xyz, rpy, limit)
        parent = f"link_{k + 1}"
        xyz, rpy = (arm.a_m[k], 0.0, arm.d_m[k]), (arm.alpha_rad[k], 0.0, 0.0)
    joint("link_6_to_flange", "fixed", parent, "flange", xyz, rpy)
    joint("flange_to_tcp", "fixed", "flange", "tcp", mount.tcp_offset_flange_m, (0.0, 0.0, 0.0))
    joint(
        "flange_to_ft_sensor",
        "fixed",
        "flange",
        "ft_sensor",
        mount.sensor_offset_flange_m,
        mount.sensor_rpy_flange_rad,
    )
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def robot_urdf_for(desc: RobotDescription) -> tuple[str, str]:
    """(URDF, source): the visual model with ``package://`` mesh URIs, or the kinematic fallback."""
    try:
        from teachapp.kinematics.visual import robot_urdf
    except ImportError:
        return kinematic_urdf(desc), URDF_SOURCE_FALLBACK
    try:
        return robot_urdf(desc, mesh_uri="package"), URDF_SOURCE_VISUAL
    except Exception as exc:
        return kinematic_urdf(desc), f"{URDF_SOURCE_FALLBACK}; visual model failed: {exc}"
