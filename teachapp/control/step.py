"""One step of the hand-guidance controller: a pure function of state, wrench and parameters.

Usage::

    from teachapp.control.step import Controller, controller_step
    from teachapp.control.params import ControllerParams, ControllerGains

    controller = Controller(desc, ControllerParams())        # owns an ArmKinematics
    command, diag = controller.step(q_rad, wrench_sensor)    # kinematics + step, ~20 µs

    # or, with your own kinematics:
    gains = ControllerGains.from_params(params, desc)
    command, diag = controller_step(kin.update(q_rad), wrench_sensor, gains)

``command`` is a :class:`teachapp.robot.backend.RobotCommand` (arm q̇ [rad/s], base ẋ [m/s] and
θ̇ [rad/s]); ``diag`` a :class:`StepDiagnostics` (mode, r, β, f_r, F_mir, τ_mir, every feedback
wrench, which guard is active, singularity measures). No I/O, no clock, no globals.

Data flow of one step (every vector in Σ_B, wrenches linear first, torque about the EE point)::

    wrench_sensor ─(R_BS, moment shift S→E)─▶ w_ext
    p_E − O_M ─▶ zone: mode, r, β ─┬─▶ spring w̃_s (Eq. 10)
                                   └─▶ projection F_mir, τ_mir (Eq. 7, corrected) ─▶ ẋ, θ̇
    q3 ─▶ elbow guard w̃_q3 (Eq. 11–12, corrected)      q5 ─▶ wrist guard w̃_q5 (Eq. 13–21, corr.)
    S, P56 ─▶ shoulder guard w̃_S (teachapp extension, off by default; safety.barrier)
    w̃_fb = w̃_s + w̃_q3 + w̃_q5 + w̃_S (Eq. 9, plus w̃_S when enabled)
    ẋ_ur = B_ur⁻¹ (w_ext + w̃_fb) − ẋ_c(θ̇) (Eq. 6, 8)  ─▶  q̇ = J⁻¹ ẋ_ur

The departures from the printed paper are documented in the module of each part
(:mod:`~teachapp.control.projection`, :mod:`~teachapp.control.guards`). The shoulder guard is
not in the paper: f̃_S = profile(t_S − |S|, t_S, k_S) · e_ρ, e_ρ = (P56 − O_M)_xy / |·|, when
|S| < t_S (:func:`teachapp.control.barrier.shoulder_guard_force`); with
``shoulder_guard = False`` (the default) the step is the paper's.

Fixed-base mode (``fixed_base = True``, an arm without a mobile base; not in the paper): the
mode is UR-Mode wherever the EE is, so w̃_s = 0, F_mir = τ_mir = 0, ẋ = θ̇ = 0 and Eq. 8 drops
out; the arm admittance (Eq. 6, upper row) and every guard are unchanged. r and β are still
reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from teachapp.control.admittance import compensation_velocity, joint_rates
from teachapp.control.barrier import shoulder_guard_force
from teachapp.control.guards import (
    GUARD_PROFILES,
    elbow_guard_force,
    wrist_guard_torque,
    wrist_guard_wrench,
)
from teachapp.control.params import ControllerGains, ControllerParams
from teachapp.control.projection import project_to_base
from teachapp.control.spring import spring_force
from teachapp.control.zones import MODE_UR, Mode, zone_of
from teachapp.kinematics.mobile_manipulator import ArmKinematics, ArmState, RobotDescription
from teachapp.kinematics.singularity import det_j_of_factors
from teachapp.robot.backend import RobotCommand

Array = NDArray[np.float64]


@dataclass(slots=True)
class StepDiagnostics:
    """Everything the step computed besides the command (for the recording and the view)."""

    mode: Mode
    """Zone mode: 'ur', 'pull' or 'push' (§3.1)."""
    r_m: float
    """Horizontal distance of the EE from the arm base [m]."""
    beta_rad: float
    """Angle of the EE about the arm base in Σ_B [rad]."""
    f_radial_n: float
    """Radial part f_r of the horizontal operator force [N]."""
    f_mir_n: float
    """Force projected to the base F_mir [N]."""
    tau_mir_nm: float
    """Torque projected to the base τ_mir [N·m]."""
    wrench_ext_base: Array
    """Operator wrench w_ext in Σ_B, torque about the EE point [N, N·m], (6,)."""
    wrench_spring_base: Array
    """Virtual spring w̃_s (Eq. 10) [N, N·m], (6,)."""
    wrench_elbow_base: Array
    """Elbow guard w̃_q3 (Eq. 11–12) [N, N·m], (6,)."""
    wrench_wrist_base: Array
    """Wrist guard w̃_q5 (Eq. 13–21) [N, N·m], (6,)."""
    wrench_shoulder_base: Array
    """Shoulder guard w̃_S (teachapp extension; zero when off) [N, N·m], (6,)."""
    wrench_feedback_base: Array
    """w̃_fb = w̃_s + w̃_q3 + w̃_q5 + w̃_S (Eq. 9 plus w̃_S) [N, N·m], (6,)."""
    twist_ee_base: Array
    """ẋ_ur, the commanded EE twist relative to the base (v [m/s], ω [rad/s]), (6,)."""
    elbow_guard_active: bool
    wrist_guard_active: bool
    shoulder_guard_active: bool
    """|S| < t_S with the shoulder guard on."""
    tau_wrist_nm: float
    """Virtual joint-5 torque τ5 (Eq. 13, corrected) [N·m]."""
    qd5_wrist_rad_s: float
    """q̇5* that the wrist guard alone asks for [rad/s]."""
    elbow: float
    """|sin q3| [-]."""
    wrist: float
    """|sin q5| [-]."""
    shoulder_m: float
    """S [m]."""
    det_j: float
    """det J of the flange Jacobian (= det of the EE Jacobian in Σ_B) [m³]."""
    jacobian_singular: bool
    """J could not be inverted: q̇ = 0 was commanded (plain-inverse solver only)."""


def wrench_sensor_to_base(kin: ArmState, wrench_sensor: Array) -> Array:
    """The sensor reading (Σ_S, torque about the sensor origin) as w_ext in Σ_B about the EE,
    shape (6,): :func:`wrench_sensor_to_base_floats` as an array."""
    return np.array(wrench_sensor_to_base_floats(kin, wrench_sensor))


def wrench_sensor_to_base_floats(
    kin: ArmState, wrench_sensor: Array
) -> tuple[float, float, float, float, float, float]:
    """The sensor reading (Σ_S, torque about the sensor origin) as w_ext in Σ_B about the EE,
    as six floats (force [N], torque [N·m]).

    f_B = R_BS f_S,    τ_E = R_BS τ_S + (p_S − p_E) × f_B
    """
    # On floats: numpy's matmul costs more than the 3×3 products for arrays this small.
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = kin.R_base_sensor.tolist()
    sfx, sfy, sfz, stx, sty, stz = np.asarray(wrench_sensor, dtype=float).reshape(6).tolist()
    fx = r00 * sfx + r01 * sfy + r02 * sfz
    fy = r10 * sfx + r11 * sfy + r12 * sfz
    fz = r20 * sfx + r21 * sfy + r22 * sfz
    psx, psy, psz = kin.p_sensor_base_m.tolist()
    pex, pey, pez = kin.p_ee_base_m.tolist()
    dx, dy, dz = psx - pex, psy - pey, psz - pez
    return (
        fx,
        fy,
        fz,
        r00 * stx + r01 * sty + r02 * stz + dy * fz - dz * fy,
        r10 * stx + r11 * sty + r12 * stz + dz * fx - dx * fz,
        r20 * stx + r21 * sty + r22 * stz + dx * fy - dy * fx,
    )


def controller_step(
    kin: ArmState, wrench_sensor: Array, gains: ControllerGains
) -> tuple[RobotCommand, StepDiagnostics]:
    """One controller step (module docstring): arm joint rates and base velocity.

    ``kin`` comes from :meth:`ArmKinematics.update` at the measured q; ``wrench_sensor`` is the
    FT reading (force [N], torque [N·m]) in Σ_S about the sensor origin, shape (6,).
    """
    g = gains
    _, _, q3, _, q5, _ = kin.q_rad.tolist()
    w_ext = wrench_sensor_to_base_floats(kin, wrench_sensor)
    fx, fy, fz, tqx, tqy, tqz = w_ext
    ux, uy, uz = kin.p_ee_arm_m.tolist()

    # Zones (§3.1) and the trailer-hitch projection to the base (Eq. 7, corrected).
    mode, r_m, beta = zone_of(ux, uy, g.r_inner_m, g.r_outer_m)
    if g.fixed_base:
        mode = MODE_UR  # no base: no spring, no projection, zero base command
    cb, sb = math.cos(beta), math.sin(beta)
    f_r, f_mir, tau_mir = project_to_base(fx, fy, cb, sb, mode, g.anchor_x_m, g.anchor_y_m)
    base_v = f_mir * g.inv_b_base_x  # [m/s]   Eq. 6, lower row
    base_w = tau_mir * g.inv_b_base_theta  # [rad/s]

    # Virtual spring (Eq. 10).
    fsx, fsy = spring_force(mode, r_m, cb, sb, g.r_inner_m, g.r_outer_m, g.k_pull_n_m, g.k_push_n_m)

    # Elbow guard (Eq. 11–12, corrected).
    profile = GUARD_PROFILES[g.guard_profile]
    if g.elbow_guard:
        fex, fey, fez, elbow_on = elbow_guard_force(
            q3, ux, uy, uz, g.t_elbow_rad, g.k_elbow_n_rad, profile
        )
    else:
        fex = fey = fez = 0.0
        elbow_on = False

    # Wrist guard (Eq. 13–21, corrected).
    jac = kin.jac_ee_base
    if g.wrist_guard:
        tau5, wrist_on = wrist_guard_torque(
            q5, g.t_wrist_lo_rad, g.t_wrist_hi_rad, g.k_wrist_nm_rad, profile
        )
    else:
        tau5, wrist_on = 0.0, False
    if wrist_on:
        w5 = wrist_guard_wrench(tau5, jac, g.b_v, g.b_w)
    else:
        w5 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    # Shoulder guard (teachapp extension, not in the paper): horizontal, along e_ρ.
    shoulder = kin.shoulder_m
    if g.shoulder_guard:
        p56 = kin.p56_base_m
        fhx, fhy, fhz, shoulder_on = shoulder_guard_force(
            shoulder,
            float(p56[0]),
            float(p56[1]),
            g.anchor_x_m,
            g.anchor_y_m,
            g.t_shoulder_m,
            g.k_shoulder_n_m,
            profile,
        )
    else:
        fhx = fhy = fhz = 0.0
        shoulder_on = False

    # Total feedback (Eq. 9) and the EE twist (Eq. 6) with rotation compensation (Eq. 8).
    fbx = fsx + fex + w5[0] + fhx
    fby = fsy + fey + w5[1] + fhy
    fbz = fez + w5[2] + fhz
    wx, wy, wz = fx + fbx, fy + fby, fz + fbz
    tx = tqx + w5[3]
    ty = tqy + w5[4]
    tz = tqz + w5[5]
    vx, vy = wx * g.inv_b_v[0], wy * g.inv_b_v[1]
    omega_z = tz * g.inv_b_w[2]
    if g.rotation_compensation and base_w != 0.0:
        pex, pey, _ = kin.p_ee_base_m.tolist()
        vcx, vcy = compensation_velocity(base_w, pex, pey)
        vx -= vcx
        vy -= vcy
        if g.orientation_compensation:
            omega_z -= base_w
    twist = np.array([vx, vy, wz * g.inv_b_v[2], tx * g.inv_b_w[0], ty * g.inv_b_w[1], omega_z])

    # Joint rates: q̇ = J⁻¹ ẋ_ur (the paper) or DLS (explicit option).
    qd, singular = joint_rates(jac, twist, g.use_dls, g.dls_damping_sq)

    # Singularity measures (§2.2).
    s3, s5 = math.sin(q3), math.sin(q5)
    if g.det_j_closed_form:
        det_j = det_j_of_factors(g.a2_m, g.a3_m, s3, s5, shoulder)
    else:
        det_j = float(np.linalg.det(jac))

    command = RobotCommand(qd, base_v, base_w)  # q̇ [rad/s], v [m/s], ω [rad/s]
    # One allocation for w_ext and the five feedback wrenches (rows are independent views); a
    # flat list converts faster than nested ones, and np.fromiter of floats faster than
    # np.array (no dtype discovery per element).
    flat = [
        *w_ext,
        *(fsx, fsy, 0.0, 0.0, 0.0, 0.0),
        *(fex, fey, fez, 0.0, 0.0, 0.0),
        *w5[:6],
        *(fhx, fhy, fhz, 0.0, 0.0, 0.0),
        *(fbx, fby, fbz, w5[3], w5[4], w5[5]),
    ]
    wrenches = np.fromiter(flat, float, len(flat)).reshape(6, 6)
    # Positional (a call with keywords builds a dict of them first): the field order.
    diag = StepDiagnostics(
        mode,  # mode
        r_m,  # r_m
        beta,  # beta_rad
        f_r,  # f_radial_n
        f_mir,  # f_mir_n
        tau_mir,  # tau_mir_nm
        wrenches[0],  # wrench_ext_base
        wrenches[1],  # wrench_spring_base
        wrenches[2],  # wrench_elbow_base
        wrenches[3],  # wrench_wrist_base
        wrenches[4],  # wrench_shoulder_base
        wrenches[5],  # wrench_feedback_base
        twist,  # twist_ee_base
        elbow_on,  # elbow_guard_active
        wrist_on,  # wrist_guard_active
        shoulder_on,  # shoulder_guard_active
        tau5,  # tau_wrist_nm
        w5[6],  # qd5_wrist_rad_s
        abs(s3),  # elbow
        abs(s5),  # wrist
        shoulder,  # shoulder_m
        det_j,  # det_j
        singular,  # jacobian_singular
    )
    return command, diag


class Controller:
    """The controller with its own kinematics: ``step(q, wrench_sensor)`` does both.

    Not thread-safe (one :class:`ArmKinematics` workspace); one per control thread.
    """

    def __init__(self, desc: RobotDescription, params: ControllerParams) -> None:
        self.desc = desc
        self.kinematics = ArmKinematics(desc)
        self.params = params
        self.gains = ControllerGains.from_params(params, desc)
        self.last_state: ArmState | None = None

    def set_params(self, params: ControllerParams) -> None:
        """Use new (validated) parameters from the next step on."""
        self.params = params
        self.gains = ControllerGains.from_params(params, self.desc)

    def step(self, q_rad: Array, wrench_sensor: Array) -> tuple[RobotCommand, StepDiagnostics]:
        """Kinematics at ``q_rad`` [rad] then :func:`controller_step`."""
        kin = self.kinematics.update(q_rad)
        self.last_state = kin
        return controller_step(kin, wrench_sensor, self.gains)
