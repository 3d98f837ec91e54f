"""q̇ = J⁻¹ ẋ (``joint_rates``, plain inverse): solves, and says so when J is singular."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from teachapp.control.admittance import joint_rates
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription

_KIN = ArmKinematics(RobotDescription.named("chimera-ur10"))


@settings(max_examples=100)
@given(
    q=st.lists(st.floats(-3.1, 3.1), min_size=6, max_size=6),
    twist=st.lists(st.floats(-2.0, 2.0), min_size=6, max_size=6),
)
def test_joint_rates_reproduce_the_twist_away_from_singularities(
    q: list[float], twist: list[float]
) -> None:
    """Away from a singularity (σ_min(J) > 1e-3), J q̇ gives back the commanded twist."""
    jac = _KIN.update(np.array(q)).jac_ee_base
    if np.linalg.svd(jac, compute_uv=False)[-1] < 1e-3:
        return  # near a singularity: covered below
    xd = np.array(twist)
    qd, singular = joint_rates(jac, xd, use_dls=False, dls_damping_sq=0.0)
    assert not singular
    assert np.allclose(jac @ qd, xd, rtol=0.0, atol=1e-9 * (1.0 + np.abs(qd).max()))


def test_a_jacobian_with_a_dead_joint_is_singular_and_commands_rest() -> None:
    """A joint that moves nothing (zero column) makes J singular: q̇ = 0, flagged."""
    jac = _KIN.update(np.array([0.3, -1.9, 1.9, -1.57, -1.57, 0.0])).jac_ee_base.copy()
    jac[:, 3] = 0.0
    qd, singular = joint_rates(jac, np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.2]), False, 0.0)
    assert singular
    assert np.array_equal(qd, np.zeros(6))


def test_at_the_wrist_singularity_the_answer_is_lapacks() -> None:
    """At q5 = 0 exactly (J rank-deficient) the result, singular or not, is np.linalg.solve's:
    the fast path never answers where σ_min(J) is below its threshold."""
    for q5 in (0.0, np.pi, 1e-12):
        jac = _KIN.update(np.array([0.3, -1.9, 1.9, -1.57, q5, 0.0])).jac_ee_base
        xd = np.array([0.05, -0.02, 0.01, 0.0, 0.1, 0.0])
        qd, singular = joint_rates(jac, xd, False, 0.0)
        try:
            expected, expected_singular = np.linalg.solve(jac, xd), False
        except np.linalg.LinAlgError:
            expected, expected_singular = np.zeros(6), True
        assert singular == expected_singular
        assert np.array_equal(qd, expected)


def test_a_non_finite_twist_passes_through_unflagged() -> None:
    """A NaN twist is not a singular J: the NaN reaches the command (and the robot's checks)."""
    jac = _KIN.update(np.array([0.3, -1.9, 1.9, -1.57, -1.57, 0.0])).jac_ee_base
    qd, singular = joint_rates(jac, np.full(6, np.nan), False, 0.0)
    assert not singular
    assert np.isnan(qd).all()
