"""The ghost robot: a second, translucent robot in the scene that shows a program before it runs.

Scene tree::

    /ghost                      Σ_B of the ghost in Σ_W (moved to the previewed base pose)
      /ghost/robot              the robot's URDF, every mesh one translucent colour

The ghost is built on the first :meth:`GhostRobot.show` (its meshes reach every page only when
a preview is asked for: a page that never previews never pays for them) and hidden, not
removed, afterwards. Its joints are moved like the live robot's
(:class:`~teachapp.webapp.scene.UrdfPoser`), its base like ``/base``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import viser
from numpy.typing import NDArray

from teachapp.geometry.rotation import quat_wxyz_about_z
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.webapp.scene import UrdfPoser

Array = NDArray[np.float64]

GHOST_RGBA = (0.25, 0.55, 1.0, 0.35)  # light blue, 35 % opaque: the live robot shows through


class GhostRobot:
    """The translucent robot of the program preview (module docstring)."""

    def __init__(
        self,
        server: viser.ViserServer,
        desc: RobotDescription,
        urdf: Any,
        *,
        rgba: tuple[float, float, float, float] = GHOST_RGBA,
    ) -> None:
        self.server = server
        self.desc = desc
        self._urdf_model = urdf
        self.rgba = rgba
        self.frame: viser.FrameHandle | None = None
        self.urdf: Any = None
        self._poser: UrdfPoser | None = None
        self._base_pose = (math.nan, math.nan, math.nan)
        self.q_rad: Array | None = None
        """The joints shown last [rad] (None before the first :meth:`show`)."""
        self.base_pose_world: Array | None = None
        """The base pose (x [m], y [m], θ [rad]) in Σ_W shown last."""

    @property
    def visible(self) -> bool:
        return self.frame is not None and bool(self.frame.visible)

    def _build(self) -> None:
        from viser.extras import ViserUrdf

        self.frame = self.server.scene.add_frame("/ghost", show_axes=False)
        self.urdf = ViserUrdf(
            self.server,
            self._urdf_model,
            root_node_name="/ghost/robot",
            mesh_color_override=self.rgba,
        )
        self._poser = UrdfPoser(self.urdf, tuple(self.desc.arm.joint_names))

    def show(self, q_rad: Array, base_pose_world: Array) -> None:
        """The ghost at joints ``q_rad`` [rad] on a base at (x [m], y [m], θ [rad]) in Σ_W."""
        if self.frame is None:
            self._build()
        assert self.frame is not None and self._poser is not None
        x, y, theta = (float(v) for v in np.asarray(base_pose_world, dtype=float).reshape(3))
        if (x, y, theta) != self._base_pose:
            self._base_pose = (x, y, theta)
            self.frame.position = (x, y, 0.0)
            self.frame.wxyz = np.array(quat_wxyz_about_z(theta))
        q = np.asarray(q_rad, dtype=float).reshape(-1)
        self._poser.update(q)
        self.q_rad = q.copy()
        self.base_pose_world = np.array([x, y, theta])
        if not self.frame.visible:
            self.frame.visible = True

    def hide(self) -> None:
        if self.frame is not None and self.frame.visible:
            self.frame.visible = False


__all__ = ["GHOST_RGBA", "GhostRobot"]
