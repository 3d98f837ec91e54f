"""The visual model: the whole mobile manipulator as URDF, meshes placed on our DH frames.

Tree of the URDF (root link ``base`` = Σ_B; the planar world→base joint is not part of it)::

    base (Σ_B: MiR-like box, two wheels, a front marker, a pedestal up to AP)
     └ fixed: AP, mount yaw ─ arm_base (Σ_M, carries base.dae) ─ dh_0
        └ shoulder_pan_joint ─ shoulder_link ─ dh_1
           └ shoulder_lift_joint ─ upper_arm_link ─ dh_2
              └ … ─ wrist_3_link ─ dh_6 ─ flange ─┬ tcp
                                                  └ ft_sensor

The kinematics come from OUR DH table (:class:`~teachapp.kinematics.arm_models.ArmModel`):
the frame of link k is the frame of joint k as in :mod:`teachapp.kinematics.mobile_manipulator`
(DH frame k−1 rotated by q_k about its z), joint k+1 sits at Tz(d_k)·Tx(a_k)·Rx(α_k) in it and
turns about its z. Joint angles are therefore UR's, exactly as in the pinocchio model.

Meshes (example-robot-data, UR classic frames) are placed with the constant transform

    C_k = T_{dh_k}^{-1} · T_{mesh_k}     (mesh frame k in DH frame k)

computed once from the example-robot-data URDF of the mesh set's classic arm at q = 0, with that
arm's own DH table. For ur3/ur5/ur10 every mesh therefore sits exactly where the
example-robot-data URDF puts it (tests: < 1 mm at random poses).

Other models borrow the closest classic set (e-series → same size, ``chimera-ur10`` → ur10):

- the three meshes that span one DH length along their own z — base (d1), upper arm (a2),
  forearm (a3) — are anchored at their proximal joint with the classic pose and stretched along
  that z by d1/d1_c, a2/a2_c, a3/a3_c (URDF mesh ``scale``), so both their ends meet the joints;
- the shoulder and wrist meshes are rigid on DH frame k with C_k.

What is left are seams where a wrist offset differs: |Δd4| at wrist 1, |Δd5| at wrist 2, |Δd6|
at wrist 3. For ``chimera-ur10`` (d4, d5, d6 of the UR10) they are zero; its meshes are
stretched by 0.927 (base), 1.0011 (upper arm), 0.9988 (forearm). For the e-series they are up to
24 mm (``docs/kinematics.md``). Kinematics never depend on the meshes.
"""

from __future__ import annotations

import importlib.metadata
import math
from collections.abc import Iterator
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal
from urllib.parse import unquote

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from teachapp.errors import ModelError
from teachapp.kinematics.arm_models import ARM_MODELS, ArmModel
from teachapp.kinematics.dh import dh_frames
from teachapp.kinematics.mobile_manipulator import (
    FRAME_ARM_BASE,
    FRAME_BASE,
    FRAME_FLANGE,
    FRAME_SENSOR,
    FRAME_TCP,
    RobotDescription,
    T_flange_sensor,
    T_flange_tcp,
    dh_frame_name,
)


def quoteattr(text: str) -> str:
    """``text`` as a quoted XML attribute value, the result of ``xml.sax.saxutils.quoteattr``.

    Written out because importing ``xml.sax.saxutils`` imports ``urllib.request`` and ``ssl``
    (≈ 50 ms of every ``teachapp simulate``, which writes this URDF into its recording).
    """
    text = text.replace("&", "&amp;").replace(">", "&gt;").replace("<", "&lt;")
    text = text.replace("\n", "&#10;").replace("\r", "&#13;").replace("\t", "&#9;")
    if '"' not in text:
        return f'"{text}"'
    if "'" not in text:
        return f"'{text}'"
    return '"{}"'.format(text.replace('"', "&quot;"))


Array = NDArray[np.float64]
MeshUri = Literal["file", "package"]
MeshSet = Literal["ur3", "ur5", "ur10"]

ERD_DISTRIBUTION = "example-robot-data"
ERD_UR_PREFIX = "robots/ur_description"
"""Path of the UR description inside example-robot-data's share directory (and package)."""
_ERD_SHARE = "cmeel.prefix/share/example-robot-data"

ARM_LINK_NAMES: tuple[str, str, str, str, str, str] = (
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)
"""Link k (k = 1..6) moves with joint k; its frame is joint k's frame (DH k−1 turned by q_k)."""

ERD_LINK_NAMES: tuple[str, ...] = ("base_link", *ARM_LINK_NAMES)
"""The example-robot-data link that carries mesh k (k = 0..6), in UR classic frames."""
MESH_FILES: tuple[str, ...] = (
    "base",
    "shoulder",
    "upperarm",
    "forearm",
    "wrist1",
    "wrist2",
    "wrist3",
)

# Rated joint torques [N·m] as in ROS-Industrial's ur_description (a URDF needs an effort;
# teachapp does not use it).
_EFFORT_N_M: dict[str, tuple[float, ...]] = {
    "ur3": (56.0, 56.0, 28.0, 12.0, 12.0, 12.0),
    "ur5": (150.0, 150.0, 150.0, 28.0, 28.0, 28.0),
    "ur10": (330.0, 330.0, 150.0, 54.0, 54.0, 54.0),
}

# The drawn MiR-like base [m]: footprint box, drive wheels on the axle through Σ_B's origin.
BASE_BOX_SIZE_M = (0.9, 0.58, 0.30)  # [m] length (x), width (y), height (z)
BASE_CLEARANCE_M = 0.05  # [m] floor to the underside of the box; its top is at 0.35 m
WHEEL_RADIUS_M = 0.1  # [m]
WHEEL_WIDTH_M = 0.05  # [m]
PEDESTAL_SIZE_M = 0.2  # [m] side of the square column from the box top up to AP


def mesh_set_for(arm: ArmModel) -> MeshSet:
    """The classic mesh set drawn for ``arm``: ur3e→ur3, ur5e→ur5, ur10e/ur16e/chimera→ur10.

    A custom model gets the set whose |a2| + |a3| is closest to its own.
    """
    reach_m = abs(arm.a2) + abs(arm.a3)
    by_name = {"ur3": "ur3", "ur3e": "ur3", "ur5": "ur5", "ur5e": "ur5"}
    if arm.name in by_name:
        return by_name[arm.name]  # type: ignore[return-value]
    if arm.name in ("ur10", "ur10e", "ur16e", "chimera-ur10"):
        return "ur10"
    sets: tuple[MeshSet, ...] = ("ur3", "ur5", "ur10")
    return min(sets, key=lambda s: abs(abs(ARM_MODELS[s].a2) + abs(ARM_MODELS[s].a3) - reach_m))


@lru_cache(maxsize=1)
def erd_share_dir() -> Path:
    """example-robot-data's share directory (holds ``robots/ur_description``), via its metadata."""
    try:
        dist = importlib.metadata.distribution(ERD_DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError as exc:
        raise ModelError(
            "the example-robot-data distribution is not installed; it provides the UR meshes"
        ) from exc
    # The usual layout first: reading the distribution's RECORD (1000+ files) costs ≈ 50 ms.
    usual = Path(str(dist.locate_file(_ERD_SHARE)))
    if (usual / ERD_UR_PREFIX / "urdf" / "ur10_robot.urdf").is_file():
        return usual
    for f in dist.files or ():
        if str(f).endswith(f"{ERD_UR_PREFIX}/urdf/ur10_robot.urdf"):
            path = Path(str(dist.locate_file(f)))
            return path.parents[3]
    return Path(str(dist.locate_file(_ERD_SHARE)))


def erd_urdf_path(mesh_set: MeshSet) -> Path:
    """The example-robot-data URDF of a classic arm (``ur10_robot.urdf`` …)."""
    path = erd_share_dir() / ERD_UR_PREFIX / "urdf" / f"{mesh_set}_robot.urdf"
    if not path.is_file():
        raise ModelError(f"example-robot-data has no {path.name}; reinstall example-robot-data")
    return path


def mesh_uri(mesh_set: MeshSet, mesh: str, kind: MeshUri) -> str:
    """URI of a visual mesh: ``file:///…/base.dae`` or ``package://example-robot-data/…``."""
    rel = f"{ERD_UR_PREFIX}/meshes/{mesh_set}/visual/{mesh}.dae"
    if kind == "package":
        return f"package://{ERD_DISTRIBUTION}/{rel}"
    # Not percent-encoded: yourdfpy (and so viser) strips "file://" and opens the rest as is.
    return "file://" + (erd_share_dir() / rel).resolve().as_posix()


def resolve_mesh_filename(fname: str) -> str:
    """Local path of a mesh URI of :func:`robot_urdf` (``package://example-robot-data/…`` or
    ``file://…``); other names are returned unchanged.

    A filename handler for ``yourdfpy.URDF.load(..., filename_handler=resolve_mesh_filename)``,
    e.g. for the URDF stored in a recording (package URIs).
    """
    package = f"package://{ERD_DISTRIBUTION}/"
    if fname.startswith(package):
        return str(erd_share_dir() / fname[len(package) :])
    if fname.startswith("file://"):
        path = fname[len("file://") :]
        return path if Path(path).exists() else unquote(path)
    return fname


def _se3(T: Array) -> pin.SE3:
    return pin.SE3(np.asarray(T[:3, :3]), np.asarray(T[:3, 3]))


@lru_cache(maxsize=3)
def _mesh_in_dh(mesh_set: MeshSet) -> tuple[pin.SE3, ...]:
    """C_k = T_{dh_k}^{-1} · T_{mesh_k}, k = 0..6, from the example-robot-data URDF at q = 0.

    example-robot-data's ``base`` frame (``base_link`` turned by π about z) is DH frame 0, UR's
    base, and its ``tool0`` is DH frame 6; ``tests/test_kinematics_fk.py`` checks both.
    """
    model = pin.buildModelFromUrdf(str(erd_urdf_path(mesh_set)))
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    T_erd_dh0 = data.oMf[model.getFrameId("base")]
    frames = dh_frames(ARM_MODELS[mesh_set], np.zeros(6))
    out = []
    for k, link in enumerate(ERD_LINK_NAMES):
        T_dh0_mesh = T_erd_dh0.inverse() * data.oMf[model.getFrameId(link)]
        out.append(_snap(_se3(frames[k]).inverse() * T_dh0_mesh))
    return tuple(out)


def _snap(T: pin.SE3) -> pin.SE3:
    """Remove the round-off of the URDF's 11-digit π: C_k rotates by multiples of 90°.

    Rotation entries within 1e-9 of an integer become that integer, translations are rounded
    to 1e-9 m (the URDF gives them to 1e-6 m). Anything else is left as it is.
    """
    rot = T.rotation.copy()
    near = np.abs(rot - np.round(rot)) < 1e-9
    rot[near] = np.round(rot[near])
    if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-12):
        rot = T.rotation
    return pin.SE3(rot, np.round(T.translation, 9))


# Meshes that span one DH length along their own z: mesh index → index into d_m / a_m.
_STRETCHED_MESHES: dict[int, tuple[str, int]] = {0: ("d_m", 0), 2: ("a_m", 1), 3: ("a_m", 2)}


def mesh_stretch(arm: ArmModel, k: int) -> float:
    """Scale of mesh k along its z: (our DH length) / (the mesh set's classic one); 1 if rigid."""
    if k not in _STRETCHED_MESHES:
        return 1.0
    field, i = _STRETCHED_MESHES[k]
    classic = ARM_MODELS[mesh_set_for(arm)]
    return float(getattr(arm, field)[i] / getattr(classic, field)[i])


def mesh_origin(arm: ArmModel, k: int) -> pin.SE3:
    """Pose of mesh k in the frame of the link that carries it (``arm_base`` for k = 0, else
    link k = joint k's frame): P_k · C_k for a rigid mesh; for a stretched one its classic pose
    P_k,classic · C_k (anchored at the proximal joint, which does not depend on the length)."""
    mesh_set = mesh_set_for(arm)
    C_k = _mesh_in_dh(mesh_set)[k]
    if k == 0:
        return C_k
    placement_arm = ARM_MODELS[mesh_set] if k in _STRETCHED_MESHES else arm
    return _dh_placement(placement_arm, k) * C_k


def _dh_placement(arm: ArmModel, k: int) -> pin.SE3:
    """P_k = Tz(d_k) · Tx(a_k) · Rx(α_k): DH frame k in the frame of joint k (k = 1..6)."""
    i = k - 1
    rot = pin.utils.rotate("x", arm.alpha_rad[i])
    return pin.SE3(rot, np.array([arm.a_m[i], 0.0, arm.d_m[i]]))


def _f(x: float) -> str:
    """A float for the URDF: round-trip exact, tiny round-off written as 0."""
    return "0" if abs(x) < 1e-15 else repr(float(x))


def _origin(T: pin.SE3) -> str:
    rpy = pin.rpy.matrixToRpy(T.rotation)
    xyz = " ".join(_f(v) for v in T.translation)
    return f'<origin xyz="{xyz}" rpy="{" ".join(_f(v) for v in rpy)}"/>'


def _mesh_geometry(uri: str, stretch: float) -> str:
    scale = "" if stretch == 1.0 else f' scale="1 1 {_f(stretch)}"'
    return f'<mesh filename="{uri}"{scale}/>'


def _visual(T: pin.SE3, geometry: str, material: str | None = None) -> str:
    mat = f'<material name="{material}"/>' if material else ""
    return f"<visual>{_origin(T)}<geometry>{geometry}</geometry>{mat}</visual>"


def _link(name: str, visuals: tuple[str, ...] = ()) -> str:
    return f"  <link name={quoteattr(name)}>{''.join(visuals)}</link>"


def _fixed(parent: str, child: str, T: pin.SE3) -> str:
    return (
        f'  <joint name="{parent}_to_{child}" type="fixed"><parent link="{parent}"/>'
        f'<child link="{child}"/>{_origin(T)}</joint>'
    )


_MATERIALS = (
    '  <material name="base_grey"><color rgba="0.55 0.57 0.6 1"/></material>',
    '  <material name="wheel_black"><color rgba="0.08 0.08 0.08 1"/></material>',
    '  <material name="front_yellow"><color rgba="0.95 0.75 0.1 1"/></material>',
    '  <material name="pedestal_grey"><color rgba="0.35 0.36 0.38 1"/></material>',
)


def _base_visuals(desc: RobotDescription) -> tuple[str, ...]:
    """The diff-drive base in Σ_B: box, two wheels on the y axle, front marker, pedestal."""
    lx, ly, lz = BASE_BOX_SIZE_M
    top_m = BASE_CLEARANCE_M + lz
    box = pin.SE3(np.eye(3), np.array([0.0, 0.0, BASE_CLEARANCE_M + lz / 2]))
    visuals = [_visual(box, f'<box size="{lx} {ly} {lz}"/>', "base_grey")]
    wheel_rot = pin.utils.rotate("x", math.pi / 2)  # cylinder axis z → y
    for side in (1.0, -1.0):
        y_m = side * (ly / 2 + WHEEL_WIDTH_M / 2)
        wheel = pin.SE3(wheel_rot, np.array([0.0, y_m, WHEEL_RADIUS_M]))
        geom = f'<cylinder radius="{WHEEL_RADIUS_M}" length="{WHEEL_WIDTH_M}"/>'
        visuals.append(_visual(wheel, geom, "wheel_black"))
    marker = pin.SE3(np.eye(3), np.array([lx / 2 - 0.04, 0.0, top_m + 0.01]))
    visuals.append(_visual(marker, '<box size="0.08 0.3 0.02"/>', "front_yellow"))
    ax, ay, az = desc.mount.anchor_base_m
    if az > top_m + 1e-3:
        height_m = az - top_m
        column = pin.SE3(np.eye(3), np.array([ax, ay, top_m + height_m / 2]))
        size = f"{PEDESTAL_SIZE_M} {PEDESTAL_SIZE_M} {_f(height_m)}"
        visuals.append(_visual(column, f'<box size="{size}"/>', "pedestal_grey"))
    return tuple(visuals)


def _lines(desc: RobotDescription, kind: MeshUri) -> Iterator[str]:
    arm = desc.arm
    mesh_set = mesh_set_for(arm)
    effort = _EFFORT_N_M[mesh_set]

    def mesh(k: int) -> str:
        return _visual(
            mesh_origin(arm, k),
            _mesh_geometry(mesh_uri(mesh_set, MESH_FILES[k], kind), mesh_stretch(arm, k)),
        )

    yield '<?xml version="1.0" encoding="utf-8"?>'
    yield f"<robot name={quoteattr(f'teachapp_{arm.name}')}>"
    yield "  <!-- Generated by teachapp.kinematics.visual from the DH table; do not edit. -->"
    yield from _MATERIALS
    yield _link(FRAME_BASE, _base_visuals(desc))
    yaw = desc.mount.mount_yaw_rad
    T_base_arm = pin.SE3(pin.utils.rotate("z", yaw), np.array(desc.mount.anchor_base_m))
    yield _fixed(FRAME_BASE, FRAME_ARM_BASE, T_base_arm)
    yield _link(FRAME_ARM_BASE, (mesh(0),))
    yield _link(dh_frame_name(0))
    yield _fixed(FRAME_ARM_BASE, dh_frame_name(0), pin.SE3.Identity())
    parent = FRAME_ARM_BASE
    placement = pin.SE3.Identity()  # joint k in the frame of link k−1
    for k in range(1, 7):
        link = ARM_LINK_NAMES[k - 1]
        P_k = _dh_placement(arm, k)
        name = arm.joint_names[k - 1]
        lo, hi = arm.q_min_rad[k - 1], arm.q_max_rad[k - 1]
        yield (
            f'  <joint name={quoteattr(name)} type="revolute"><parent link="{parent}"/>'
            f'<child link="{link}"/>{_origin(placement)}<axis xyz="0 0 1"/>'
            f'<limit lower="{_f(lo)}" upper="{_f(hi)}" velocity="{_f(arm.qd_max_rad_s[k - 1])}"'
            f' effort="{_f(effort[k - 1])}"/></joint>'
        )
        yield _link(link, (mesh(k),))
        yield _link(dh_frame_name(k))
        yield _fixed(link, dh_frame_name(k), P_k)
        parent = link
        placement = P_k
    yield _link(FRAME_FLANGE)
    yield _fixed(dh_frame_name(6), FRAME_FLANGE, pin.SE3.Identity())
    for name, T in (
        (FRAME_TCP, T_flange_tcp(desc.mount)),
        (FRAME_SENSOR, T_flange_sensor(desc.mount)),
    ):
        yield _link(name)
        yield _fixed(FRAME_FLANGE, name, T)
    yield "</robot>"


def robot_urdf(desc: RobotDescription, *, mesh_uri: MeshUri = "file") -> str:
    """URDF text of the whole mobile manipulator, root link ``base`` (Σ_B).

    ``mesh_uri="file"``: absolute ``file://`` URIs of this installation (for the live view);
    ``"package"``: ``package://example-robot-data/robots/ur_description/meshes/…`` (portable; for
    recordings). Joint names, limits (position [rad], velocity [rad/s]) are the arm model's.
    """
    if mesh_uri not in ("file", "package"):
        raise ModelError(f"mesh_uri must be 'file' or 'package', not {mesh_uri!r}")
    return "\n".join(_lines(desc, mesh_uri)) + "\n"


def write_robot_urdf(
    desc: RobotDescription, directory: Path, *, mesh_uri: MeshUri = "file"
) -> Path:
    """Write :func:`robot_urdf` to ``directory/teachapp_<model>.urdf`` and return the path."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"teachapp_{desc.arm.name}.urdf"
    path.write_text(robot_urdf(desc, mesh_uri=mesh_uri), encoding="utf-8")
    return path


def load_yourdfpy(urdf_text: str, *, load_meshes: bool = True) -> Any:
    """A ``yourdfpy.URDF`` of :func:`robot_urdf` text (file or package URIs), for ``ViserUrdf``."""
    import io

    import yourdfpy

    return yourdfpy.URDF.load(
        io.BytesIO(urdf_text.encode("utf-8")),
        build_scene_graph=True,
        load_meshes=load_meshes,
        filename_handler=resolve_mesh_filename,
    )
