"""Zones and modes: where the EE is relative to the two circles (paper Section 3.1, §3.1).

Usage::

    mode, r_m, beta_rad = zone_of(u_x_m, u_y_m, r_inner_m=0.48, r_outer_m=0.8)

u = (p_E − O_M)_xy, the horizontal vector from the arm base O_M to the EE point, in Σ_B;
r = |u|, β = atan2(u_y, u_x), e_r = (cos β, sin β).

| mode        | where            | base moves |
|-------------|------------------|------------|
| UR-Mode     | r_i ≤ r ≤ r_o    | no         |
| Pull-Mode   | r > r_o          | yes        |
| Push-Mode   | r < r_i          | yes        |

The circles are cylinders in 3D: the EE height does not enter (the paper). There is no
hysteresis, as in the paper: the virtual springs make the borders felt.
"""

from __future__ import annotations

import math
from typing import Final, Literal

Mode = Literal["ur", "pull", "push"]
MODE_UR: Final = "ur"
MODE_PULL: Final = "pull"
MODE_PUSH: Final = "push"
MODES: tuple[Mode, ...] = ("ur", "pull", "push")


def zone_of(
    u_x_m: float, u_y_m: float, r_inner_m: float, r_outer_m: float
) -> tuple[Mode, float, float]:
    """(mode, r [m], β [rad]) of the EE at horizontal offset u from the arm base, in Σ_B.

    At r = 0 the angle is undefined; β = 0 is returned (Push-Mode; the spring then points
    along +x_B, any direction is as good).
    """
    r_m = math.hypot(u_x_m, u_y_m)
    beta_rad = math.atan2(u_y_m, u_x_m)
    if r_m > r_outer_m:
        return MODE_PULL, r_m, beta_rad
    if r_m < r_inner_m:
        return MODE_PUSH, r_m, beta_rad
    return MODE_UR, r_m, beta_rad
