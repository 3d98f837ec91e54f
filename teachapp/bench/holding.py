"""Do the guards hold? Closed-loop runs of a steady pull on the elbow and a twist on the wrist.

Each run is the real stack at 500 Hz: ``SimulatedChimera`` ← operator wrench, ``ControlLoop``
with the ``SafetySupervisor``, the controller with the chosen guard profile. The zones are
opened wide (r_i = 0.05 m, r_o = 5 m: UR-Mode everywhere, the base never moves), so an elbow
pull along e_OE keeps its line relative to the arm base and the equilibria have closed forms
(:mod:`teachapp.control.barrier`):

- elbow, pull F along e_OE (from the arm base through the EE): the guard force is along −e_OE,
  so it balances F − dead band directly: |q3|* = t3 − F'/k3 (linear), d_min + k W²/(k W + F')
  (barrier);
- wrist, torque T about the current joint-5 axis: it drags q5 toward 0 (and the rest of the arm
  along; no closed form).

- shoulder, push F toward axis 1 (horizontal) with no inner circle: not through the controller
  (which has no shoulder guard yet) but through the same admittance ẋ = B_v⁻¹ (f_op + f̃_S),
  q̇ = J⁻¹ ẋ and the supervisor's limiter, Euler at 500 Hz: |S|* = t_S − F/k_S (linear),
  d_min + k W²/(k W + F) (barrier).

Used by ``teachapp bench safety`` (the table in ``docs/safety.md``) and the tests.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from teachapp.control.barrier import (
    SHOULDER_GAIN_N_M,
    SHOULDER_THRESHOLD_M,
    shoulder_guard_force,
)
from teachapp.control.params import ControllerParams, GuardProfileName
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription
from teachapp.kinematics.singularity import singular_angle_offset_rad
from teachapp.robot.sim import SimulatedChimera, start_pose_behind
from teachapp.runtime.loop import ControlLoop
from teachapp.safety.config import SafetyConfig
from teachapp.safety.limits import CommandLimiter
from teachapp.safety.supervisor import SafetySupervisor

Array = NDArray[np.float64]

ONSET_S = 0.1
"""The operator starts pulling at this time [s]."""


class ConstantWrench:
    """A wrench fixed in Σ_W [N, N·m], applied from ONSET_S on."""

    def __init__(self, wrench_world: Array) -> None:
        self.w = np.asarray(wrench_world, dtype=float)

    def wrench_world(self, t_s: float, p_tcp_world_m: Array, R_world_tcp: Array) -> Array:
        return self.w if t_s > ONSET_S else np.zeros(6)


class Joint5Twist:
    """A torque ``torque_nm`` [N·m] about the current joint-5 axis (twists q5 up, toward 0 from
    the default −1), applied from ONSET_S on. Reads the joints through ``read_state``."""

    def __init__(self, sim: SimulatedChimera, desc: RobotDescription, torque_nm: float) -> None:
        self.sim, self.kin, self.torque = sim, ArmKinematics(desc), torque_nm

    def wrench_world(self, t_s: float, p_tcp_world_m: Array, R_world_tcp: Array) -> Array:
        if t_s <= ONSET_S:
            return np.zeros(6)
        state = self.sim.read_state()
        z5 = self.kin.update(state.q_rad).jac_ee_base[3:, 4]
        th = float(state.base_pose_world[2])
        c, s = math.cos(th), math.sin(th)
        z5_world = np.array([c * z5[0] - s * z5[1], s * z5[0] + c * z5[1], z5[2]])
        return np.concatenate((np.zeros(3), self.torque * z5_world))


@dataclass
class HoldResult:
    distance: Array
    """Distance of the joint (q3 or q5) from its nearest singularity kπ per tick [rad]."""
    protective_stop: bool
    stop_reason: str
    base_moved_m: float

    @property
    def min_distance(self) -> float:
        return float(self.distance.min())

    @property
    def final_distance(self) -> float:
        return float(self.distance[-1])


def _loop(
    desc: RobotDescription, sim: SimulatedChimera, profile: GuardProfileName, safety: SafetyConfig
) -> ControlLoop:
    params = ControllerParams(r_inner_m=0.05, r_outer_m=5.0, guard_profile=profile)
    loop = ControlLoop(desc, params, sim, supervisor=SafetySupervisor(desc, safety, sim.period_s))
    loop.start()
    return loop


def _run(desc, sim, loop, seconds: float, joint: int) -> HoldResult:
    dist = []
    stopped = False
    for _ in range(round(seconds / sim.period_s)):
        tick = loop.tick()
        q = float(tick.q_rad[joint])
        dist.append(abs(singular_angle_offset_rad(q)))
        if tick.protective_stop:
            stopped = True
            break
    state = sim.read_state()
    return HoldResult(
        np.array(dist),
        stopped,
        state.stop_reason,
        float(np.linalg.norm(state.base_pose_world[:2])),
    )


def elbow_pull(
    profile: GuardProfileName,
    force_n: float,
    seconds: float = 10.0,
    safety: SafetyConfig | None = None,
) -> HoldResult:
    """Pull the EE with ``force_n`` [N] along e_OE from the start pose (module docstring)."""
    desc = RobotDescription.named()
    q0 = start_pose_behind(desc)
    e_oe = ArmKinematics(desc).update(q0).p_ee_arm_m.copy()
    e_oe /= np.linalg.norm(e_oe)
    sim = SimulatedChimera(desc, q0_rad=q0)
    sim.set_operator(ConstantWrench(np.concatenate((force_n * e_oe, np.zeros(3)))))
    return _run(desc, sim, _loop(desc, sim, profile, safety or SafetyConfig()), seconds, 2)


def wrist_twist(
    profile: GuardProfileName,
    torque_nm: float,
    seconds: float = 10.0,
    safety: SafetyConfig | None = None,
) -> HoldResult:
    """Twist about the joint-5 axis with ``torque_nm`` [N·m] from q5 = −1 rad."""
    desc = RobotDescription.named()
    sim = SimulatedChimera(desc, q0_rad=start_pose_behind(desc, q5_rad=-1.0))
    sim.set_operator(Joint5Twist(sim, desc, torque_nm))
    return _run(desc, sim, _loop(desc, sim, profile, safety or SafetyConfig()), seconds, 4)


def shoulder_push(
    profile: Callable[[float, float, float], float],
    force_n: float,
    seconds: float = 10.0,
    *,
    t_shoulder_m: float = SHOULDER_THRESHOLD_M,
    k_shoulder_n_m: float = SHOULDER_GAIN_N_M,
    b_v_n_s_m: float = 40.0,
) -> tuple[float, float]:
    """(min |S|, final |S|) [m] of the shoulder push of the module docstring."""
    desc = RobotDescription.named()
    kin = ArmKinematics(desc)
    q = start_pose_behind(desc)
    o_m = np.array(desc.mount.anchor_base_m)
    dt = 0.002  # [s]
    limiter = CommandLimiter(desc.arm, SafetyConfig(shoulder_keepout_m=0.0), dt)
    s_min = math.inf
    for _ in range(round(seconds / dt)):
        st = kin.update(q)
        inward = -st.p_ee_arm_m.copy()
        inward[2] = 0.0
        f = force_n * inward / np.linalg.norm(inward)
        fx, fy, fz, _ = shoulder_guard_force(
            st.shoulder_m,
            float(st.p56_base_m[0]),
            float(st.p56_base_m[1]),
            float(o_m[0]),
            float(o_m[1]),
            t_shoulder_m,
            k_shoulder_n_m,
            profile,
        )
        twist = np.array([f[0] + fx, f[1] + fy, f[2] + fz, 0.0, 0.0, 0.0]) / b_v_n_s_m
        qd = np.linalg.solve(st.jac_ee_base.copy(), twist)
        s_min = min(s_min, abs(st.shoulder_m))
        out = limiter.limit([*qd.tolist(), 0.0, 0.0], q.tolist())
        q = q + np.array(out[:6]) * dt
    return float(s_min), abs(kin.update(q).shoulder_m)
