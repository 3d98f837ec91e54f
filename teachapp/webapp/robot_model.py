"""The robot's URDF for the view: UR meshes placed on the frames of our kinematic model.

The live page draws :func:`teachapp.kinematics.visual.robot_urdf` of its robot description; the
replay page and the ``.viser`` export draw the URDF stored in the recording (``package://``
mesh URIs), so a recording shows the robot it was made with. Root link ``base`` = Σ_B (with the
base's box, wheels, front marker and pedestal); the planar base joint is not in the URDF: the view
moves the scene node of ``base`` to the base pose.
"""

from __future__ import annotations

from typing import Any

from teachapp.errors import ModelError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.kinematics.visual import load_yourdfpy, robot_urdf


def view_urdf(desc: RobotDescription) -> Any:
    """A ``yourdfpy.URDF`` of the robot (meshes loaded), for ``viser.extras.ViserUrdf``."""
    return load_yourdfpy(robot_urdf(desc, mesh_uri="file"))


def urdf_from_text(urdf_text: str) -> Any:
    """A ``yourdfpy.URDF`` from URDF text (e.g. a recording's /robot_description)."""
    try:
        return load_yourdfpy(urdf_text)
    except Exception as exc:  # yourdfpy raises many types on a bad file
        raise ModelError(f"the robot description (URDF) cannot be loaded: {exc}") from exc
