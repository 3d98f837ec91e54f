"""parse_urdf_joints reads a URDF's joints as ElementTree sees them.

Oracle: the same URDF read with ``xml.etree.ElementTree`` (``iter("joint")``, ``find`` of the
direct children), the reading parse_urdf_joints replaced: the URDFs a recording embeds (visual
and kinematic fallback, several arms and mounts) and hand-written corner cases.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from teachapp.errors import RecordingError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.kinematics.visual import robot_urdf
from teachapp.recording.frames import kinematic_urdf, parse_urdf_joints


def _floats3(text: str | None, default: tuple[float, float, float]) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split()) if text else default


def _by_element_tree(urdf: str) -> list[tuple[object, ...]]:
    """(name, type, parent, child, xyz, rpy, axis) of each joint with a parent and a child."""
    out = []
    for joint in ET.fromstring(urdf).iter("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            continue
        origin, axis = joint.find("origin"), joint.find("axis")
        out.append(
            (
                joint.get("name", ""),
                joint.get("type", "fixed"),
                parent.get("link", ""),
                child.get("link", ""),
                _floats3(origin.get("xyz") if origin is not None else None, (0.0, 0.0, 0.0)),
                _floats3(origin.get("rpy") if origin is not None else None, (0.0, 0.0, 0.0)),
                _floats3(axis.get("xyz") if axis is not None else None, (1.0, 0.0, 0.0)),
            )
        )
    return out


def _same_rotation(quat_xyzw: tuple[float, ...], rpy: tuple[float, ...]) -> bool:
    """The quaternion and the URDF roll-pitch-yaw give the same rotation (pinocchio's)."""
    x, y, z, w = quat_xyzw
    from_quat = pin.Quaternion(w, x, y, z).toRotationMatrix()
    return bool(np.allclose(from_quat, pin.rpy.rpyToMatrix(*rpy), atol=1e-12))


def _assert_read_alike(urdf: str) -> None:
    want = _by_element_tree(urdf)
    got = parse_urdf_joints(urdf)
    assert [(j.name, j.type, j.parent, j.child, j.xyz_m, j.axis) for j in got] == [
        (w[0], w[1], w[2], w[3], w[4], w[6]) for w in want
    ]
    for j, w in zip(got, want, strict=True):
        assert _same_rotation(j.quat_xyzw, w[5]), j.name


@pytest.mark.parametrize(
    ("model", "mount"),
    [
        ("chimera-ur10", {}),
        ("ur5e", {"mount_yaw_rad": 0.4, "tcp_offset_flange_m": (0.0, 0.0, 0.12)}),
        ("ur3", {"sensor_rpy_flange_rad": (0.1, -0.2, 0.3), "anchor_base_m": (0.1, 0.2, 0.8)}),
    ],
)
def test_the_urdfs_a_recording_embeds_read_as_element_tree_reads_them(
    model: str, mount: dict[str, object]
) -> None:
    """The visual URDF (package mesh URIs) and the kinematic fallback, three arms and mounts."""
    desc = RobotDescription.named(model, **mount)
    _assert_read_alike(robot_urdf(desc, mesh_uri="package"))
    _assert_read_alike(kinematic_urdf(desc))


def test_corner_cases_read_as_element_tree_reads_them() -> None:
    """A transmission's <joint> (no links) is skipped, only direct children count, the first
    of each is taken, joints nested anywhere are found, a default namespace hides every tag."""
    urdf = """<?xml version="1.0"?>
<robot name="r">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="j1" type="revolute">
    <parent link="a"/><child link="b"/><origin xyz="1 2 3"/><axis xyz="0 1 0"/>
    <origin xyz="9 9 9" rpy="1 1 1"/><child link="z"/>
  </joint>
  <joint name="j2"><wrapper><parent link="x"/><child link="y"/></wrapper></joint>
  <group><joint name="j3" type="fixed"><child link="c"/><parent link="b"/>
    <origin rpy="0.1 0.2 0.3"/></joint></group>
  <transmission name="t"><joint name="j1"><hardwareInterface>x</hardwareInterface></joint>
  </transmission>
</robot>
"""
    _assert_read_alike(urdf)
    assert [j.name for j in parse_urdf_joints(urdf)] == ["j1", "j3"]
    namespaced = (
        '<robot xmlns="urn:x"><joint name="j"><parent link="a"/><child link="b"/></joint></robot>'
    )
    _assert_read_alike(namespaced)
    assert parse_urdf_joints(namespaced) == []


@pytest.mark.parametrize("text", ["", "<robot>", "<robot><joint></robot>", "not xml at all"])
def test_invalid_xml_is_a_recording_error_with_element_trees_reason(text: str) -> None:
    """What is not XML raises RecordingError naming the parser's reason and position."""
    with pytest.raises(ET.ParseError) as et:
        ET.fromstring(text)
    with pytest.raises(RecordingError) as ours:
        parse_urdf_joints(text)
    assert str(ours.value) == f"the robot URDF is not valid XML: {et.value}"
