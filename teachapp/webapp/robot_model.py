"""The robot's URDF for the view: UR meshes placed on the frames of our kinematic model.

The live page draws :func:`teachapp.kinematics.visual.robot_urdf` of its robot description; the
replay page and the ``.viser`` export draw the URDF stored in the recording (``package://``
mesh URIs), so a recording shows the robot it was made with. Both draw the visual meshes
simplified (:func:`simplify_for_view`) so that a browser without a GPU keeps up. Root link
``base`` = Σ_B (with the base's box, wheels, front marker and pedestal); the planar base joint
is not in the URDF: the view moves the scene node of ``base`` to the base pose.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from teachapp.errors import ModelError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.kinematics.visual import load_yourdfpy, robot_urdf

log = logging.getLogger(__name__)

VIEW_FACE_FRACTION = 0.3
"""The share of a visual mesh's triangles the page draws [-] (see :func:`simplify_for_view`)."""
VIEW_MIN_FACES = 800
"""A mesh with this many triangles or fewer is drawn as it is [-]."""


def view_urdf(desc: RobotDescription) -> Any:
    """A ``yourdfpy.URDF`` of the robot (meshes loaded and simplified for the page), for
    ``viser.extras.ViserUrdf``."""
    return simplify_for_view(load_yourdfpy(robot_urdf(desc, mesh_uri="file")))


def simplify_for_view(urdf: Any, fraction: float = VIEW_FACE_FRACTION) -> Any:
    """Replace each visual mesh of ``urdf`` (in place; returned) by a quadric-decimated copy with
    about ``fraction`` of its triangles, at least :data:`VIEW_MIN_FACES`, in its main colour.

    The UR meshes have ≈ 116 000 triangles; a browser without a GPU renders them in software and
    then answers a key press only after its frame is done (``docs/benchmarks.md``, *Browser
    app*). The meshes come with their vertices split along every normal and texture seam; they
    are welded first (``merge_vertices``), otherwise the decimation tears the surface open along
    the seams. At 30 % every point of the original surface stays within 3 mm of the simplified
    one, no simplified vertex lies more than 2.5 mm off the original and the area is kept to a
    few per cent (``tests/test_webapp_view_cost.py``); thin ridges and small rounded details
    flatten. Kinematics never use these meshes. A mesh that cannot be simplified is drawn as it
    is (logged)."""
    import trimesh

    geometry = urdf.scene.geometry
    for name, mesh in list(geometry.items()):
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) <= VIEW_MIN_FACES:
            continue
        target_faces = max(VIEW_MIN_FACES, int(len(mesh.faces) * fraction))
        welded = mesh.copy()
        welded.merge_vertices(merge_tex=True, merge_norm=True)
        try:
            simple = welded.simplify_quadric_decimation(face_count=target_faces)
        except Exception as exc:  # an odd mesh, or a trimesh without the simplifier
            log.warning("teachapp: mesh %s drawn unsimplified (%r)", name, exc)
            continue
        if len(simple.faces) == 0:
            continue
        simple.visual = trimesh.visual.ColorVisuals(simple, face_colors=_main_color(mesh))
        geometry[name] = simple
    return urdf


def _main_color(mesh: Any) -> np.ndarray:
    """The RGBA colour [0–255] a mesh mostly has (its material's, or its most common one)."""
    material = getattr(mesh.visual, "material", None)
    color = getattr(material, "main_color", None)
    if color is None:
        color = getattr(mesh.visual, "main_color", None)
    if color is None:
        return np.array([180, 180, 180, 255], dtype=np.uint8)
    return np.asarray(color, dtype=np.uint8)


def urdf_from_text(urdf_text: str) -> Any:
    """A ``yourdfpy.URDF`` from URDF text (e.g. a recording's /robot_description), its meshes
    simplified for the page as in :func:`view_urdf`."""
    try:
        urdf = load_yourdfpy(urdf_text)
    except Exception as exc:  # yourdfpy raises many types on a bad file
        raise ModelError(f"the robot description (URDF) cannot be loaded: {exc}") from exc
    return simplify_for_view(urdf)
