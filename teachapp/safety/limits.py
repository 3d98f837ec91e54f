"""Command limits: joint and base speed, acceleration and joint position, all direction-keeping.

The command of one tick is one vector u = (q̇1..q̇6 [rad/s], ẋ [m/s], θ̇ [rad/s]) ∈ R^8. The EE
moves in Σ_W with a twist that is *linear* in u (arm Jacobian times q̇, plus the base's motion,
and the controller's rotation compensation ẋ_c of Eq. 8 ties q̇ to θ̇). So the arm and the base
are limited together: every limit below multiplies the whole u (or the whole change of u) by one
factor in [0, 1]. The EE then moves more slowly but along the direction the operator asked for;
clipping joints (or the base) one by one would bend that direction, and a bent direction near a
person is a surprise.

Per tick, with limits ū (speeds), a (accelerations), dt the control period:

1. speed:        s_v = min(1, min_k ū_k / |u_k|, v̄ / |v_tcp|, ω̄ / |ω_tcp|)   u ← s_v u
                 (the TCP's twist in the world frame, arm and base together, is linear in u:
                 :func:`tcp_twist_base`; given the arm's Jacobian, else only the box)
2. position:     for each arm joint moving toward its limit, d = distance left to
                 [q_min + m, q_max − m],
                 v_allowed = min(a (√(dt²/4 + 2 d / a) − dt/2), d / dt)
                 s_p = min(1, min_k v_allowed,k / |u_k|)                u ← s_p u
                 (the same braking law on the singularity keep-outs: the distances of q3
                 and q5 from the nearest multiple of π and |S|, :func:`singularity_scale`)
3. acceleration: Δ = u − u_prev,  κ = min(1, min_k a_k dt / |Δ_k|),  u ← u_prev + κ Δ
4. position and TCP speed again (hard), on the rate-limited command (braking may need it;
   u_prev was within the TCP speed limit at the last tick's q, not necessarily at this one).

The first term is the speed from which the joint stops within d when it slows by a·dt each tick
(v²/(2a) + v dt/2 = d, the discrete form of √(2 a d)), so the limit is reached with zero
velocity at about the acceleration limit; d / dt makes sure one tick of Euler integration cannot
cross it.
Steps 1–3 keep u within the speed box (a convex set contains u_prev + κ Δ when it contains
u_prev and u). A zero command (halt) therefore ramps down at the acceleration limits, every
component reaching zero in the same tick; a *fault* stops at once instead
(:meth:`CommandLimiter.stop_now`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from teachapp.control.admittance import compensation_velocity
from teachapp.errors import InvalidInputError
from teachapp.kinematics.arm_models import ArmModel
from teachapp.kinematics.singularity import shoulder_metric_gradient, singular_angle_offset_rad
from teachapp.safety.config import SafetyConfig

Array = NDArray[np.float64]

N_CMD = 8
"""Length of the command vector u = (q̇1..q̇6, ẋ, θ̇)."""


def speed_scale(u: Sequence[float], u_max: Sequence[float]) -> float:
    """The largest s ∈ (0, 1] with |s u_k| ≤ ū_k for every k (1 when u is within limits)."""
    ratio = 0.0
    for x, x_max in zip(u, u_max, strict=True):
        r = abs(x) / x_max
        if r > ratio:
            ratio = r
    return 1.0 if ratio <= 1.0 else 1.0 / ratio


def tcp_twist_base(
    jac_ee_base: Sequence[Sequence[float]], p_ee_base_m: Sequence[float], u: Sequence[float]
) -> tuple[float, float, float, float, float, float]:
    """The TCP's twist (v [m/s], ω [rad/s]) in Σ_B of the command u = (q̇, ẋ, θ̇), the base's
    motion included; its norms are those in Σ_W (a rotation keeps lengths).

    v_tcp = J_v q̇ + ẋ x̂_B + θ̇ ẑ × p_ee   (the last term is Eq. 8's v_c, ``compensation_velocity``)
    ω_tcp = J_ω q̇ + θ̇ ẑ

    ``jac_ee_base`` is J ∈ R^{6×6} of the TCP point in Σ_B (linear rows first), ``p_ee_base_m``
    the TCP in Σ_B [m] relative to the base centre (the origin of Σ_B).
    """
    tw = [0.0] * 6
    for i in range(6):
        row = jac_ee_base[i]
        acc = 0.0
        for k in range(6):
            acc += row[k] * u[k]
        tw[i] = acc
    vc_x, vc_y = compensation_velocity(u[7], p_ee_base_m[0], p_ee_base_m[1])
    return (tw[0] + u[6] + vc_x, tw[1] + vc_y, tw[2], tw[3], tw[4], tw[5] + u[7])


def tcp_speed_scale(
    jac_ee_base: Sequence[Sequence[float]],
    p_ee_base_m: Sequence[float],
    u: Sequence[float],
    v_max_m_s: float,
    w_max_rad_s: float,
) -> float:
    """The largest s ∈ (0, 1] with |s v_tcp| ≤ v̄ and |s ω_tcp| ≤ ω̄ (:func:`tcp_twist_base`)."""
    vx, vy, vz, wx, wy, wz = tcp_twist_base(jac_ee_base, p_ee_base_m, u)
    ratio = max(
        math.sqrt(vx * vx + vy * vy + vz * vz) / v_max_m_s,
        math.sqrt(wx * wx + wy * wy + wz * wz) / w_max_rad_s,
    )
    return 1.0 if ratio <= 1.0 else 1.0 / ratio


def braking_speed(distance: float, accel: float, period_s: float) -> float:
    """The fastest approach [unit/s] that can still stop within ``distance`` [unit ≥ 0].

    min(a (√(dt²/4 + 2 d / a) − dt/2), d / dt): slowing by a·dt per tick covers
    v²/(2a) + v·dt/2 = d (the discrete √(2 a d)); one Euler step never passes d.
    """
    if distance <= 0.0:
        return 0.0
    half_dt = 0.5 * period_s
    return min(
        accel * (math.sqrt(half_dt * half_dt + 2.0 * distance / accel) - half_dt),
        distance / period_s,
    )


def approach_scale(distance: float, approach_rate: float, accel: float, period_s: float) -> float:
    """The largest s ∈ [0, 1] with s · approach_rate ≤ braking_speed(distance) (1 if moving away).

    ``approach_rate`` > 0 means the distance is shrinking.
    """
    if approach_rate <= 0.0:
        return 1.0
    allowed = braking_speed(distance, accel, period_s)
    return 1.0 if approach_rate <= allowed else allowed / approach_rate


def position_scale(
    qd_rad_s: Sequence[float],
    q_rad: Sequence[float],
    q_lo_rad: Sequence[float],
    q_hi_rad: Sequence[float],
    accel_rad_s2: Sequence[float],
    period_s: float,
) -> float:
    """The largest s ∈ [0, 1] so that no joint moves toward its limit faster than it may.

    v_allowed = :func:`braking_speed` of the distance d ≥ 0 left to the limit it moves toward
    (0 when already at or beyond it: then only motion away is allowed). Only the first six
    entries of ``qd_rad_s`` (the arm joints) are read.
    """
    s = 1.0
    for k in range(6):
        v = qd_rad_s[k]
        if v > 0.0:
            d = q_hi_rad[k] - q_rad[k]
        elif v < 0.0:
            d = q_rad[k] - q_lo_rad[k]
            v = -v
        else:
            continue
        a = accel_rad_s2[k]
        # v ≤ braking_speed(d)  ⟺  v² + v a dt ≤ 2 a d  and  v dt ≤ d  (no square root needed)
        if v * v + v * a * period_s <= 2.0 * a * d and v * period_s <= d:
            continue
        s = min(s, approach_scale(d, v, a, period_s))
    return s


Constraint = tuple[float, float, tuple[tuple[int, float], ...]]
"""(distance d ≥ 0 left [rad or m], deceleration a, approach rate coefficients ((k, c_k), …)):
the distance shrinks at the rate Σ c_k u_k."""


def singularity_keepouts(
    q_rad: Sequence[float], arm: ArmModel, config: SafetyConfig
) -> list[Constraint]:
    """The singularity keep-outs at ``q_rad`` as approach constraints (``CONTROL_SPEC.md`` §2.2).

    - elbow:    |r3| ≥ ``elbow_keepout_rad``,  r3 = q3 − nearest kπ (approach rate −sign(r3) q̇3)
    - wrist:    |r5| ≥ ``wrist_keepout_rad``,  r5 = q5 − nearest kπ (approach rate −sign(r5) q̇5)
    - shoulder: |S| ≥ ``shoulder_keepout_m``                      (approach rate −sign(S) ∇S · q̇)

    q3 and q5 are singular at every multiple of π (stretched and folded elbow; wrist axes 4 and
    6 parallel), :func:`~teachapp.kinematics.singularity.singular_angle_offset_rad`; S and ∇S
    are :func:`~teachapp.kinematics.singularity.shoulder_metric_gradient`. A keep-out of 0 is
    off.
    """
    out: list[Constraint] = []
    if config.elbow_keepout_rad > 0.0:
        r3 = singular_angle_offset_rad(q_rad[2])
        sign = -1.0 if r3 >= 0.0 else 1.0
        out.append(
            (abs(r3) - config.elbow_keepout_rad, config.joint_accel_max_rad_s2[2], ((2, sign),))
        )
    if config.wrist_keepout_rad > 0.0:
        r5 = singular_angle_offset_rad(q_rad[4])
        sign = -1.0 if r5 >= 0.0 else 1.0
        out.append(
            (abs(r5) - config.wrist_keepout_rad, config.joint_accel_max_rad_s2[4], ((4, sign),))
        )
    if config.shoulder_keepout_m > 0.0:
        a2, a3, d5 = arm.a_m[1], arm.a_m[2], arm.d_m[4]
        shoulder, ds2, ds3, ds4 = shoulder_metric_gradient(a2, a3, d5, q_rad[1], q_rad[2], q_rad[3])
        sign = -1.0 if shoulder >= 0.0 else 1.0
        out.append(
            (
                abs(shoulder) - config.shoulder_keepout_m,
                config.shoulder_accel_m_s2,
                ((1, sign * ds2), (2, sign * ds3), (3, sign * ds4)),
            )
        )
    return out


def constraints_scale(
    constraints: Sequence[Constraint], u: Sequence[float], period_s: float
) -> float:
    """The largest s ∈ [0, 1] so that s·u approaches no constraint faster than it may brake."""
    s = 1.0
    for distance, accel, coeffs in constraints:
        rate = 0.0
        for k, c in coeffs:
            rate += c * u[k]
        if rate > 0.0:
            s = min(s, approach_scale(distance, rate, accel, period_s))
    return s


def singularity_scale(
    qd_rad_s: Sequence[float],
    q_rad: Sequence[float],
    arm: ArmModel,
    config: SafetyConfig,
    period_s: float,
) -> float:
    """The largest s ∈ [0, 1] so that the arm brakes before its singularity keep-outs
    (:func:`singularity_keepouts`), each approached no faster than :func:`braking_speed`.

    This is the supervisor's last line before the robot's own stop; the controller's guards
    (:mod:`teachapp.control.barrier`) are the first.
    """
    return constraints_scale(singularity_keepouts(q_rad, arm, config), qd_rad_s, period_s)


def rate_limit(
    u_prev: Sequence[float], u_target: Sequence[float], step_max: Sequence[float]
) -> list[float]:
    """u_prev + κ (u_target − u_prev), κ the largest in (0, 1] with |κ Δ_k| ≤ step_max_k.

    The change keeps its direction (one κ for all components).
    """
    delta = [t - p for t, p in zip(u_target, u_prev, strict=True)]
    ratio = 0.0
    for d, d_max in zip(delta, step_max, strict=True):
        r = abs(d) / d_max
        if r > ratio:
            ratio = r
    kappa = 1.0 if ratio <= 1.0 else 1.0 / ratio
    return [p + kappa * d for p, d in zip(u_prev, delta, strict=True)]


class CommandLimiter:
    """Stateful limiter of the 8-vector command (it remembers the last command it let out).

    ``limit(u, q_rad)`` applies steps 1–4 of the module docstring and returns the limited u as a
    new list. It works on Python floats: at this size they are several times cheaper than numpy.
    """

    def __init__(self, arm: ArmModel, config: SafetyConfig, period_s: float) -> None:
        self.period_s = float(period_s)
        self.arm = arm
        self.config = config
        self.u_max: list[float] = [
            *(config.joint_speed_fraction * v for v in arm.qd_max_rad_s),
            config.base_speed_max_m_s,
            config.base_turn_rate_max_rad_s,
        ]  # [rad/s ×6, m/s, rad/s]
        self.accel_max: list[float] = [
            *config.joint_accel_max_rad_s2,
            config.base_accel_max_m_s2,
            config.base_turn_accel_max_rad_s2,
        ]  # [rad/s² ×6, m/s², rad/s²]
        self.step_max = [a * self.period_s for a in self.accel_max]  # largest change per tick
        margin = config.joint_position_margin_rad
        self.q_lo_rad = [q + margin for q in arm.q_min_rad]
        self.q_hi_rad = [q - margin for q in arm.q_max_rad]
        if any(lo >= hi for lo, hi in zip(self.q_lo_rad, self.q_hi_rad, strict=True)):
            raise InvalidInputError(
                f"joint_position_margin_rad = {margin} leaves no room between the joint limits "
                "of the arm model; use a smaller margin"
            )
        self.u_prev: list[float] = [0.0] * N_CMD
        self.last_speed_scale = 1.0
        """Step 1's factor of the last tick (1 = no scaling) [-], for diagnostics."""
        self.last_position_scale = 1.0
        """The smaller of steps 2 and 4's factors of the last tick [-]."""

    def limit(
        self,
        u: Sequence[float],
        q_rad: Sequence[float],
        tcp: tuple[Array, Array] | None = None,
    ) -> list[float]:
        """Steps 1–4 on ``u`` (8 finite numbers) at joint positions ``q_rad`` (6) [rad].

        ``tcp`` = (J ∈ R^{6×6} of the TCP in Σ_B, p_ee in Σ_B [m]) at ``q_rad``
        (:class:`~teachapp.kinematics.mobile_manipulator.ArmState`'s ``jac_ee_base`` and
        ``p_ee_base_m``) adds the TCP speed limits; None: the joint and base box only."""
        keepouts = singularity_keepouts(q_rad, self.arm, self.config)  # once per tick
        jac = p_ee = None
        if tcp is not None:
            jac, p_ee = tcp[0].tolist(), tcp[1].tolist()
        s_v = speed_scale(u, self.u_max)
        if jac is not None and p_ee is not None:
            s_v = min(s_v, self._tcp_scale(jac, p_ee, u))
        target = [x * s_v for x in u]
        s_p = self._position_scale(target, q_rad, keepouts)
        if s_p < 1.0:
            target = [x * s_p for x in target]
        out = rate_limit(self.u_prev, target, self.step_max)
        s_hard = self._position_scale(out, q_rad, keepouts)
        if jac is not None and p_ee is not None:
            s_hard = min(s_hard, self._tcp_scale(jac, p_ee, out))
        if s_hard < 1.0:
            out = [x * s_hard for x in out]
        self.u_prev = out
        self.last_speed_scale = s_v
        self.last_position_scale = min(s_p, s_hard)
        return out

    def _tcp_scale(
        self, jac: Sequence[Sequence[float]], p_ee: Sequence[float], u: Sequence[float]
    ) -> float:
        cfg = self.config
        return tcp_speed_scale(jac, p_ee, u, cfg.tcp_speed_max_m_s, cfg.tcp_angular_speed_max_rad_s)

    def _position_scale(
        self, u: Sequence[float], q_rad: Sequence[float], keepouts: Sequence[Constraint]
    ) -> float:
        s = position_scale(u, q_rad, self.q_lo_rad, self.q_hi_rad, self.accel_max, self.period_s)
        return min(s, constraints_scale(keepouts, u, self.period_s))

    def robot_stopped_meanwhile(self, measured: Sequence[float]) -> bool:
        """True when the last command asked for motion but the robot reports (almost) none.

        ``measured`` = (q̇1..q̇6, ẋ, θ̇) as the robot reports it. Someone stopped the robot
        (an operator stop, the robot's own limits): ramping down from the old command would set
        it moving again, so the caller restarts from rest. "Almost none": below a tenth of the
        commanded speed (each relative to its limit), for commands above 5 % of the limits.
        """
        prev = max(abs(x) / m for x, m in zip(self.u_prev, self.u_max, strict=True))
        if prev <= 0.05:
            return False
        now = max(abs(x) / m for x, m in zip(measured, self.u_max, strict=True))
        return now < 0.1 * prev

    def stop_now(self) -> None:
        """Forget the last command: the next one starts from rest (after a fault or a stop)."""
        self.u_prev = [0.0] * N_CMD
        self.last_speed_scale = 1.0
        self.last_position_scale = 1.0

    reset = stop_now
