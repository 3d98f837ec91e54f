"""Projection of the operator's force to the base: the trailer hitch (Eq. 7, corrected; §3.3).

Only the radial part of the horizontal force acts on the base, at the hitch O_M (the arm base,
anchor point AP in Σ_B)::

    f_r   = f_ext,xy · e_r              (= |f_xy| cos(α − β), α the angle of f_xy)
    F_mir = f_r cos β
    τ_mir = (AP × f_r e_r)_z = AP_x f_r sin β − AP_y f_r cos β

applied in Pull-Mode only when f_r > 0 (pulling outward) and in Push-Mode only when f_r < 0
(pushing inward); otherwise F_mir = τ_mir = 0.

Departures from the printed paper (``CONTROL_SPEC.md`` §3.3):

- Eq. 7 as printed swaps sin β and cos β (F_mir ∝ sin β, τ_mir ∝ cos β). That contradicts the
  paper's own Section 4.1 (pulling straight along x gives a small torque); the form above is
  the torque of the radial force at the hitch, which gives that behaviour.
- The paper uses |f_ext| (3D norm); we use the horizontal force, so a vertical pull never
  drives the base.
- The paper takes AP_y = 0; the AP_y term makes the hitch torque exact for any mount and
  vanishes on CHIMERA.
"""

from __future__ import annotations

from teachapp.control.zones import MODE_PULL, MODE_PUSH


def project_to_base(
    f_x_n: float,
    f_y_n: float,
    cos_beta: float,
    sin_beta: float,
    mode: str,
    anchor_x_m: float,
    anchor_y_m: float,
) -> tuple[float, float, float]:
    """(f_r [N], F_mir [N], τ_mir [N·m]) for the horizontal operator force (f_x, f_y) in Σ_B."""
    f_r_n = f_x_n * cos_beta + f_y_n * sin_beta
    if (mode == MODE_PULL and f_r_n > 0.0) or (mode == MODE_PUSH and f_r_n < 0.0):
        f_mir_n = f_r_n * cos_beta
        tau_mir_nm = anchor_x_m * f_r_n * sin_beta - anchor_y_m * f_r_n * cos_beta
        return f_r_n, f_mir_n, tau_mir_nm
    return f_r_n, 0.0, 0.0
