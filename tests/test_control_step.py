"""Properties of the pure controller step (CONTROL_SPEC.md §3) over random poses and wrenches."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from teachapp.control.params import ControllerGains, ControllerParams
from teachapp.control.step import Controller, controller_step, wrench_sensor_to_base
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription

DESC = RobotDescription.named("chimera-ur10")
KIN = ArmKinematics(DESC)
B_INV = np.diag([1 / 40.0] * 3 + [1 / 2.0] * 3)  # Table 1 B_ur⁻¹

angles = st.floats(-math.pi, math.pi, allow_nan=False)
poses = st.lists(angles, min_size=6, max_size=6).map(np.array)
forces = st.floats(-50.0, 50.0, allow_nan=False)
wrenches = st.lists(forces, min_size=6, max_size=6).map(np.array)


def gains(**kw: object) -> ControllerGains:
    return ControllerGains.from_params(ControllerParams.model_validate(kw), DESC)


def sensor_reading(kin_q: np.ndarray, wrench_ee_base: np.ndarray) -> np.ndarray:
    """What an FT sensor reads for ``wrench_ee_base`` (Σ_B, torque about the EE), via pinocchio.

    Independent of the code under test: move the wrench to the base origin (τ_O = τ_E + p_E × f)
    and express it in the sensor frame with pinocchio's SE3 action on forces.
    """
    kin = KIN.update(kin_q)
    f, tau_e = wrench_ee_base[:3], wrench_ee_base[3:]
    force_base_origin = pin.Force(f, tau_e + np.cross(kin.p_ee_base_m, f))
    T_base_sensor = pin.SE3(kin.R_base_sensor.copy(), kin.p_sensor_base_m.copy())
    return np.array(T_base_sensor.actInv(force_base_origin).vector)


def well_conditioned(kin_q: np.ndarray) -> bool:
    kin = KIN.update(kin_q)
    return bool(np.linalg.cond(kin.jac_ee_base) < 1e4)


def _ring_poses(n: int, seed: int = 7) -> list[np.ndarray]:
    """Random poses in UR-Mode with neither guard active (drawn once; hypothesis picks)."""
    rng = np.random.default_rng(seed)
    params = ControllerParams()
    found: list[np.ndarray] = []
    while len(found) < n:
        q = rng.uniform(-math.pi, math.pi, 6)
        q[2] = rng.choice([-1.0, 1.0]) * rng.uniform(1.25, 2.9)
        q[4] = rng.choice([-1.0, 1.0]) * rng.uniform(0.65, 2.4)
        if in_ring_pose(q, params) and guards_inactive(q, params) and well_conditioned(q):
            found.append(q)
    return found


def in_ring_pose(q: np.ndarray, params: ControllerParams) -> bool:
    u = KIN.update(q).p_ee_arm_m
    r = math.hypot(u[0], u[1])
    return params.r_inner_m <= r <= params.r_outer_m


def guards_inactive(q: np.ndarray, params: ControllerParams) -> bool:
    q5 = math.remainder(q[4], 2 * math.pi)
    band = (params.t_wrist_lo_rad, params.t_wrist_hi_rad)
    lo, hi = band if q5 < 0 else (-band[1], -band[0])
    return abs(q[2]) >= params.t_elbow_rad and lo <= q5 <= hi


RING_POSES = _ring_poses(300)
ring_poses = st.sampled_from(RING_POSES)


@settings(max_examples=60)
@given(ring_poses)
def test_zero_wrench_without_active_guard_gives_zero_motion(q: np.ndarray) -> None:
    """In UR-Mode with no guard active, a zero wrench commands exactly zero arm and base motion."""
    cmd, diag = controller_step(KIN.update(q), np.zeros(6), gains())
    assert diag.mode == "ur"
    assert not (diag.elbow_guard_active or diag.wrist_guard_active)
    assert np.all(cmd.qd_rad_s == 0.0)
    assert cmd.base_v_m_s == 0.0 and cmd.base_omega_rad_s == 0.0


@settings(max_examples=60)
@given(ring_poses, wrenches)
def test_ur_mode_never_moves_the_base(q: np.ndarray, wrench: np.ndarray) -> None:
    """Whatever the operator does in UR-Mode (r_i ≤ r ≤ r_o), the base command is zero."""
    cmd, diag = controller_step(KIN.update(q), wrench, gains())
    assert diag.mode == "ur"
    assert cmd.base_v_m_s == 0.0 and cmd.base_omega_rad_s == 0.0


@settings(max_examples=80)
@given(poses, forces, st.lists(forces, min_size=3, max_size=3).map(np.array))
def test_a_vertical_force_never_drives_the_base(q: np.ndarray, f_z: float, tau: np.ndarray) -> None:
    """A vertical force (with any torque) gives F_mir = τ_mir = 0 in every mode (§3.3)."""
    wrench_base = np.concatenate(([0.0, 0.0, f_z], tau))
    cmd, diag = controller_step(KIN.update(q), sensor_reading(q, wrench_base), gains())
    # Only the round-off of the sensor transform (~1e-16 N) reaches the projection.
    assert abs(diag.f_radial_n) < 1e-9
    assert abs(cmd.base_v_m_s) < 1e-12 and abs(cmd.base_omega_rad_s) < 1e-12


@settings(max_examples=60)
@given(poses)
def test_spring_points_back_into_the_ring_and_moves_the_ee_back(q: np.ndarray) -> None:
    """Outside the ring the spring is radial, points back in, and the arm follows it (Eq. 10)."""
    assume(well_conditioned(q))
    kin = KIN.update(q)
    cmd, diag = controller_step(kin, np.zeros(6), gains(elbow_guard=False, wrist_guard=False))
    f_s = diag.wrench_spring_base
    u = kin.p_ee_arm_m[:2]
    r = float(np.hypot(*u))
    e_r = u / r
    assert np.all(f_s[2:] == 0.0)
    assert abs(f_s[0] * e_r[1] - f_s[1] * e_r[0]) < 1e-9  # collinear with e_r
    radial = float(f_s[:2] @ e_r)
    if diag.mode == "pull":
        assert radial == pytest.approx(-140.0 * (r - 0.8))
        assert radial < 0.0
    elif diag.mode == "push":
        assert radial == pytest.approx(-300.0 * (r - 0.48))
        assert radial > 0.0
    else:
        assert radial == 0.0
    # The EE velocity the joint rates produce is B_v⁻¹ F_s: r moves back toward the ring.
    v_ee = kin.jac_ee_base @ cmd.qd_rad_s
    np.testing.assert_allclose(v_ee, B_INV @ diag.wrench_spring_base, atol=1e-9)


def _in_wrist_zone(q5_rad: float) -> float:
    """q5 ∈ (−π, π) moved into the wrist guard's zone, |q5| < 0.6 or > 2.45 rad (outside its
    band), but at least 0.05 rad from the singularity, where J is too ill-conditioned to
    solve: drawn there instead of filtered (random poses filtered by the guard and the
    condition number failed Hypothesis's filter_too_much health check in a local run)."""
    t = abs(q5_rad) / math.pi  # [0, 1)
    if t < 0.5:
        size = 0.05 + (0.6 - 0.05) * (t / 0.5)
    else:
        size = 2.45 + (math.pi - 0.05 - 2.45) * ((t - 0.5) / 0.5)
    return math.copysign(size, q5_rad if q5_rad != 0 else 1.0)


@settings(max_examples=80)
@given(poses)
def test_wrist_guard_alone_moves_joint_5_alone_toward_its_band(q: np.ndarray) -> None:
    """J⁻¹ B_ur⁻¹ w̃_q5 = q̇5* e5 with q̇5* pushing q5 back into its band (§3.7)."""
    q = q.copy()
    q[2] = math.copysign(max(abs(q[2]), 1.3), q[2] if q[2] != 0 else 1.0)  # elbow guard off
    q[4] = _in_wrist_zone(q[4])
    assume(well_conditioned(q))
    kin = KIN.update(q)
    g = gains(elbow_guard=False)
    _, diag = controller_step(kin, np.zeros(6), g)
    assume(diag.wrist_guard_active)
    qd = np.linalg.solve(kin.jac_ee_base, B_INV @ diag.wrench_wrist_base)
    others = np.delete(qd, 4)
    assert np.max(np.abs(others)) <= 1e-9 * max(1.0, abs(qd[4]))
    q5 = math.remainder(q[4], 2 * math.pi)
    band = (-2.45, -0.6) if q5 < 0 else (0.6, 2.45)
    toward_band = band[0] - q5 if q5 < band[0] else band[1] - q5
    assert math.copysign(1.0, qd[4]) == math.copysign(1.0, toward_band)
    assert qd[4] == pytest.approx(diag.qd5_wrist_rad_s)


@settings(max_examples=80)
@given(poses)
def test_elbow_guard_pushes_the_elbow_away_from_its_singularity(q: np.ndarray) -> None:
    """The elbow guard alone increases |q3| (away from the stretched elbow, §3.6).

    Precondition: away from the wrist (|sin q5| > 0.2) and shoulder (|S| > 0.1 m) singularities,
    the region the wrist guard and the inner circle keep the arm in. Near those, the paper's
    Cartesian pull-back force (Eq. 11) can drive q3 either way; a search of 20 000 random poses
    found such poses only there.
    """
    q = q.copy()
    q[2] = q[2] * 1.19 / math.pi  # |q3| < t3: the guard is active
    kin = KIN.update(q)
    assume(kin.wrist > 0.2 and abs(kin.shoulder_m) > 0.1 and well_conditioned(q))
    assume(abs(q[2]) > 1e-6)
    params = dict(wrist_guard=False, r_inner_m=1e-3, r_outer_m=10.0)  # no spring, no wrist guard
    cmd, diag = controller_step(kin, np.zeros(6), gains(**params))
    assert diag.elbow_guard_active
    f = diag.wrench_elbow_base[:3]
    u = kin.p_ee_arm_m
    assert float(f @ u) < 0.0  # the force points from the EE back to the arm base
    np.testing.assert_allclose(np.cross(f, u), 0.0, atol=1e-9)
    assert np.linalg.norm(f) == pytest.approx(30.0 * (1.2 - abs(q[2])))
    assert math.copysign(1.0, q[2]) * cmd.qd_rad_s[2] > 0.0


@settings(max_examples=40)
@given(wrenches)
def test_sensor_wrench_becomes_the_ee_wrench_in_the_base_frame(wrench_ee: np.ndarray) -> None:
    """With a rotated, offset sensor and a TCP offset, w_ext equals the wrench applied at the EE."""
    desc = RobotDescription.named(
        "ur10",
        tcp_offset_flange_m=(0.01, -0.02, 0.15),
        sensor_offset_flange_m=(0.0, 0.0, 0.04),
        sensor_rpy_flange_rad=(0.1, -0.2, 0.7),
    )
    kin_tool = ArmKinematics(desc)
    q = np.array([0.3, -1.2, 1.4, -0.9, 1.1, 0.4])
    kin = kin_tool.update(q)
    f, tau_e = wrench_ee[:3], wrench_ee[3:]
    force_origin = pin.Force(f, tau_e + np.cross(kin.p_ee_base_m, f))
    T_bs = pin.SE3(kin.R_base_sensor.copy(), kin.p_sensor_base_m.copy())
    reading = np.array(T_bs.actInv(force_origin).vector)
    np.testing.assert_allclose(wrench_sensor_to_base(kin, reading), wrench_ee, atol=1e-9)


def test_straight_pull_projects_without_torque_and_an_angled_pull_turns_the_base() -> None:
    """β = π, pull along −x: F_mir = −f, τ_mir = 0; off axis τ_mir = (AP × f_r e_r)_z (§3.3)."""
    controller = Controller(DESC, ControllerParams())
    q = np.array([-0.3235, -1.0, 1.3, -1.57, -1.57, 0.0])
    kin = KIN.update(q)
    q[0] += math.pi - math.atan2(kin.p_ee_arm_m[1], kin.p_ee_arm_m[0])  # EE behind: β = π
    kin = KIN.update(q)
    assert math.hypot(*kin.p_ee_arm_m[:2]) > 0.8  # Pull-Mode
    cmd, diag = controller.step(q, sensor_reading(q, np.array([-30.0, 0, 0, 0, 0, 0])))
    assert diag.mode == "pull"
    assert diag.f_mir_n == pytest.approx(-30.0)
    assert abs(diag.tau_mir_nm) < 1e-9
    assert cmd.base_v_m_s == pytest.approx(-30.0 / 50.0)
    # Turn the arm 20° off axis and pull along e_r: the hitch torque is AP × (f_r e_r).
    q[0] += math.radians(20.0)
    kin = KIN.update(q)
    u = kin.p_ee_arm_m.copy()
    e_r = np.array([u[0], u[1], 0.0]) / math.hypot(u[0], u[1])
    cmd, diag = controller.step(q, sensor_reading(q, np.concatenate((25.0 * e_r, np.zeros(3)))))
    hitch = np.cross(np.array(DESC.mount.anchor_base_m), 25.0 * e_r)
    assert diag.tau_mir_nm == pytest.approx(hitch[2])
    assert diag.f_mir_n == pytest.approx(25.0 * e_r[0])
    assert cmd.base_omega_rad_s == pytest.approx(hitch[2] / 7.0)
    # Pushing inward in Pull-Mode does not move the base (no pushing of the base in Pull-Mode).
    cmd, diag = controller.step(q, sensor_reading(q, np.concatenate((-25.0 * e_r, np.zeros(3)))))
    assert cmd.base_v_m_s == 0.0 and cmd.base_omega_rad_s == 0.0


def test_rotation_compensation_cancels_the_ee_velocity_of_the_base_rotation() -> None:
    """Σ_B EE twist = B⁻¹(w_ext + w̃_fb) − θ̇ ẑ × p_E (Eq. 8); off, the θ̇ term is absent."""
    q = np.array([0.4, -1.0, 1.3, -1.57, -1.57, 0.0])
    kin = KIN.update(q)
    u = kin.p_ee_arm_m
    e_r = np.array([u[0], u[1], 0.0]) / math.hypot(u[0], u[1])
    reading = sensor_reading(q, np.concatenate((20.0 * e_r, np.zeros(3))))
    on_cmd, on = controller_step(KIN.update(q), reading, gains())
    off_cmd, _ = controller_step(KIN.update(q), reading, gains(rotation_compensation=False))
    assert on.mode == "pull" and abs(on_cmd.base_omega_rad_s) > 1e-3
    kin = KIN.update(q)
    w = on.wrench_ext_base + on.wrench_feedback_base
    v_c = np.cross([0.0, 0.0, on_cmd.base_omega_rad_s], kin.p_ee_base_m)
    np.testing.assert_allclose(
        kin.jac_ee_base @ on_cmd.qd_rad_s, B_INV @ w - np.r_[v_c, 0, 0, 0], atol=1e-12
    )
    np.testing.assert_allclose(kin.jac_ee_base @ off_cmd.qd_rad_s, B_INV @ w, atol=1e-12)


def test_damped_least_squares_is_an_explicit_option_close_to_the_inverse() -> None:
    """'dls' differs from J⁻¹ by O(λ²) away from singularities and stays finite at one."""
    q = np.array([0.4, -1.0, 1.3, -1.57, -1.57, 0.0])
    reading = sensor_reading(q, np.array([5.0, -3.0, 2.0, 0.1, 0.0, -0.2]))
    inv_cmd, inv = controller_step(KIN.update(q), reading, gains())
    dls_cmd, _ = controller_step(KIN.update(q), reading, gains(joint_rate_solver="dls"))
    assert not inv.jacobian_singular
    np.testing.assert_allclose(dls_cmd.qd_rad_s, inv_cmd.qd_rad_s, rtol=1e-2, atol=1e-4)
    q_sing = np.array([0.4, -1.0, 0.0, -1.57, -1.57, 0.0])  # stretched elbow: J singular
    dls_cmd, _ = controller_step(KIN.update(q_sing), reading, gains(joint_rate_solver="dls"))
    assert np.all(np.isfinite(dls_cmd.qd_rad_s))


@settings(max_examples=40)
@given(poses)
def test_singularity_measures_match_the_closed_form_and_numeric_det(q: np.ndarray) -> None:
    """diag.det_j equals det J of the EE Jacobian; elbow/wrist are |sin q3|, |sin q5|."""
    kin = KIN.update(q)
    jac = kin.jac_ee_base.copy()
    _, diag = controller_step(kin, np.zeros(6), gains())
    assert diag.det_j == pytest.approx(float(np.linalg.det(jac)), abs=1e-9)
    assert diag.elbow == pytest.approx(abs(math.sin(q[2])))
    assert diag.wrist == pytest.approx(abs(math.sin(q[4])))
