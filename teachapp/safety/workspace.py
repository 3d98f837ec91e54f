"""How much arm workspace the shoulder protection denies: the paper's inner circle vs the S guard.

The paper avoids the shoulder singularity only through the inner circle: the EE is kept at a
horizontal distance r ≥ r_i = 0.48 m from axis 1, which denies the whole cylinder r < r_i (its
own conclusion: "we deny a relatively large area of the manipulator's workspace"). The shoulder
guard of :mod:`teachapp.control.barrier` acts on the metric S instead, so the inner circle can
shrink. This module measures the EE workspace both leave free.

Method (Monte Carlo over joint space, volumes of revolution about axis 1):

1. sample q2..q5 uniformly in [−π, π) (q1 = 0: the workspace is symmetric about axis 1; q6 does
   not move the flange point), flange point p_E in Σ_M by the DH table;
2. keep configurations away from the elbow and wrist walls of the barrier guards
   (|q3| ≥ 0.1 t3, q5 ≥ 0.1 × its band margin from 0 and ±π) and above the floor
   (z_M ≥ −AP_z); both policies share this. By default keep one posture branch only, the signs
   (sin q3, sin q5, S) of the start pose (+, −, −): hand guiding cannot change the posture
   without crossing a singularity (paper, Section 5), so the other branches are not "free"
   workspace for the operator (``branch=None`` counts every posture);
3. a policy allows a configuration: *inner circle*: r ≥ r_i; *shoulder guard*: |S| ≥ s_min and
   r ≥ r_i' (a smaller inner circle kept for Push-Mode);
4. bin p_E into (r, z) cells; a cell counts when an allowed sample lands in it; its volume is
   2π r Δr Δz. Result: the EE volume each policy leaves [m³].

Run it with ``teachapp bench safety`` (it prints the table that ``docs/safety.md`` quotes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from teachapp.control.params import R_INNER_DEFAULT_M
from teachapp.kinematics.mobile_manipulator import RobotDescription

Array = NDArray[np.float64]


def flange_points_arm(desc: RobotDescription, q_rad: Array) -> tuple[Array, Array]:
    """(flange points (N, 3), P56 points (N, 3)) in Σ_M for joint vectors ``q_rad`` (N, 6) [m].

    Batched standard DH, T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(α_i) (``CONTROL_SPEC.md`` §2).
    """
    arm = desc.arm
    q = np.asarray(q_rad, dtype=float)
    n = q.shape[0]
    T = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    p56 = np.empty((n, 3))
    for i in range(6):
        cq, sq = np.cos(q[:, i]), np.sin(q[:, i])
        ca, sa = math.cos(arm.alpha_rad[i]), math.sin(arm.alpha_rad[i])
        A = np.zeros((n, 4, 4))
        A[:, 0, 0], A[:, 0, 1], A[:, 0, 2], A[:, 0, 3] = cq, -sq * ca, sq * sa, arm.a_m[i] * cq
        A[:, 1, 0], A[:, 1, 1], A[:, 1, 2], A[:, 1, 3] = sq, cq * ca, -cq * sa, arm.a_m[i] * sq
        A[:, 2, 1], A[:, 2, 2], A[:, 2, 3] = sa, ca, arm.d_m[i]
        A[:, 3, 3] = 1.0
        T = T @ A
        if i == 4:
            p56[:] = T[:, :3, 3]
    return T[:, :3, 3].copy(), p56


@dataclass(frozen=True)
class WorkspaceResult:
    """EE volumes left free by each policy [m³], and the settings that produced them."""

    reachable_m3: float
    """Every sampled configuration (elbow/wrist walls and floor applied)."""
    inner_circle_m3: float
    """The paper: r ≥ r_inner."""
    shoulder_guard_m3: dict[float, float]
    """S guard: |S| ≥ s_min and r ≥ r_i' for each r_i' (key) [m] → volume [m³]."""
    r_inner_m: float
    s_min_m: float
    samples: int
    cell_m: float
    branch: tuple[int, int, int] | None


def shoulder_workspace(
    desc: RobotDescription,
    *,
    r_inner_m: float = R_INNER_DEFAULT_M,
    s_min_m: float = 0.15,
    r_inner_small_m: tuple[float, ...] = (0.0, 0.25),
    elbow_wall_rad: float = 0.12,
    wrist_wall_rad: float = 0.06,
    samples: int = 400_000,
    cell_m: float = 0.025,
    branch: tuple[int, int, int] | None = (1, -1, -1),
    seed: int = 0,
) -> WorkspaceResult:
    """The Monte Carlo measure of the module docstring (deterministic for a given seed)."""
    rng = np.random.default_rng(seed)
    q = np.zeros((samples, 6))
    q[:, 1:5] = rng.uniform(-math.pi, math.pi, (samples, 4))
    p_e, p56 = flange_points_arm(desc, q)
    r = np.hypot(p_e[:, 0], p_e[:, 1])
    z = p_e[:, 2]
    q3 = q[:, 2]
    # S is P56's coordinate x' along axis 1's turned x (docs/kinematics.md); at q1 = 0, x' = x.
    s = p56[:, 0]
    wrist_dist = np.abs(np.remainder(q[:, 4] + math.pi / 2, math.pi) - math.pi / 2)
    base = (np.abs(np.sin(q3)) >= math.sin(elbow_wall_rad)) & (wrist_dist >= wrist_wall_rad)
    base &= z >= -desc.mount.anchor_base_m[2]
    if branch is not None:  # one posture: hand guiding cannot cross a singularity to change it
        base &= (np.sign(np.sin(q3)) == branch[0]) & (np.sign(np.sin(q[:, 4])) == branch[1])
        base &= np.sign(s) == branch[2]

    r_max = float(r.max()) + cell_m
    z_lo, z_hi = float(z.min()) - cell_m, float(z.max()) + cell_m
    r_edges = np.arange(0.0, r_max + cell_m, cell_m)
    z_edges = np.arange(z_lo, z_hi + cell_m, cell_m)
    r_mid = 0.5 * (r_edges[1:] + r_edges[:-1])
    cell_volume = 2.0 * math.pi * r_mid[:, None] * cell_m * cell_m  # (nr, 1) [m³]

    def volume(mask: NDArray[np.bool_]) -> float:
        hist, _, _ = np.histogram2d(r[mask], z[mask], bins=(r_edges, z_edges))
        return float(np.sum((hist > 0) * cell_volume))

    guard = {ri: volume(base & (np.abs(s) >= s_min_m) & (r >= ri)) for ri in r_inner_small_m}
    return WorkspaceResult(
        reachable_m3=volume(base),
        inner_circle_m3=volume(base & (r >= r_inner_m)),
        shoulder_guard_m3=guard,
        r_inner_m=r_inner_m,
        s_min_m=s_min_m,
        samples=samples,
        cell_m=cell_m,
        branch=branch,
    )
