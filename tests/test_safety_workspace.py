"""The workspace measure behind the shoulder-guard figure (teachapp.safety.workspace).

Oracles: the reference DH forward kinematics (teachapp.kinematics.dh, an independent plain
implementation) for the batched FK, and set inclusion for the volumes.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from teachapp.kinematics.dh import dh_frames
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.kinematics.singularity import shoulder_metric_m
from teachapp.safety.workspace import flange_points_arm, shoulder_workspace

DESC = RobotDescription.named()


@settings(max_examples=30)
@given(q=st.lists(st.floats(-3.2, 3.2), min_size=6, max_size=6))
def test_batched_fk_matches_the_reference_dh(q: list[float]) -> None:
    """Flange and P56 of the batched FK equal DH frames 6 and 5 of the reference kinematics, and
    P56's horizontal distance ρ satisfies ρ² = d4² + S² (the metric S of CONTROL_SPEC §2.2)."""
    flange, p56 = flange_points_arm(DESC, np.array([q, q]))
    frames = dh_frames(DESC.arm, np.array(q))
    assert np.allclose(flange[0], frames[6][:3, 3], atol=1e-12)
    assert np.allclose(p56[1], frames[5][:3, 3], atol=1e-12)
    rho2 = p56[0, 0] ** 2 + p56[0, 1] ** 2
    s = shoulder_metric_m(DESC.arm, np.array(q))
    assert abs(rho2 - (DESC.arm.d4**2 + s**2)) < 1e-12


@settings(max_examples=30)
@given(q=st.lists(st.floats(-3.2, 3.2), min_size=6, max_size=6))
def test_p56_x_at_zero_q1_is_the_shoulder_metric(q: list[float]) -> None:
    """At q1 = 0, P56's x in Σ_M is S (the workspace measure reads S from it)."""
    q_arm = np.array([0.0, *q[1:]])
    _, p56 = flange_points_arm(DESC, q_arm[None, :])
    assert abs(p56[0, 0] - shoulder_metric_m(DESC.arm, q_arm)) < 1e-12


def test_volumes_nest() -> None:
    """Every policy's free volume is within the reachable one; a larger inner circle or a larger
    S threshold never frees more; with no threshold and no inner circle all is free."""
    kw = {"samples": 40_000, "cell_m": 0.05}
    small = shoulder_workspace(DESC, s_min_m=0.05, r_inner_small_m=(0.0, 0.25, 0.5), **kw)
    large = shoulder_workspace(DESC, s_min_m=0.2, r_inner_small_m=(0.0,), **kw)
    none = shoulder_workspace(DESC, s_min_m=0.0, r_inner_m=0.0, r_inner_small_m=(0.0,), **kw)
    g = small.shoulder_guard_m3
    assert small.inner_circle_m3 <= small.reachable_m3
    assert g[0.5] <= g[0.25] <= g[0.0] <= small.reachable_m3
    assert large.shoulder_guard_m3[0.0] <= g[0.0]
    assert none.inner_circle_m3 == none.reachable_m3 == none.shoulder_guard_m3[0.0]
