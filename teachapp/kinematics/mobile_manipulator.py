"""The mobile manipulator as a pinocchio model: a differential-drive base carrying a UR arm.

Frame tree (``docs/CONVENTIONS.md``)::

    world (Σ_W) ─planar joint (x, y, θ)─ base (Σ_B) ─ fixed: AP, mount yaw ─ arm_base (Σ_M = DH 0)
      ─ shoulder_pan_joint ─ … ─ wrist_3_joint ─ dh_6 = flange (Σ_F) ─┬ tcp (Σ_E)
                                                                     └ ft_sensor (Σ_S)

Joint k (k = 1..6) rotates about z of DH frame k−1; the placement of joint k+1 in joint k is
Tz(d_k) · Tx(a_k) · Rx(α_k) (standard DH, ``CONTROL_SPEC.md`` §2).

Two models are built from one description:

- :func:`build_mobile_model`: planar root joint, nq = 4 + 6 (x, y, cos θ, sin θ, q1..q6),
  nv = 3 + 6; for world-frame poses, the view and the URDF of a recording.
- :class:`ArmKinematics`: the same model with the base locked at the origin, so pinocchio's
  universe *is* Σ_B. This is what the control step evaluates 500 times a second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from teachapp.kinematics.arm_models import DEFAULT_MODEL, ArmModel, get_arm_model
from teachapp.kinematics.singularity import (
    SingularityMeasures,
    det_j_of_factors,
    nearest_singularity,
    shoulder_metric_m,
    shoulder_metric_of_m,
    shoulder_scale_m,
)

Array = NDArray[np.float64]

Vec3 = tuple[float, float, float]


class MountConfig(BaseModel):
    """Where the arm sits on the base and where the tool and sensor sit on the flange."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    anchor_base_m: Vec3 = Field(
        default=(-0.28, 0.0, 0.6), description="Anchor point AP, the arm base origin in Σ_B [m]."
    )
    mount_yaw_rad: float = Field(default=0.0, description="Yaw of Σ_M about z of Σ_B [rad].")
    tcp_offset_flange_m: Vec3 = Field(
        default=(0.0, 0.0, 0.0), description="TCP (EE point) in the flange frame [m]."
    )
    sensor_offset_flange_m: Vec3 = Field(
        default=(0.0, 0.0, 0.0), description="Force-torque sensor origin in the flange frame [m]."
    )
    sensor_rpy_flange_rad: Vec3 = Field(
        default=(0.0, 0.0, 0.0),
        description="Sensor frame orientation in the flange frame, roll-pitch-yaw [rad].",
    )


class RobotDescription(BaseModel):
    """Everything kinematic about the robot: the arm model and how it is mounted."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    arm: ArmModel = Field(default_factory=lambda: get_arm_model(DEFAULT_MODEL))
    mount: MountConfig = Field(default_factory=MountConfig)

    @classmethod
    def named(cls, model: str = DEFAULT_MODEL, **mount: object) -> RobotDescription:
        """A named model (or model file, see ``get_arm_model``) with :class:`MountConfig` fields,
        e.g. ``RobotDescription.named("ur10", mount_yaw_rad=0.5)``."""
        return cls(arm=get_arm_model(model), mount=MountConfig.model_validate(mount))


# Frame names of the pinocchio models (also the names in the URDF and the /tf tree).
FRAME_BASE = "base"
FRAME_ARM_BASE = "arm_base"
FRAME_FLANGE = "flange"
FRAME_TCP = "tcp"
FRAME_SENSOR = "ft_sensor"
BASE_JOINT = "base_planar"


def dh_frame_name(k: int) -> str:
    """Name of DH frame k (0..6); dh_0 is the arm base Σ_M, dh_6 the flange."""
    return f"dh_{k}"


def _dh_placement(d_m: float, a_m: float, alpha_rad: float) -> pin.SE3:
    """Tz(d) · Tx(a) · Rx(α) as an SE3."""
    rot = pin.utils.rotate("x", alpha_rad)
    return pin.SE3(rot, np.array([a_m, 0.0, d_m]))


def T_base_arm(mount: MountConfig) -> pin.SE3:
    """Σ_M in Σ_B: translation AP, rotation mount yaw about z."""
    return pin.SE3(pin.utils.rotate("z", mount.mount_yaw_rad), np.array(mount.anchor_base_m))


def T_flange_sensor(mount: MountConfig) -> pin.SE3:
    """Σ_S in the flange frame: the sensor offset [m] and roll-pitch-yaw (R = Rz·Ry·Rx) [rad]."""
    r, p, y = mount.sensor_rpy_flange_rad
    return pin.SE3(pin.rpy.rpyToMatrix(r, p, y), np.array(mount.sensor_offset_flange_m))


def T_flange_tcp(mount: MountConfig) -> pin.SE3:
    """Σ_E (TCP) in the flange frame: the TCP offset [m], flange orientation."""
    return pin.SE3(np.eye(3), np.array(mount.tcp_offset_flange_m))


def build_mobile_model(desc: RobotDescription) -> pin.Model:
    """Pinocchio model: planar base joint (x, y, θ) in Σ_W, then the six arm joints.

    Frames: ``base``, ``arm_base`` (= ``dh_0``), ``dh_1`` … ``dh_6`` (= ``flange``), ``tcp``,
    ``ft_sensor``. Joint names are the arm model's (UR's by default).
    """
    model = pin.Model()
    model.name = f"{desc.arm.name}_on_diff_drive"
    base_id = model.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), BASE_JOINT)
    model.appendBodyToJoint(base_id, _INERTIA, pin.SE3.Identity())
    _add_arm(model, desc, base_id)
    return model


def build_arm_model(desc: RobotDescription) -> pin.Model:
    """The arm alone on a fixed base: pinocchio's universe *is* Σ_B (same frames, no base joint)."""
    model = pin.Model()
    model.name = desc.arm.name
    _add_arm(model, desc, 0)
    return model


_INERTIA = pin.Inertia(1.0, np.zeros(3), np.eye(3) * 1e-2)  # kinematics only: placeholder


def _add_arm(model: pin.Model, desc: RobotDescription, base_joint: int) -> None:
    """Add the base frame, the arm base, the six revolute joints and the tool frames."""
    arm = desc.arm
    base_frame = model.addFrame(
        pin.Frame(FRAME_BASE, base_joint, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME)
    )
    T_b_m = T_base_arm(desc.mount)
    model.addFrame(pin.Frame(FRAME_ARM_BASE, base_joint, base_frame, T_b_m, pin.FrameType.OP_FRAME))
    model.addFrame(
        pin.Frame(dh_frame_name(0), base_joint, base_frame, T_b_m, pin.FrameType.OP_FRAME)
    )
    parent = base_joint
    placement = T_b_m
    lower = np.array(arm.q_min_rad)
    upper = np.array(arm.q_max_rad)
    speed = np.array(arm.qd_max_rad_s)
    for k in range(6):
        jid = model.addJoint(
            parent,
            pin.JointModelRZ(),
            placement,
            arm.joint_names[k],
            np.array([1e3]),
            speed[k : k + 1],
            lower[k : k + 1],
            upper[k : k + 1],
        )
        model.appendBodyToJoint(jid, _INERTIA, pin.SE3.Identity())
        dh_k = _dh_placement(arm.d_m[k], arm.a_m[k], arm.alpha_rad[k])
        model.addFrame(pin.Frame(dh_frame_name(k + 1), jid, 0, dh_k, pin.FrameType.OP_FRAME))
        parent = jid
        placement = dh_k
    for name, offset in (
        (FRAME_FLANGE, pin.SE3.Identity()),
        (FRAME_TCP, T_flange_tcp(desc.mount)),
        (FRAME_SENSOR, T_flange_sensor(desc.mount)),
    ):
        model.addFrame(pin.Frame(name, parent, 0, placement * offset, pin.FrameType.OP_FRAME))


def q_mobile(base_pose_world: Array, q_arm_rad: Array) -> Array:
    """Configuration of :func:`build_mobile_model` from (x [m], y [m], θ [rad]) and q (6)."""
    x, y, theta = (float(v) for v in base_pose_world)
    return np.concatenate(([x, y, math.cos(theta), math.sin(theta)], np.asarray(q_arm_rad)))


@dataclass
class ArmState:
    """Kinematics of the arm at one configuration, every vector in Σ_B unless named otherwise.

    Every array is fresh (no view into pinocchio's data): a state stays valid after the next
    :meth:`ArmKinematics.update`.
    """

    q_rad: Array
    """Arm joint angles q1..q6 [rad], shape (6,)."""
    p_ee_base_m: Array
    """EE point (TCP) position in Σ_B [m], shape (3,)."""
    R_base_ee: Array
    """EE orientation in Σ_B (= flange orientation), shape (3, 3)."""
    p_ee_arm_m: Array
    """EE point relative to the arm base origin O_M, expressed in Σ_B [m], shape (3,)."""
    R_base_sensor: Array
    """Force-torque sensor orientation in Σ_B, shape (3, 3)."""
    p_sensor_base_m: Array
    """Force-torque sensor origin in Σ_B [m], shape (3,)."""
    jac_ee_base: Array
    """EE Jacobian ∈ R^{6×6}: twist of the EE point in Σ_B (linear then angular) per q̇."""
    p56_base_m: Array
    """P56 (wrist centre, DH frame 5 origin) in Σ_B [m]."""
    elbow: float
    """|sin q3| [-]."""
    wrist: float
    """|sin q5| [-]."""
    shoulder_m: float
    """S [m] (signed distance of P56 from the cylinder x² + y² = d4²)."""


class ArmKinematics:
    """Fast arm kinematics in Σ_B for the control step (pinocchio).

    One :meth:`update` runs ``computeJointJacobians`` (which includes forward kinematics), one
    ``getFrameJacobian`` in the LOCAL_WORLD_ALIGNED frame of the TCP, i.e. the Jacobian of the
    EE point expressed in Σ_B, and ``updateFramePlacement`` for the three frames it reports
    (TCP, sensor, P56: the same products oMi · placement as ``updateFramePlacements`` computes
    for every frame, and the placement comes back without indexing ``data.oMf``, which costs
    more than the product), plus the closed-form distances |sin q3|, |sin q5|, S.
    :meth:`measures` adds det J, √det(JJᵀ) and σ_min (an SVD). Only those frames of
    ``data.oMf`` are current after an update.
    """

    def __init__(self, desc: RobotDescription) -> None:
        self.desc = desc
        self.arm = desc.arm
        self.model = build_arm_model(desc)
        self.data = self.model.createData()
        self.tcp_id = self.model.getFrameId(FRAME_TCP)
        self.sensor_id = self.model.getFrameId(FRAME_SENSOR)
        self.p56_id = self.model.getFrameId(dh_frame_name(5))
        self.flange_id = self.model.getFrameId(FRAME_FLANGE)
        self.o_m_base_m = np.array(desc.mount.anchor_base_m, dtype=float)
        self._tcp_flange_m = np.array(desc.mount.tcp_offset_flange_m, dtype=float)
        self._has_tcp_offset = bool(np.any(self._tcp_flange_m != 0.0))
        self._lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        arm = desc.arm
        self._a2, self._a3, self._d5 = arm.a2, arm.a3, arm.d5
        self._shoulder_scale_m = shoulder_scale_m(arm)

    def update(self, q_rad: Array) -> ArmState:
        """Kinematics at ``q_rad`` (shape (6,)) [rad]; about 5–7 µs (``teachapp bench``)."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q_rad)
        jac = pin.getFrameJacobian(model, data, self.tcp_id, self._lwa)
        # `.homogeneous` is a fresh 4×4 array: one access per frame, no view into data.
        H_tcp = pin.updateFramePlacement(model, data, self.tcp_id).homogeneous
        H_sensor = pin.updateFramePlacement(model, data, self.sensor_id).homogeneous
        p_ee = H_tcp[:3, 3]
        q2, q3, q4, q5 = float(q_rad[1]), float(q_rad[2]), float(q_rad[3]), float(q_rad[4])
        # Positional (a call with keywords builds a dict of them first): the field order.
        return ArmState(
            np.array(q_rad, dtype=float),  # q_rad
            p_ee,  # p_ee_base_m
            H_tcp[:3, :3],  # R_base_ee
            p_ee - self.o_m_base_m,  # p_ee_arm_m
            H_sensor[:3, :3],  # R_base_sensor
            H_sensor[:3, 3],  # p_sensor_base_m
            jac,  # jac_ee_base
            pin.updateFramePlacement(model, data, self.p56_id).homogeneous[:3, 3],  # p56_base_m
            abs(math.sin(q3)),  # elbow
            abs(math.sin(q5)),  # wrist
            shoulder_metric_of_m(self._a2, self._a3, self._d5, q2, q3, q4),  # shoulder_m
        )

    def update_full(self, q_rad: Array) -> tuple[ArmState, SingularityMeasures]:
        """:meth:`update` and :meth:`measures` in one go (flange Jacobian from pinocchio)."""
        state = self.update(q_rad)
        if self._has_tcp_offset:
            jac = pin.getFrameJacobian(self.model, self.data, self.flange_id, self._lwa)
        else:
            jac = state.jac_ee_base
        return state, self._measures(state, jac)

    def jac_flange_base(self, state: ArmState) -> Array:
        """Jacobian of the flange point in Σ_B (linear rows first) from ``state.jac_ee_base``.

        v_flange = v_ee + ω × r with r = p_flange − p_ee = −R_base_ee · tcp_offset, so
        J_v,flange = J_v,ee − [r]× J_ω. Equal to ``state.jac_ee_base`` without TCP offset.
        """
        jac = state.jac_ee_base
        if not self._has_tcp_offset:
            return jac
        r_base_m = -(state.R_base_ee @ self._tcp_flange_m)
        out = jac.copy()
        out[:3] -= pin.skew(r_base_m) @ jac[3:]
        return out

    def measures(self, state: ArmState) -> SingularityMeasures:
        """det J, manipulability, σ_min (SVD) and the nearest singularity at ``state``.

        The numbers are those of the flange-point Jacobian (the CLI contract): det J and the
        singular values do not change from Σ_B to Σ_M (a rotation), so they equal
        :func:`~teachapp.kinematics.singularity.singularity_report`'s. det J is the closed
        form a2·a3·sin q3·sin q5·S (Eq. 4, equal to the numeric determinant: tests);
        manipulability √det(JJᵀ) is the product of the singular values.
        """
        return self._measures(state, self.jac_flange_base(state))

    def _measures(self, state: ArmState, jac_flange: Array) -> SingularityMeasures:
        sv = np.linalg.svd(jac_flange, compute_uv=False)
        s3, s5 = math.sin(state.q_rad[2]), math.sin(state.q_rad[4])
        elbow, wrist, shoulder = state.elbow, state.wrist, state.shoulder_m
        return SingularityMeasures(
            det_j=det_j_of_factors(self._a2, self._a3, s3, s5, shoulder),
            manipulability=float(sv.prod()),
            sigma_min=float(sv[5]),
            elbow=elbow,
            wrist=wrist,
            shoulder_m=shoulder,
            nearest=nearest_singularity(elbow, wrist, shoulder, self._shoulder_scale_m),
        )

    def shoulder_metric_m(self, q_rad: Array) -> float:
        """S [m] at ``q_rad`` (see :func:`teachapp.kinematics.singularity.shoulder_metric_m`)."""
        return shoulder_metric_m(self.arm, q_rad)


def T_world_base(base_pose_world: Array) -> Array:
    """4×4 pose of Σ_B in Σ_W from (x [m], y [m], θ [rad])."""
    x, y, theta = (float(v) for v in base_pose_world)
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0, x], [s, c, 0.0, y], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
