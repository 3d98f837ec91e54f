"""The visual URDF lines up with the kinematic model and with example-robot-data's UR URDFs."""

from __future__ import annotations

import math
import socket
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given
from hypothesis import strategies as st

from teachapp.errors import ModelError
from teachapp.kinematics.arm_models import ARM_MODELS, MODEL_NAMES
from teachapp.kinematics.mobile_manipulator import (
    FRAME_ARM_BASE,
    FRAME_BASE,
    FRAME_FLANGE,
    FRAME_SENSOR,
    FRAME_TCP,
    RobotDescription,
    build_arm_model,
    dh_frame_name,
)
from teachapp.kinematics.visual import (
    ARM_LINK_NAMES,
    ERD_LINK_NAMES,
    MESH_FILES,
    erd_urdf_path,
    load_yourdfpy,
    mesh_set_for,
    resolve_mesh_filename,
    robot_urdf,
    write_robot_urdf,
)

MOUNT = {
    "anchor_base_m": (-0.28, 0.05, 0.6),
    "mount_yaw_rad": 0.4,
    "tcp_offset_flange_m": (0.01, -0.02, 0.15),
    "sensor_offset_flange_m": (0.0, 0.0, 0.03),
    "sensor_rpy_flange_rad": (0.1, -0.2, 0.3),
}
RNG = np.random.default_rng(20190114)
POSES = RNG.uniform(-math.pi, math.pi, size=(25, 6))


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _T_base_arm_by_hand() -> np.ndarray:
    """Σ_M in Σ_B from the mount numbers: translation AP, rotation yaw about z."""
    T = np.eye(4)
    T[:3, :3] = _rz(MOUNT["mount_yaw_rad"])  # type: ignore[arg-type]
    T[:3, 3] = MOUNT["anchor_base_m"]
    return T


def _mesh_poses(urdf, q: np.ndarray) -> dict[str, tuple[np.ndarray, str]]:
    """Pose in Σ_B and file name of every mesh visual, as yourdfpy (viser's parser) sees it."""
    urdf.update_cfg(q)
    out = {}
    for name, link in urdf.link_map.items():
        for visual in link.visuals:
            if visual.geometry.mesh is None:
                continue
            T = urdf.get_transform(name, FRAME_BASE) @ visual.origin
            out[Path(visual.geometry.mesh.filename).stem] = (T, visual.geometry.mesh.filename)
    return out


@pytest.mark.parametrize("mesh_set", ["ur3", "ur5", "ur10"])
def test_meshes_sit_on_example_robot_data_link_frames(mesh_set: str) -> None:
    """For ur3/ur5/ur10 every mesh pose of our URDF equals the pose of the link that carries it
    in example-robot-data's own URDF (loaded with pinocchio), within 1 mm and 1 mrad, at random
    poses and with a yawed, offset mount; the mesh files are the same ones."""
    desc = RobotDescription.named(mesh_set, **MOUNT)
    urdf = load_yourdfpy(robot_urdf(desc), load_meshes=False)
    erd = pin.buildModelFromUrdf(str(erd_urdf_path(mesh_set)))  # type: ignore[arg-type]
    erd_data = erd.createData()
    T_base_arm = _T_base_arm_by_hand()
    for q in POSES:
        pin.framesForwardKinematics(erd, erd_data, q)
        # example-robot-data's `base` frame is the UR controller base (DH 0 = our arm_base).
        T_erd_arm = erd_data.oMf[erd.getFrameId("base")].homogeneous
        ours = _mesh_poses(urdf, q)
        assert len(ours) == 7
        for link, mesh in zip(ERD_LINK_NAMES, MESH_FILES, strict=True):
            expected = (
                T_base_arm
                @ np.linalg.inv(T_erd_arm)
                @ erd_data.oMf[erd.getFrameId(link)].homogeneous
            )
            T, filename = ours[mesh]
            assert np.linalg.norm(T[:3, 3] - expected[:3, 3]) < 1e-3, (link, q)
            assert np.abs(T[:3, :3] - expected[:3, :3]).max() < 1e-3, (link, q)
            assert filename.endswith(f"meshes/{mesh_set}/visual/{mesh}.dae")


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_urdf_frames_equal_the_kinematic_model(name: str) -> None:
    """Every named frame of the URDF (dh_0..dh_6, flange, tcp, ft_sensor, arm_base), loaded by
    pinocchio's URDF parser, equals the same frame of the kinematic model built from the DH
    table (build_arm_model), to 1e-9 m, at random poses; joint limits are the arm model's."""
    desc = RobotDescription.named(name, **MOUNT)
    from_urdf = pin.buildModelFromXML(robot_urdf(desc))
    kinematic = build_arm_model(desc)
    d_u, d_k = from_urdf.createData(), kinematic.createData()
    arm = desc.arm
    ids = [from_urdf.getJointId(j) for j in arm.joint_names]
    assert ids == sorted(ids) and from_urdf.nq == 6
    np.testing.assert_allclose(from_urdf.lowerPositionLimit, arm.q_min_rad)
    np.testing.assert_allclose(from_urdf.upperPositionLimit, arm.q_max_rad)
    np.testing.assert_allclose(from_urdf.velocityLimit, arm.qd_max_rad_s)
    frames = [FRAME_ARM_BASE, FRAME_FLANGE, FRAME_TCP, FRAME_SENSOR]
    frames += [dh_frame_name(k) for k in range(7)]
    for q in POSES[:10]:
        pin.framesForwardKinematics(from_urdf, d_u, q)
        pin.framesForwardKinematics(kinematic, d_k, q)
        for frame in frames:
            T_u = d_u.oMf[from_urdf.getFrameId(frame)].homogeneous
            T_k = d_k.oMf[kinematic.getFrameId(frame)].homogeneous
            np.testing.assert_allclose(T_u, T_k, atol=1e-9, err_msg=frame)


def _stretch(urdf, mesh: str) -> float:
    """The z scale of a mesh visual (1 when the URDF gives none)."""
    for link in urdf.link_map.values():
        for visual in link.visuals:
            m = visual.geometry.mesh
            if m is not None and Path(m.filename).stem == mesh:
                return 1.0 if m.scale is None else float(np.asarray(m.scale).reshape(-1)[-1])
    raise KeyError(mesh)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_mesh_seams_are_the_wrist_offset_differences(name: str) -> None:
    """Where mesh k−1 expects joint k (example-robot-data's joint origin in mesh k−1's frame,
    stretched with that mesh) against where mesh k is: the seams are 0 at joints 1–3 (base,
    upper arm, forearm are stretched to d1, a2, a3) and |Δd4|, |Δd5|, |Δd6| against the mesh
    set's classic arm at joints 4–6, at every pose. chimera-ur10 (UR10 wrist) has no seam at all;
    the stretch factors are d1/d1_c, a2/a2_c, a3/a3_c."""
    arm = ARM_MODELS[name]
    classic = ARM_MODELS[mesh_set_for(arm)]
    erd = pin.buildModelFromUrdf(str(erd_urdf_path(classic.name)))  # type: ignore[arg-type]
    expected_mm = [0.0, 0.0, 0.0] + [abs(arm.d_m[i] - classic.d_m[i]) * 1e3 for i in (3, 4, 5)]
    if name == "chimera-ur10":
        assert expected_mm == [0.0] * 6
    urdf = load_yourdfpy(robot_urdf(RobotDescription.named(name)), load_meshes=False)
    stretch = {mesh: _stretch(urdf, mesh) for mesh in MESH_FILES}
    assert stretch["base"] == pytest.approx(arm.d1 / classic.d1)
    assert stretch["upperarm"] == pytest.approx(arm.a2 / classic.a2)
    assert stretch["forearm"] == pytest.approx(arm.a3 / classic.a3)
    for q in POSES[:6]:
        poses = _mesh_poses(urdf, q)
        for k in range(1, 7):
            parent = poses[MESH_FILES[k - 1]][0]
            child = poses[MESH_FILES[k]][0]
            # example-robot-data: child = parent · jointPlacement · R(axis, q_k)
            joint = erd.jointPlacements[erd.getJointId(classic.joint_names[k - 1])].homogeneous
            joint[2, 3] *= stretch[MESH_FILES[k - 1]]  # the parent mesh is stretched along z
            designed = parent @ joint
            seam_mm = np.linalg.norm(designed[:3, 3] - child[:3, 3]) * 1e3
            assert seam_mm == pytest.approx(expected_mm[k - 1], abs=1e-6), (name, k)
            # the rest is a turn about the joint axis (mesh k's axis is the designed one)
            axis = _erd_axis(erd, k)
            R_rel = designed[:3, :3].T @ child[:3, :3]
            np.testing.assert_allclose(R_rel @ axis, axis, atol=1e-9)


def _erd_axis(erd: pin.Model, k: int) -> np.ndarray:
    """Axis of example-robot-data joint k in its child frame (RY or RZ joints only)."""
    short = erd.joints[k].shortname()
    axes = {"JointModelRY": [0.0, 1.0, 0.0], "JointModelRZ": [0.0, 0.0, 1.0]}
    return np.array(axes[short])


def test_mesh_sets_of_every_model() -> None:
    """e-series and chimera use the closest classic mesh set (ur3e→ur3, ur5e→ur5, ur10e, ur16e
    and chimera-ur10→ur10); the classic ones their own."""
    expected = {
        "ur3": "ur3",
        "ur3e": "ur3",
        "ur5": "ur5",
        "ur5e": "ur5",
        "ur10": "ur10",
        "ur10e": "ur10",
        "ur16e": "ur10",
        "chimera-ur10": "ur10",
    }
    assert {n: mesh_set_for(ARM_MODELS[n]) for n in MODEL_NAMES} == expected


def test_urdf_tree_names_and_base_primitives() -> None:
    """Root link is `base`; the tree holds arm_base, dh_0..dh_6, the six UR links, flange, tcp and
    ft_sensor; the base carries a box footprint 0.9 × 0.58 m, two wheels and a marker at +x."""
    urdf = load_yourdfpy(robot_urdf(RobotDescription.named("chimera-ur10")), load_meshes=False)
    assert urdf.base_link == FRAME_BASE
    names = set(urdf.link_map)
    assert {FRAME_ARM_BASE, FRAME_FLANGE, FRAME_TCP, FRAME_SENSOR} <= names
    assert {dh_frame_name(k) for k in range(7)} <= names
    assert set(ARM_LINK_NAMES) <= names
    visuals = urdf.link_map[FRAME_BASE].visuals
    boxes = [v for v in visuals if v.geometry.box is not None]
    wheels = [v for v in visuals if v.geometry.cylinder is not None]
    footprint = max(boxes, key=lambda v: float(np.prod(v.geometry.box.size)))
    assert tuple(footprint.geometry.box.size[:2]) == pytest.approx((0.9, 0.58))
    assert len(wheels) == 2
    assert sorted(v.origin[1, 3] for v in wheels) == pytest.approx([-0.315, 0.315])
    marker_x = max(v.origin[0, 3] for v in boxes)
    assert marker_x > 0.3  # the front marker is at +x


@pytest.mark.parametrize("kind", ["file", "package"])
def test_mesh_uris_resolve_to_installed_files(kind: str) -> None:
    """Both URI styles name existing .dae files: package URIs are the portable
    package://example-robot-data/robots/ur_description/meshes/… form."""
    text = robot_urdf(RobotDescription.named("ur5e"), mesh_uri=kind)  # type: ignore[arg-type]
    urdf = load_yourdfpy(text, load_meshes=False)
    files = [
        v.geometry.mesh.filename
        for link in urdf.link_map.values()
        for v in link.visuals
        if v.geometry.mesh is not None
    ]
    assert len(files) == 7
    prefix = "package://example-robot-data/robots/ur_description/meshes/ur5/visual/"
    for f in files:
        assert f.startswith(prefix if kind == "package" else "file://")
        assert Path(resolve_mesh_filename(f)).is_file()


def test_bad_mesh_uri_kind_is_a_model_error() -> None:
    """An unknown mesh_uri is refused with a ModelError naming the valid values."""
    with pytest.raises(ModelError, match="'file' or 'package'"):
        robot_urdf(RobotDescription.named("ur10"), mesh_uri="http")  # type: ignore[arg-type]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_viser_loads_the_urdf_from_a_file_and_from_package_uris(tmp_path: Path) -> None:
    """viser's ViserUrdf loads the written file (file URIs) and the package-URI text (through
    load_yourdfpy) with all seven meshes, and moves its joints."""
    import viser
    from viser.extras import ViserUrdf

    desc = RobotDescription.named("chimera-ur10")
    path = write_robot_urdf(desc, tmp_path)
    assert path.is_file() and path.parent == tmp_path
    server = viser.ViserServer(host="127.0.0.1", port=_free_port(), verbose=False)
    try:
        from_file = ViserUrdf(server, path, root_node_name="/robot_a")
        from_text = ViserUrdf(
            server, load_yourdfpy(robot_urdf(desc, mesh_uri="package")), root_node_name="/robot_b"
        )
        for viser_urdf in (from_file, from_text):
            # seven arm meshes (each one node or more) and five primitives of the base
            assert len(viser_urdf._urdf.scene.graph.nodes_geometry) >= 7 + 5
            limits = viser_urdf.get_actuated_joint_limits()
            assert list(limits) == list(desc.arm.joint_names)
            viser_urdf.update_cfg(np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0]))
    finally:
        server.stop()


@given(st.text(alphabet=st.sampled_from("ab\"'&<>\n\r\t;#é"), max_size=16) | st.text(max_size=16))
def test_urdf_attribute_quoting_is_the_standard_librarys(text: str) -> None:
    """The URDF's attribute quoting gives exactly xml.sax.saxutils.quoteattr's text."""
    from xml.sax.saxutils import quoteattr as reference

    from teachapp.kinematics.visual import quoteattr

    assert quoteattr(text) == reference(text)
