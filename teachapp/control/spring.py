"""Virtual springs at the zone borders (paper Eq. 10, §3.5).

    F_s = −k_pull (r − r_o) e_r   if r > r_o   (Pull-Mode)
    F_s = −k_push (r − r_i) e_r   if r < r_i   (Push-Mode)
    F_s = 0                       otherwise    (UR-Mode)

w̃_s = (F_s,x, F_s,y, 0, 0, 0, 0) in Σ_B: horizontal only, and it always points back into the
ring between the circles. As printed in the paper; no departure.
"""

from __future__ import annotations

from teachapp.control.zones import MODE_PULL, MODE_PUSH


def spring_force(
    mode: str,
    r_m: float,
    cos_beta: float,
    sin_beta: float,
    r_inner_m: float,
    r_outer_m: float,
    k_pull_n_m: float,
    k_push_n_m: float,
) -> tuple[float, float]:
    """(F_s,x, F_s,y) [N] in Σ_B."""
    if mode == MODE_PULL:
        mag = -k_pull_n_m * (r_m - r_outer_m)
    elif mode == MODE_PUSH:
        mag = -k_push_n_m * (r_m - r_inner_m)
    else:
        return 0.0, 0.0
    return mag * cos_beta, mag * sin_beta
