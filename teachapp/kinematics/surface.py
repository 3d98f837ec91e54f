"""The shoulder-singularity surface in half-tangent joint space (paper Figure 1, Eq. 4–5).

With v_i = tan(q_i / 2) the shoulder factor S = a2 cos q2 + a3 cos(q2+q3) + d5 sin(q2+q3+q4)
(``CONTROL_SPEC.md`` §2.2) vanishes on a surface in (v2, v3, v4). Write φ = q2 + q3 and
A = a2 cos q2 + a3 cos φ. With cos q4 = (1 − v4²)/(1 + v4²), sin q4 = 2 v4/(1 + v4²), S = 0 is
the quadratic in v4

    (A − d5 sin φ) v4² + 2 d5 cos φ · v4 + (A + d5 sin φ) = 0,

whose discriminant is 4 (d5² − A²): for given (v2, v3) there are two solutions v4 when |A| < d5
and none otherwise (P56 cannot reach the cylinder x² + y² = d4²). Eq. 4's bracket is
−(1 + v2²)(1 + v3²)(1 + v4²) · S, so these are exactly the zeros of the paper's polynomial (up
to its mirrored sign convention, ``CONTROL_SPEC.md`` §2).

For drawing, the same surface is better solved for v2: S = P cos q2 + Q sin q2 with
P = a2 + a3 cos q3 + d5 sin(q3+q4), Q = −a3 sin q3 + d5 cos(q3+q4), so S = 0 at
q2 = atan2(P, −Q) and q2 + π for every (v3, v4): two sheets v2(v3, v4) without folds.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from teachapp.errors import InvalidInputError
from teachapp.kinematics.arm_models import ArmModel

Array = NDArray[np.float64]


def shoulder_surface_v4(arm: ArmModel, v2: Array, v3: Array) -> tuple[Array, Array]:
    """The two solutions v4 of S(v2, v3, v4) = 0 (NaN where there is none), same shape as v2.

    A root at infinity (leading coefficient 0, i.e. q4 = π) is returned as NaN.
    """
    v2 = np.asarray(v2, dtype=float)
    v3 = np.asarray(v3, dtype=float)
    q2 = 2.0 * np.arctan(v2)
    phi = q2 + 2.0 * np.arctan(v3)
    d5 = arm.d5
    big_a = arm.a2 * np.cos(q2) + arm.a3 * np.cos(phi)
    quad = big_a - d5 * np.sin(phi)  # coefficient of v4²
    half_lin = d5 * np.cos(phi)  # half the coefficient of v4
    const = big_a + d5 * np.sin(phi)
    disc = d5 * d5 - big_a * big_a  # a quarter of the discriminant
    with np.errstate(invalid="ignore", divide="ignore"):
        root = np.sqrt(np.where(disc >= 0.0, disc, np.nan))
        # Stable form of the two roots: k = −(b/2 + sign(b)·√(disc/4)); v4 = k/a and c/k.
        k = -(half_lin + np.where(half_lin >= 0.0, root, -root))
        v4_a = k / quad
        v4_b = const / k
    v4_a = np.where(np.isfinite(v4_a), v4_a, np.nan)
    v4_b = np.where(np.isfinite(v4_b), v4_b, np.nan)
    return v4_a, v4_b


def shoulder_surface_v2(arm: ArmModel, v3: Array, v4: Array) -> tuple[Array, Array]:
    """The two solutions v2 of S(v2, v3, v4) = 0 (module docstring), same shape as v3.

    Where P = Q = 0 every q2 solves S = 0; there the result is NaN.
    """
    q3 = 2.0 * np.arctan(np.asarray(v3, dtype=float))
    q4 = 2.0 * np.arctan(np.asarray(v4, dtype=float))
    p = arm.a2 + arm.a3 * np.cos(q3) + arm.d5 * np.sin(q3 + q4)
    q = -arm.a3 * np.sin(q3) + arm.d5 * np.cos(q3 + q4)
    degenerate = np.hypot(p, q) < 1e-12
    q2 = np.arctan2(p, -q)
    with np.errstate(invalid="ignore", divide="ignore"):
        v2_a = np.tan(q2 / 2.0)
        v2_b = -1.0 / v2_a  # tan((q2 + π)/2)
    v2_a = np.where(degenerate | ~np.isfinite(v2_a), np.nan, v2_a)
    v2_b = np.where(degenerate | ~np.isfinite(v2_b), np.nan, v2_b)
    return v2_a, v2_b


def half_tangent_bracket(arm: ArmModel, v2: Array, v3: Array, v4: Array) -> Array:
    """The shoulder bracket of the paper's Eq. 4, as printed, with our (UR-signed) a2, a3, d5::

        (v4²+1)(v3²+1)(v2−1)(v2+1) a2 − (v4²+1)(v2v3+v2+v3−1)(v2v3−v2−v3−1) a3
            − 2 (v2v3+v2v4+v3v4−1)(v2v3v4−v2−v3−v4) d5

    Equal to −(1+v2²)(1+v3²)(1+v4²) · S (tests); the figure's independent check.
    """
    a2, a3, d5 = arm.a2, arm.a3, arm.d5
    return (
        (v4**2 + 1) * (v3**2 + 1) * (v2 - 1) * (v2 + 1) * a2
        - (v4**2 + 1) * (v2 * v3 + v2 + v3 - 1) * (v2 * v3 - v2 - v3 - 1) * a3
        - 2 * (v2 * v3 + v2 * v4 + v3 * v4 - 1) * (v2 * v3 * v4 - v2 - v3 - v4) * d5
    )


def check_figure_args(out: Path, v_max: float, samples: int) -> Path:
    """Validate the arguments of :func:`draw_singularity_surface` (InvalidInputError)."""
    if not (np.isfinite(v_max) and v_max > 0):
        raise InvalidInputError(f"--v-max must be a positive number, not {v_max}")
    if samples < 10 or samples > 2000:
        raise InvalidInputError(f"--samples must be in 10..2000, not {samples}")
    out = Path(out)
    if out.suffix.lower() != ".png":
        raise InvalidInputError(f"the figure is a PNG: give a file name ending in .png, not {out}")
    if not out.parent.is_dir():
        raise InvalidInputError(f"directory {out.parent} does not exist")
    return out


def draw_singularity_surface(
    arm: ArmModel, out: Path, *, v_max: float = 3.0, samples: int = 241, dpi: int = 110
) -> Path:
    """Draw Figure 1 (the surface S = 0 in (v2, v3, v4)) to a PNG file and return its path.

    Drawn as the two sheets v2(v3, v4) of :func:`shoulder_surface_v2`. ``v_max`` bounds all
    three axes (|v| ≤ v_max, i.e. |q| ≤ 2·atan(v_max)); ``samples`` is the grid size along v3
    and v4.
    """
    out = check_figure_args(out, v_max, samples)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = np.linspace(-v_max, v_max, samples)
    v3, v4 = np.meshgrid(grid, grid)
    fig = plt.figure(figsize=(6.4, 5.4), dpi=dpi)
    ax = fig.add_subplot(projection="3d")
    for v2, color in zip(shoulder_surface_v2(arm, v3, v4), ("tab:blue", "tab:orange"), strict=True):
        v2 = np.where(np.abs(v2) <= v_max, v2, np.nan)
        ax.plot_surface(
            np.ma.masked_invalid(v2), v3, v4, color=color, alpha=0.8, linewidth=0, shade=True
        )
    ax.set_xlim(-v_max, v_max)
    ax.set_ylim(-v_max, v_max)
    ax.set_zlim(-v_max, v_max)
    ax.set_xlabel("v2 = tan(q2/2)")
    ax.set_ylabel("v3 = tan(q3/2)")
    ax.set_zlabel("v4 = tan(q4/2)")
    ax.set_title(f"Shoulder singularity S = 0, {arm.name}")
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    # A 128-colour palette keeps the shaded figure small (~40 kB instead of ~160 kB).
    from PIL import Image  # matplotlib's own dependency

    buffer.seek(0)
    with Image.open(buffer) as image:
        try:
            image.convert("RGB").quantize(colors=128).save(out, format="PNG", optimize=True)
        except OSError as exc:  # a write error names no file (a full disk: ENOSPC)
            raise InvalidInputError(f"cannot write {out}: {exc.strerror or exc}") from None
    return out
