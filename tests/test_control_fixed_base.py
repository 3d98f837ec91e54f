"""Fixed-base mode (an arm without a mobile base): zones and springs off, arm and guards kept."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from teachapp.control.params import ControllerGains, ControllerParams, load_params
from teachapp.control.step import controller_step
from teachapp.errors import InvalidInputError
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription
from teachapp.recording.reader import load_recording
from teachapp.recording.synthetic import synthetic_tick
from teachapp.recording.writer import DemoRecorder

DESC = RobotDescription.named("chimera-ur10")
KIN = ArmKinematics(DESC)

angles = st.floats(-math.pi, math.pi, allow_nan=False)
poses = st.lists(angles, min_size=6, max_size=6).map(np.array)
forces = st.floats(-60.0, 60.0, allow_nan=False)
wrenches = st.lists(forces, min_size=6, max_size=6).map(np.array)


def gains(**kw: object) -> ControllerGains:
    return ControllerGains.from_params(ControllerParams.model_validate(kw), DESC)


FIXED = gains(fixed_base=True)
FIXED_NO_GUARDS = gains(fixed_base=True, elbow_guard=False, wrist_guard=False)
# The mobile controller with a ring so wide that every reachable pose is in UR-Mode: the
# arm-only response of the unchanged step, taken as the oracle of fixed-base mode.
WIDE_RING = gains(r_inner_m=1e-9, r_outer_m=1e3)
MOBILE = gains()


def _zone(q: np.ndarray) -> str:
    u = KIN.update(q).p_ee_arm_m
    r = math.hypot(u[0], u[1])
    p = ControllerParams()
    return "pull" if r > p.r_outer_m else "push" if r < p.r_inner_m else "ur"


@settings(max_examples=150)
@given(poses, wrenches)
def test_fixed_base_never_commands_the_base(q: np.ndarray, wrench: np.ndarray) -> None:
    """In fixed-base mode the base command is exactly zero at every pose and for every wrench,
    inside the ring and outside it (where the mobile controller would drive the base)."""
    cmd, diag = controller_step(KIN.update(q), wrench, FIXED)
    assert cmd.base_v_m_s == 0.0 and cmd.base_omega_rad_s == 0.0
    assert diag.f_mir_n == 0.0 and diag.tau_mir_nm == 0.0
    assert np.all(diag.wrench_spring_base == 0.0)
    assert diag.mode == "ur"


@settings(max_examples=150)
@given(poses, wrenches)
def test_fixed_base_arm_response_is_the_ur_mode_response(q: np.ndarray, wrench: np.ndarray) -> None:
    """The arm's joint rates, EE twist and every guard wrench in fixed-base mode are those of the
    mobile controller in UR-Mode (a ring containing every pose), guards included."""
    kin = KIN.update(q)
    cmd_f, diag_f = controller_step(kin, wrench, FIXED)
    cmd_u, diag_u = controller_step(kin, wrench, WIDE_RING)
    assert diag_u.mode == "ur"
    np.testing.assert_array_equal(cmd_f.qd_rad_s, cmd_u.qd_rad_s)
    np.testing.assert_array_equal(diag_f.twist_ee_base, diag_u.twist_ee_base)
    np.testing.assert_array_equal(diag_f.wrench_elbow_base, diag_u.wrench_elbow_base)
    np.testing.assert_array_equal(diag_f.wrench_wrist_base, diag_u.wrench_wrist_base)
    assert diag_f.elbow_guard_active == diag_u.elbow_guard_active
    assert diag_f.wrist_guard_active == diag_u.wrist_guard_active


@settings(max_examples=80)
@given(poses, wrenches)
def test_fixed_base_without_guards_is_the_pure_admittance(
    q: np.ndarray, wrench: np.ndarray
) -> None:
    """With the guards off, fixed-base mode is Eq. 6 with no feedback: J q̇ = B_ur⁻¹ w_ext,
    also where the mobile controller is in Pull- or Push-Mode."""
    kin = KIN.update(q)
    assume(np.linalg.cond(kin.jac_ee_base) < 1e4)
    cmd, diag = controller_step(kin, wrench, FIXED_NO_GUARDS)
    b_inv = np.diag([1 / 40.0] * 3 + [1 / 2.0] * 3)  # Table 1 B_ur⁻¹
    want_twist = b_inv @ diag.wrench_ext_base
    np.testing.assert_allclose(kin.jac_ee_base @ cmd.qd_rad_s, want_twist, atol=1e-9)


def test_outside_the_ring_the_modes_differ_only_by_the_base() -> None:
    """At poses outside the ring the mobile controller drives the base or springs back, while
    fixed-base mode does neither (the switch is not a no-op)."""
    rng = np.random.default_rng(3)
    seen = {"pull": 0, "push": 0}
    while min(seen.values()) < 5:
        q = rng.uniform(-math.pi, math.pi, 6)
        zone = _zone(q)
        if zone == "ur":
            continue
        seen[zone] += 1
        kin = KIN.update(q)
        u = kin.p_ee_arm_m
        e_r = np.array([u[0], u[1]]) / math.hypot(u[0], u[1])
        sign = 1.0 if zone == "pull" else -1.0  # pull outward / push inward drives the base
        wrench = np.array([sign * 30.0 * e_r[0], sign * 30.0 * e_r[1], 0.0, 0.0, 0.0, 0.0])
        _, diag_m = controller_step(kin, wrench, MOBILE)
        cmd_f, diag_f = controller_step(kin, wrench, FIXED)
        assert diag_m.mode == zone and diag_f.mode == "ur"
        assert np.linalg.norm(diag_m.wrench_spring_base) > 0.0
        assert cmd_f.base_v_m_s == 0.0 and cmd_f.base_omega_rad_s == 0.0


def test_fixed_base_is_a_validated_parameter_read_from_a_file(tmp_path: Path) -> None:
    """`fixed_base` loads from a parameter file (default off) and a non-boolean is refused."""
    assert ControllerParams().fixed_base is False
    good = tmp_path / "table.toml"
    good.write_text("[controller]\nfixed_base = true\n", encoding="utf-8")
    assert load_params(good).fixed_base is True
    bad = tmp_path / "bad.toml"
    bad.write_text('fixed_base = "on a table"\n', encoding="utf-8")
    with pytest.raises(InvalidInputError, match="fixed_base"):
        load_params(bad)


@pytest.mark.parametrize("fixed", [True, False])
def test_the_recording_says_whether_it_was_taken_fixed_base(tmp_path: Path, fixed: bool) -> None:
    """The controller parameters written into a recording carry `fixed_base`, read back as set."""
    with DemoRecorder.create(
        tmp_path / "demo.mcap",
        description=DESC,
        params=ControllerParams(fixed_base=fixed),
        fsync=False,
    ) as rec:
        for i in range(10):
            rec.log_tick(synthetic_tick(i))
    loaded = load_recording(rec.path)
    assert loaded.params_dict()["fixed_base"] is fixed
