"""Forward kinematics of the published models against independent sources of UR kinematics.

Sources (none of them is our DH table):

1. ur3/ur5/ur10: example-robot-data's URDFs (ROS-Industrial ``ur_description``), loaded with
   pinocchio. Their ``base`` frame is UR's base (DH frame 0; ``base_link`` is ``base`` turned
   by π about z) and ``tool0`` the flange (DH frame 6; ``wrist_3_link`` turned by −π/2 about x).
2. ur10e: the joint chain of Universal Robots' ROS 2 description (``ur_description``, default
   kinematics; values as converted from it in DLR-SR/urdfmodelica, ``Examples/Ur10e_robot``):
   every joint an (xyz, rpy) origin plus a turn about z, ``base`` = ``base_link`` · Rz(π),
   ``tool0`` = ``flange`` · Rpy(π/2, 0, π/2), ``flange`` = ``wrist_3_link`` · Rpy(0, −π/2, −π/2).
3. Every model: the product of exponentials (PoE) of the UR zero pose, written from the
   geometry of the arm, not from DH transforms: at q = 0 all links are horizontal along −x_0,
   axes 2–4 point along −y_0, axis 5 down, axis 6 along −y_0 (UR's joint signs: q2 = −π/2 puts
   the upper arm straight up).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from teachapp.kinematics.arm_models import ARM_MODELS, MODEL_NAMES, ArmModel
from teachapp.kinematics.dh import dh_frames
from teachapp.kinematics.mobile_manipulator import (
    FRAME_SENSOR,
    FRAME_TCP,
    ArmKinematics,
    RobotDescription,
    T_world_base,
    build_mobile_model,
    dh_frame_name,
    q_mobile,
)
from teachapp.kinematics.visual import erd_urdf_path

RNG = np.random.default_rng(7)
POSES = RNG.uniform(-2 * math.pi, 2 * math.pi, size=(200, 6))


@pytest.mark.parametrize("name", ["ur3", "ur5", "ur10"])
def test_flange_and_wrist_centre_match_example_robot_data(name: str) -> None:
    """DH frame 6 equals example-robot-data's tool0 and DH frame 5's origin (P56) equals the
    origin of its wrist_3_link, both relative to its `base`, at 200 random poses (1e-9 m;
    the URDF's π has 11 digits)."""
    erd = pin.buildModelFromUrdf(str(erd_urdf_path(name)))  # type: ignore[arg-type]
    data = erd.createData()
    base, tool0, wrist3 = (erd.getFrameId(f) for f in ("base", "tool0", "wrist_3_link"))
    arm = ARM_MODELS[name]
    for q in POSES:
        pin.framesForwardKinematics(erd, data, q)
        T_base = data.oMf[base].inverse()
        frames = dh_frames(arm, q)
        np.testing.assert_allclose(
            (T_base * data.oMf[tool0]).homogeneous, frames[6], atol=1e-9, rtol=0
        )
        np.testing.assert_allclose(
            (T_base * data.oMf[wrist3]).translation, frames[5][:3, 3], atol=1e-9, rtol=0
        )


# UR ROS 2 description, ur10e default kinematics: (xyz [m], rpy [rad]) of each joint origin.
_UR10E_ROS2_CHAIN = (
    ((0.0, 0.0, 0.1807), (0.0, 0.0, 0.0)),
    ((0.0, 0.0, 0.0), (1.570796327, 0.0, 0.0)),
    ((-0.6127, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ((-0.57155, 0.0, 0.17415), (0.0, 0.0, 0.0)),
    ((0.0, -0.11985, -2.458164590756244e-11), (1.570796327, 0.0, 0.0)),
    ((0.0, 0.11655, -2.390480459346185e-11), (1.570796326589793, math.pi, math.pi)),
)


def _se3(xyz: tuple[float, ...], rpy: tuple[float, ...]) -> pin.SE3:
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz))


def test_ur10e_matches_universal_robots_ros2_description() -> None:
    """ur10e: DH frame 6 in DH frame 0 equals tool0 in base of UR's ROS 2 description chain
    (its own base_link→base and wrist_3→flange→tool0 conventions), 200 poses, 1e-8 m / rad
    (the source rounds π/2 to 10 digits)."""
    arm = ARM_MODELS["ur10e"]
    T_link_base = _se3((0, 0, 0), (0, 0, math.pi))
    for q in POSES:
        T = _se3((0, 0, 0), (0, 0, math.pi))  # base_link → base_link_inertia
        for (xyz, rpy), q_k in zip(_UR10E_ROS2_CHAIN, q, strict=True):
            T = T * _se3(xyz, rpy) * pin.SE3(pin.utils.rotate("z", q_k), np.zeros(3))
        T = T * _se3((0, 0, 0), (0, -math.pi / 2, -math.pi / 2))  # wrist_3_link → flange
        T = T * _se3((0, 0, 0), (math.pi / 2, 0, math.pi / 2))  # flange → tool0
        T_base_tool0 = (T_link_base.inverse() * T).homogeneous
        np.testing.assert_allclose(T_base_tool0, dh_frames(arm, q)[6], atol=1e-8, rtol=0)


def _poe_flange(arm: ArmModel, q: np.ndarray) -> np.ndarray:
    """Flange pose in UR's base frame by the product of exponentials of the zero pose."""
    d1, a2, a3, d4, d5, d6 = arm.d1, arm.a2, arm.a3, arm.d4, arm.d5, arm.d6
    down, minus_y, up = (0.0, 0.0, -1.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0)
    axes = (  # (direction, a point on the axis) at q = 0
        (up, (0.0, 0.0, 0.0)),
        (minus_y, (0.0, 0.0, d1)),
        (minus_y, (a2, 0.0, d1)),
        (minus_y, (a2 + a3, 0.0, d1)),
        (down, (a2 + a3, -d4, d1)),
        (minus_y, (a2 + a3, -d4, d1 - d5)),
    )
    # Zero pose of the flange: at the end of the arm, z (tool axis) along −y_0, y along +z_0.
    M = pin.SE3(
        np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
        np.array([a2 + a3, -(d4 + d6), d1 - d5]),
    )
    T = pin.SE3.Identity()
    for (w, p), q_k in zip(axes, q, strict=True):
        w_ = np.array(w)
        twist = pin.Motion(-np.cross(w_, np.array(p)) * q_k, w_ * q_k)
        T = T * pin.exp6(twist)
    return (T * M).homogeneous


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_every_model_matches_the_product_of_exponentials(name: str) -> None:
    """For every shipped model the DH flange pose equals the product of exponentials of UR's
    zero pose (a different formalism: joint twists in the base frame), 200 poses, 1e-12."""
    arm = ARM_MODELS[name]
    for q in POSES:
        np.testing.assert_allclose(dh_frames(arm, q)[6], _poe_flange(arm, q), atol=1e-12)


def test_zero_pose_of_the_ur10_is_the_stretched_arm() -> None:
    """At q = 0 the UR10 flange is at (a2 + a3, −(d4 + d6), d1 − d5) = (−1.1843, −0.2561,
    0.0116) m in UR's base frame, the well-known zero pose of the UR10."""
    p = dh_frames(ARM_MODELS["ur10"], np.zeros(6))[6][:3, 3]
    np.testing.assert_allclose(p, [-1.1843, -0.256141, 0.0116], atol=1e-9)


def _T(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    """Rz(y) · Ry(p) · Rx(r), written out."""
    cr, sr, cp, sp, cy, sy = (f(a) for a in (r, p, y) for f in (math.cos, math.sin))
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


MOUNT = {
    "anchor_base_m": (-0.28, 0.03, 0.6),
    "mount_yaw_rad": -0.7,
    "tcp_offset_flange_m": (0.02, -0.01, 0.18),
    "sensor_offset_flange_m": (0.0, 0.0, 0.04),
    "sensor_rpy_flange_rad": (0.0, 0.0, 0.5),
}


def _T_base_arm() -> np.ndarray:
    c, s = math.cos(MOUNT["mount_yaw_rad"]), math.sin(MOUNT["mount_yaw_rad"])  # type: ignore[arg-type]
    return _T(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]), np.array(MOUNT["anchor_base_m"]))


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_arm_kinematics_frames_in_the_base_frame(name: str) -> None:
    """ArmKinematics gives TCP, sensor and P56 in Σ_B equal to the PoE flange pose moved by the
    mount (AP, yaw) and the TCP / sensor offsets composed by hand; p_ee_arm_m is the TCP
    relative to AP; 50 poses, 1e-12."""
    desc = RobotDescription.named(name, **MOUNT)
    kin = ArmKinematics(desc)
    T_flange_tcp = _T(np.eye(3), np.array(MOUNT["tcp_offset_flange_m"]))
    T_flange_sensor = _T(
        _rpy(*MOUNT["sensor_rpy_flange_rad"]),  # type: ignore[misc]
        np.array(MOUNT["sensor_offset_flange_m"]),
    )
    for q in POSES[:50]:
        state = kin.update(q)
        T_base_flange = _T_base_arm() @ _poe_flange(desc.arm, q)
        T_tcp = T_base_flange @ T_flange_tcp
        T_sensor = T_base_flange @ T_flange_sensor
        np.testing.assert_allclose(state.p_ee_base_m, T_tcp[:3, 3], atol=1e-12)
        np.testing.assert_allclose(state.R_base_ee, T_tcp[:3, :3], atol=1e-12)
        np.testing.assert_allclose(state.p_sensor_base_m, T_sensor[:3, 3], atol=1e-12)
        np.testing.assert_allclose(state.R_base_sensor, T_sensor[:3, :3], atol=1e-12)
        np.testing.assert_allclose(
            state.p_ee_arm_m, T_tcp[:3, 3] - np.array(MOUNT["anchor_base_m"]), atol=1e-12
        )
        p56 = _T_base_arm() @ dh_frames(desc.arm, q)[5][:, 3]
        np.testing.assert_allclose(state.p56_base_m, p56[:3], atol=1e-12)


def test_mobile_model_places_the_arm_on_the_moving_base() -> None:
    """build_mobile_model with q_mobile((x, y, θ), q): every DH frame, the TCP and the sensor in
    Σ_W equal T_world_base(x, y, θ) · T_base_arm · (DH chain) · offset, at random base poses."""
    desc = RobotDescription.named("chimera-ur10", **MOUNT)
    model = build_mobile_model(desc)
    data = model.createData()
    assert (model.nq, model.nv) == (10, 9)
    for q in POSES[:30]:
        base_pose = RNG.uniform([-5, -5, -math.pi], [5, 5, math.pi])
        pin.framesForwardKinematics(model, data, q_mobile(base_pose, q))
        T_world_arm = T_world_base(base_pose) @ _T_base_arm()
        frames = dh_frames(desc.arm, q)
        for k in range(7):
            T = data.oMf[model.getFrameId(dh_frame_name(k))].homogeneous
            np.testing.assert_allclose(T, T_world_arm @ frames[k], atol=1e-12)
        tcp = data.oMf[model.getFrameId(FRAME_TCP)].translation
        expected = T_world_arm @ frames[6] @ np.array([*MOUNT["tcp_offset_flange_m"], 1.0])
        np.testing.assert_allclose(tcp, expected[:3], atol=1e-12)
        sensor = data.oMf[model.getFrameId(FRAME_SENSOR)].rotation
        np.testing.assert_allclose(
            sensor,
            (T_world_arm @ frames[6])[:3, :3] @ _rpy(*MOUNT["sensor_rpy_flange_rad"]),  # type: ignore[misc]
            atol=1e-12,
        )


def test_arm_state_is_a_snapshot() -> None:
    """An ArmState keeps its values after the next update (no views into pinocchio's data)."""
    kin = ArmKinematics(RobotDescription.named("ur10"))
    q = np.array([0.1, -1.9, 1.9, -1.57, -1.57, 0.0])
    first = kin.update(q)
    kept = [first.p_ee_base_m.copy(), first.R_base_ee.copy(), first.p56_base_m.copy()]
    kin.update(q + 0.5)
    for before, array in zip(
        kept, (first.p_ee_base_m, first.R_base_ee, first.p56_base_m), strict=True
    ):
        np.testing.assert_array_equal(before, array)
