"""The first view of a page: a camera that frames a box (the robot, its circles and arrows).

A pinhole camera with vertical field of view φ looks along −d (``d``: unit vector from the
target to the eye, here from the front left and above) at the box centre shifted sideways so
that the box lands in the middle of the part of the page left of the control panel. The
distance D is the smallest for which every corner p of the box projects inside that part,
with a margin::

    f = −d,  r = f × z / |f × z|,  u = r × f,  e = c + D d + (s / f_px) D r
    x_c = (p − e)·r,  y_c = (p − e)·u,  z_c = (p − e)·f
    |x_c / z_c + s / f_px| ≤ m · w_free / (2 f_px),  |y_c / z_c| ≤ m · tan(φ / 2)

with c the box centre, e the eye, f_px = (h / 2) / tan(φ / 2) the focal length of a page h
pixels high, w_free the page's width left of the panel, s half the panel's width [px] (the box
centre lands s pixels left of the image centre) and m < 1 the margin. Both live and replay
pages use it (one module below both, so neither imports the other).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import viser
from numpy.typing import NDArray

Array = NDArray[np.float64]

VIEW_DIRECTION = (0.62, -0.64, 0.46)  # from the target towards the eye: front left, above
FOV_RAD = math.radians(50.0)  # vertical field of view (viser's default is 75°: more distortion)
VIEWPORT_PX = (1280, 800)  # the page's size the first view is made for (width, height)
PANEL_PX = 400  # width of the control panel (viser's "large" = 24 em of 16 px, and a margin)
MARGIN = 0.85  # the box fills at most 85 % of the free width or height


@dataclass(frozen=True, slots=True)
class CameraPose:
    """Where a camera is and what it looks at, in Σ_W [m]; ``fov_rad`` vertical."""

    position: Array
    look_at: Array
    fov_rad: float


def box_corners(lo_m: Array, hi_m: Array) -> Array:
    """The 8 corners (8, 3) of the axis-aligned box [``lo_m``, ``hi_m``]."""
    lo, hi = np.asarray(lo_m, dtype=float), np.asarray(hi_m, dtype=float)
    pick = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=bool)
    return np.where(pick, hi, lo)


def _basis(direction: Array) -> tuple[Array, Array, Array]:
    """(forward, right, up) of a camera looking along −``direction`` with +z up."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    f = -d
    r = np.cross(f, np.array([0.0, 0.0, 1.0]))
    r = r / np.linalg.norm(r)
    return f, r, np.cross(r, f)


def frame_box(
    lo_m: Array,
    hi_m: Array,
    *,
    direction: tuple[float, float, float] = VIEW_DIRECTION,
    fov_rad: float = FOV_RAD,
    viewport_px: tuple[int, int] = VIEWPORT_PX,
    panel_px: int = PANEL_PX,
    margin: float = MARGIN,
) -> CameraPose:
    """The camera pose that frames the box [``lo_m``, ``hi_m``] (Σ_W, [m]) left of the panel.

    See the module docstring for the conditions; D is found by bisection (the corners' fit
    improves monotonically with D)."""
    lo, hi = np.asarray(lo_m, dtype=float), np.asarray(hi_m, dtype=float)
    centre = 0.5 * (lo + hi)
    corners = box_corners(lo, hi)
    f, r, u = _basis(np.asarray(direction))
    width_px, height_px = viewport_px
    free_px = max(width_px - panel_px, 0.25 * width_px)
    f_px = (height_px / 2) / math.tan(fov_rad / 2)  # focal length [px]
    tan_y = margin * math.tan(fov_rad / 2)
    tan_x = margin * (free_px / 2) / f_px
    shift_px = panel_px / 2 if width_px - panel_px >= 0.25 * width_px else 0.0

    def eye(distance_m: float) -> Array:
        # The box centre projects shift_px to the left of the image centre: the middle of the
        # free part of the page.
        return centre - distance_m * f + (shift_px / f_px) * distance_m * r

    def fits(distance_m: float) -> bool:
        rel = corners - eye(distance_m)
        z = rel @ f
        if np.any(z <= 0.0):
            return False
        x = rel @ r / z + shift_px / f_px  # relative to the free part's centre
        y = rel @ u / z
        return bool(np.all(np.abs(x) <= tan_x) and np.all(np.abs(y) <= tan_y))

    near, far = 0.0, 1.0
    while not fits(far):
        far *= 2.0
    for _ in range(50):
        mid = 0.5 * (near + far)
        near, far = (near, mid) if fits(mid) else (mid, far)
    position = eye(far)
    return CameraPose(position, position + far * f, fov_rad)


def set_initial_camera(server: viser.ViserServer, pose: CameraPose) -> None:
    """Every new page (and *Reset view*) starts at ``pose``."""
    server.initial_camera.fov = pose.fov_rad
    server.initial_camera.look_at = np.asarray(pose.look_at, dtype=float)
    server.initial_camera.position = np.asarray(pose.position, dtype=float)


__all__ = ["CameraPose", "box_corners", "frame_box", "set_initial_camera"]
