"""Every place that computes S, det J, the nearest singularity or a singularity distance agrees
with an independent oracle, on random and on near-singular poses.

Oracles (none of them the closed form under test):

- S: the wrist centre P56 from pinocchio's model of the arm (frame ``dh_5``), turned back by q1
  about axis 1: its x' coordinate is S, and ρ² = d4² + S² (``docs/kinematics.md``);
- ∇S: central finite differences of that geometric S;
- det J: numpy's LU determinant of pinocchio's flange Jacobian;
- the elbow and wrist distances: the angle to the nearest multiple of π, where sin q3 = 0 and
  sin q5 = 0 (every one of them singular, ``docs/CONVENTIONS.md``).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teachapp.control.params import ControllerParams
from teachapp.control.step import Controller
from teachapp.kinematics.arm_models import MODEL_NAMES
from teachapp.kinematics.mobile_manipulator import (
    FRAME_FLANGE,
    ArmKinematics,
    RobotDescription,
    build_arm_model,
    dh_frame_name,
)
from teachapp.kinematics.singularity import (
    det_j_closed_form,
    shoulder_metric_m,
    shoulder_scale_m,
    singularity_report,
)
from teachapp.safety.config import SafetyConfig
from teachapp.safety.limits import singularity_keepouts, singularity_scale

MOUNT = {
    "anchor_base_m": (-0.28, 0.0, 0.6),
    "mount_yaw_rad": -0.3,
    "tcp_offset_flange_m": (0.0, 0.02, 0.15),
}
_DESCS = {name: RobotDescription.named(name, **MOUNT) for name in MODEL_NAMES}


class _Oracle:
    """Geometry of one arm from pinocchio (the arm on a locked base, universe = Σ_B)."""

    def __init__(self, desc: RobotDescription) -> None:
        self.desc = desc
        self.model = build_arm_model(desc)
        self.data = self.model.createData()
        self.p56_id = self.model.getFrameId(dh_frame_name(5))
        self.flange_id = self.model.getFrameId(FRAME_FLANGE)
        yaw = desc.mount.mount_yaw_rad
        self.R_base_arm = pin.rpy.rpyToMatrix(0.0, 0.0, yaw)
        self.o_m_base_m = np.array(desc.mount.anchor_base_m, dtype=float)

    def shoulder_m(self, q: np.ndarray) -> float:
        """x' of P56 in Σ_M turned by q1 about z: S by its geometric meaning."""
        pin.framesForwardKinematics(self.model, self.data, q)
        p56_base = self.data.oMf[self.p56_id].translation
        p56_arm = self.R_base_arm.T @ (p56_base - self.o_m_base_m)
        c1, s1 = math.cos(q[0]), math.sin(q[0])
        rho_sq = p56_arm[0] ** 2 + p56_arm[1] ** 2
        s = c1 * p56_arm[0] + s1 * p56_arm[1]
        assert rho_sq == pytest.approx(self.desc.arm.d4**2 + s * s, abs=1e-12)
        return float(s)

    def det_j(self, q: np.ndarray) -> float:
        """det of pinocchio's flange Jacobian (LOCAL_WORLD_ALIGNED, linear rows first)."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        jac = pin.getFrameJacobian(
            self.model, self.data, self.flange_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        with np.errstate(divide="ignore"):  # an exactly singular pose: LAPACK's LU meets a 0
            return float(np.linalg.det(jac))


_ORACLES = {name: _Oracle(desc) for name, desc in _DESCS.items()}


def _pi_distance(angle_rad: float) -> float:
    """Angle to the nearest multiple of π [rad]."""
    return abs(angle_rad - math.pi * round(angle_rad / math.pi))


angle = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)
offset = st.floats(-1e-3, 1e-3, allow_nan=False)


@st.composite
def poses(draw: st.DrawFn) -> tuple[str, np.ndarray]:
    """(model, q): a random pose, or one within 1 mrad (1 mm for S) of a singularity."""
    name = draw(st.sampled_from(MODEL_NAMES))
    q = np.array([draw(angle) for _ in range(6)])
    near = draw(st.sampled_from(["none", "elbow", "wrist", "shoulder", "all"]))
    multiple = st.sampled_from([-2, -1, 0, 1, 2])
    if near in ("elbow", "all"):
        q[2] = math.pi * draw(multiple) + draw(offset)
    if near in ("wrist", "all"):
        q[4] = math.pi * draw(multiple) + draw(offset)
    if near in ("shoulder", "all"):
        # S = P cos q2 + Q sin q2 (docs/kinematics.md): q2 = atan2(P, −Q) puts S at 0.
        arm = _DESCS[name].arm
        p = arm.a2 + arm.a3 * math.cos(q[2]) + arm.d5 * math.sin(q[2] + q[3])
        qq = -arm.a3 * math.sin(q[2]) + arm.d5 * math.cos(q[2] + q[3])
        q[1] = math.atan2(p, -qq) + draw(offset)
    return name, q


@settings(max_examples=300)
@given(pose=poses())
def test_every_shoulder_metric_is_the_geometric_one(pose: tuple[str, np.ndarray]) -> None:
    """S from singularity.shoulder_metric_m, ArmKinematics.update, the controller's diagnostics
    and the limiter's shoulder keep-out equal P56's offset from the axis-1 cylinder (pinocchio),
    on random and near-singular poses."""
    name, q = pose
    desc = _DESCS[name]
    want = _ORACLES[name].shoulder_m(q)
    tol = 1e-12
    assert shoulder_metric_m(desc.arm, q) == pytest.approx(want, abs=tol)
    assert ArmKinematics(desc).update(q).shoulder_m == pytest.approx(want, abs=tol)
    _, diag = Controller(desc, ControllerParams()).step(q, np.zeros(6))
    assert diag.shoulder_m == pytest.approx(want, abs=tol)
    cfg = SafetyConfig()
    distance, _, _ = singularity_keepouts(q, desc.arm, cfg)[-1]
    assert distance + cfg.shoulder_keepout_m == pytest.approx(abs(want), abs=tol)


@settings(max_examples=200)
@given(pose=poses())
def test_the_limiters_shoulder_approach_rate_is_the_derivative_of_s(
    pose: tuple[str, np.ndarray],
) -> None:
    """The limiter's approach rate of |S| per unit q̇2, q̇3, q̇4 is −sign(S) ∂S/∂q, ∂S/∂q by
    central finite differences of the geometric S (pinocchio)."""
    name, q = pose
    oracle = _ORACLES[name]
    _, _, coeffs = singularity_keepouts(q, _DESCS[name].arm, SafetyConfig())[-1]
    h = 1e-6
    grad = []
    for k, _ in coeffs:
        qp, qm = q.copy(), q.copy()
        qp[k] += h
        qm[k] -= h
        grad.append((oracle.shoulder_m(qp) - oracle.shoulder_m(qm)) / (2 * h))
    s = oracle.shoulder_m(q)
    signs = [-1.0 if s >= 0.0 else 1.0] if abs(s) > 1e-12 else [-1.0, 1.0]  # at S = 0 either
    assert any(
        all(c == pytest.approx(sign * g, abs=1e-8) for (_, c), g in zip(coeffs, grad, strict=True))
        for sign in signs
    )


@settings(max_examples=200)
@given(pose=poses())
def test_every_det_j_is_the_numeric_determinant(pose: tuple[str, np.ndarray]) -> None:
    """det J from the closed form, ArmKinematics.update_full and the controller's diagnostics
    equal numpy's determinant of pinocchio's flange Jacobian, near singularities too."""
    name, q = pose
    desc = _DESCS[name]
    want = _ORACLES[name].det_j(q)
    tol = 1e-13 * abs(desc.arm.a2 * desc.arm.a3) * shoulder_scale_m(desc.arm)
    assert det_j_closed_form(desc.arm, q) == pytest.approx(want, abs=tol)
    _, measures = ArmKinematics(desc).update_full(q)
    assert measures.det_j == pytest.approx(want, abs=tol)
    _, diag = Controller(desc, ControllerParams()).step(q, np.zeros(6))
    assert diag.det_j == pytest.approx(want, abs=tol)


@settings(max_examples=200)
@given(pose=poses())
def test_every_nearest_singularity_is_the_smallest_normalised_distance(
    pose: tuple[str, np.ndarray],
) -> None:
    """singularity_report and ArmKinematics.update_full name as nearest a singularity whose
    normalised distance (|sin q3|, |sin q5|, |S| / (|a2|+|a3|+d5), S from pinocchio's P56) is
    the smallest, on random and near-singular poses."""
    name, q = pose
    desc = _DESCS[name]
    scores = {
        "elbow": abs(math.sin(q[2])),
        "wrist": abs(math.sin(q[4])),
        "shoulder": abs(_ORACLES[name].shoulder_m(q)) / shoulder_scale_m(desc.arm),
    }
    smallest = min(scores.values())
    report = singularity_report(desc.arm, q)
    _, measures = ArmKinematics(desc).update_full(q)
    for got in (report.nearest, measures.nearest):
        assert scores[got] == pytest.approx(smallest, abs=1e-12)


@settings(max_examples=200)
@given(
    name=st.sampled_from(MODEL_NAMES),
    q=st.lists(angle, min_size=6, max_size=6).map(np.array),
    joint=st.sampled_from([2, 4]),
)
def test_the_limiters_elbow_and_wrist_distances_are_to_the_nearest_singularity(
    name: str, q: np.ndarray, joint: int
) -> None:
    """The limiter's elbow and wrist keep-out distances are measured to the nearest angle where
    the joint is singular (sin = 0: 0, ±π, ±2π), not to 0 alone."""
    cfg = SafetyConfig()
    keepouts = singularity_keepouts(q, _DESCS[name].arm, cfg)
    distance = keepouts[0 if joint == 2 else 1][0]
    keepout = cfg.elbow_keepout_rad if joint == 2 else cfg.wrist_keepout_rad
    assert distance + keepout == pytest.approx(_pi_distance(float(q[joint])), abs=1e-12)


@pytest.mark.parametrize("singular_at", [-2 * math.pi, -math.pi, math.pi, 2 * math.pi])
@pytest.mark.parametrize("joint", [2, 4])
def test_the_limiter_brakes_before_every_elbow_and_wrist_singularity(
    singular_at: float, joint: int
) -> None:
    """Moving at 1 rad/s toward a singular q3 (or q5) from 0.03 rad away is slowed exactly as
    much at ±π and ±2π as at 0: the arm is as singular there (sin q = 0)."""
    desc = _DESCS["chimera-ur10"]
    cfg = SafetyConfig()
    q = np.array([0.0, 0.0, 1.5, -math.pi / 2, -1.5, 0.0])  # |S| ≥ 0.07 m at every q3 used
    qd = [0.0] * 8

    def scale(at: float) -> float:
        q[joint] = at + 0.03
        qd[joint] = -1.0
        return singularity_scale(qd, q, desc.arm, cfg, 0.002)

    at_zero = scale(0.0)
    assert at_zero < 1.0
    assert scale(singular_at) == pytest.approx(at_zero, abs=1e-12)
