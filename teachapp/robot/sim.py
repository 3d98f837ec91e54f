"""The simulated CHIMERA: a UR arm on a differential-drive base, integrated at a fixed rate.

Usage::

    from teachapp.robot.sim import SimulatedChimera, start_pose_behind
    from teachapp.robot.operator import SpringHand

    desc = RobotDescription.named("chimera-ur10")
    sim = SimulatedChimera(desc, q0_rad=start_pose_behind(desc))   # 500 Hz by default
    sim.set_operator(SpringHand())          # the operator's hand (see teachapp.robot.operator)
    sim.connect()
    state = sim.read_state()                # FT reading in Σ_S about the sensor origin
    applied = sim.send_command(command)     # applies limits, integrates ONE period
    if state.protective_stop: sim.reset_protective_stop()

One :meth:`send_command` holds the command for one period (like a UR ``speedj`` cycle) and
advances the simulated clock by ``period_s``; the next :meth:`read_state` is the state at the
end of that period. A real backend has the same calls; only its clock runs by itself.

Behaviour a user notices, like the real controllers:

- UR joint speed limits (:attr:`ArmModel.qd_max_rad_s`): a commanded joint speed over its limit
  raises a **protective stop** (motion halts, the command is not applied).
- A pose at a singularity (|sin q3|, |sin q5| or |S| below :class:`SimConfig` thresholds while
  approaching it) raises a protective stop too. So does a non-finite command.
- A protective stop latches: every command is ignored (applied = zero) until
  :meth:`reset_protective_stop`. ``RobotState.protective_stop`` / ``stop_reason`` report it.
- Joint position limits: a joint stops at its limit (the applied speed is cut so it never
  passes it).
- The base (MiR-like) clamps its speed to ``base_v_max_m_s`` and turn rate to
  ``base_omega_max_rad_s``.
- The FT sensor reports the operator's wrench at the EE in the sensor frame Σ_S, torque about
  the sensor origin, one sample per period with an increasing sequence number.
- A gripper (:meth:`set_gripper`) and an optional part (:class:`SimPart`): closing within
  ``grasp_radius_m`` of the part picks it up; from then on the sensor also reads the part's
  weight (:mod:`teachapp.kinematics.payload`), so a controller that does not account for it
  sinks; opening puts the part down where it is. Digital outputs are stored
  (:attr:`digital_outputs`).

Integration per period dt: q ← q + q̇ dt; the unicycle base exactly along its arc::

    ẋ_W = v cos θ,  ẏ_W = v sin θ,  θ̇ = ω   (v, ω constant over dt)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import truediv

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from teachapp.errors import InvalidInputError, RobotError
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription
from teachapp.kinematics.payload import STANDARD_GRAVITY_M_S2
from teachapp.kinematics.singularity import shoulder_metric_of_m
from teachapp.robot.backend import RobotBackend, RobotCommand, RobotState
from teachapp.robot.operator import NoHand, OperatorModel

Array = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class SimConfig:
    """Limits and sensor model of the simulator."""

    rate_hz: float = 500.0
    """Control / integration rate [Hz] (UR e-series: 500)."""
    elbow_stop: float = 0.01
    """Protective stop when |sin q3| falls below this while decreasing [-]."""
    wrist_stop: float = 0.01
    """Protective stop when |sin q5| falls below this while decreasing [-]."""
    shoulder_stop_m: float = 0.005
    """Protective stop when |S| falls below this while decreasing [m]."""
    base_v_max_m_s: float = 1.1
    """Base forward speed limit [m/s] (MiR200: 1.1 m/s)."""
    base_omega_max_rad_s: float = 1.0
    """Base turn-rate limit [rad/s]."""
    sensor_noise_n: float = 0.0
    """Standard deviation of the FT force noise [N] (torque: a tenth of it, in N·m)."""
    sensor_bias_sensor: tuple[float, float, float, float, float, float] = (0.0,) * 6
    """Constant FT bias in Σ_S [N, N·m]."""
    seed: int = 0
    """Seed of the sensor noise."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and 1.0 <= self.rate_hz <= 10_000.0):
            raise InvalidInputError(f"rate_hz must be in [1, 10000] Hz, got {self.rate_hz}")


@dataclass(frozen=True, slots=True)
class SimPart:
    """A part on the floor of the simulated cell, for the gripper to pick up."""

    mass_kg: float = 2.0
    """Its mass [kg]: its weight is on the sensor while the gripper holds it."""
    position_world_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Where its grasp point is, in Σ_W [m]."""
    grasp_radius_m: float = 0.08
    """The gripper closes on it when the TCP is this close [m]."""

    def __post_init__(self) -> None:
        values = (self.mass_kg, self.grasp_radius_m, *self.position_world_m)
        if not all(math.isfinite(v) for v in values) or self.mass_kg < 0.0:
            raise InvalidInputError("a part needs a finite mass ≥ 0 [kg] and a finite position")


def start_pose_behind(
    desc: RobotDescription,
    q2_rad: float = -1.9,
    q3_rad: float = 1.9,
    q4_rad: float = -1.57,
    q5_rad: float = -1.57,
    q6_rad: float = 0.0,
) -> Array:
    """q with q1 chosen so the EE sits on the base's x axis behind the arm base (β = π).

    The default is the start pose of ``CONTROL_SPEC.md`` §4: (q1, −1.9, 1.9, −1.57, −1.57, 0),
    r ≈ 0.52 m on chimera-ur10 (UR-Mode).
    """
    kin = ArmKinematics(desc)
    q = np.array([0.0, q2_rad, q3_rad, q4_rad, q5_rad, q6_rad])
    for _ in range(3):  # q1 rotates the EE about the vertical axis 1 (mount yaw included)
        u = kin.update(q).p_ee_arm_m
        q[0] = math.remainder(q[0] + math.pi - math.atan2(u[1], u[0]), 2.0 * math.pi)
    return q


class SimulatedChimera(RobotBackend):
    """A :class:`RobotBackend` that integrates the arm and the base (module docstring)."""

    def __init__(
        self,
        desc: RobotDescription,
        *,
        q0_rad: Array | None = None,
        base_pose0_world: Array | None = None,
        config: SimConfig | None = None,
        operator: OperatorModel | None = None,
        part: SimPart | None = None,
    ) -> None:
        self.desc = desc
        self.part = part
        self.digital_outputs: dict[tuple[str, int], bool] = {}
        """(target 'tool'|'cabinet', index) → value of every output set."""
        self.config = config or SimConfig()
        self._dt_s = 1.0 / self.config.rate_hz
        self._dt_ns = round(1e9 / self.config.rate_hz)
        self._kin = ArmKinematics(desc)  # the sim's own workspace (not the controller's)
        self._model, self._data = self._kin.model, self._kin.data
        self._tcp_id, self._sensor_id = self._kin.tcp_id, self._kin.sensor_id
        self._q_min = np.array(desc.arm.q_min_rad)
        self._q_max = np.array(desc.arm.q_max_rad)
        self._q_min_list = [float(v) for v in desc.arm.q_min_rad]
        self._q_max_list = [float(v) for v in desc.arm.q_max_rad]
        self._qd_max_list = [float(v) for v in desc.arm.qd_max_rad_s]
        self._a2_a3_d5_m = (desc.arm.a2, desc.arm.a3, desc.arm.d5)  # plain floats for S
        self._rng: np.random.Generator | None = None  # made at the first noisy sample
        self._bias = np.array(self.config.sensor_bias_sensor, dtype=float)
        self._has_bias = bool(np.any(self._bias != 0.0))
        self.operator: OperatorModel = operator or NoHand()
        self._connected = False
        q0 = start_pose_behind(desc) if q0_rad is None else q0_rad
        self.reset(q0, base_pose0_world)

    # --- set-up -------------------------------------------------------------------------------
    def reset(self, q_rad: Array, base_pose_world: Array | None = None) -> None:
        """Put the robot at ``q_rad`` [rad] and base pose (x, y, θ) [m, m, rad], at rest, t = 0."""
        q = np.array(q_rad, dtype=float).reshape(6)
        if not np.all(np.isfinite(q)):
            raise InvalidInputError("q_rad must be six finite joint angles [rad]")
        if np.any(q < self._q_min) or np.any(q > self._q_max):
            raise InvalidInputError("q_rad is outside the joint position limits of the arm model")
        self._q = q
        self._q_list = q.tolist()
        self._qd = np.zeros(6)
        pose = np.zeros(3) if base_pose_world is None else np.array(base_pose_world, dtype=float)
        x, y, th = pose.reshape(3).tolist()
        self._base_pose_world = (x, y, th)  # (x [m], y [m], θ [rad]); floats: fewer arrays
        self._base_twist_base = (0.0, 0.0)  # (v [m/s], ω [rad/s])
        self._t_ns = 0
        self._stop = False
        self._stop_reason = ""
        self._seq = 0
        self._gripper_closed = False
        self._holding = False
        self._part_position_world = (
            np.array(self.part.position_world_m, float) if self.part is not None else None
        )
        self._metrics = self._singularity_metrics()
        self._sample_sensor()

    def set_operator(self, operator: OperatorModel | None) -> None:
        """Who applies the wrench at the EE (None: nobody); the sensor reads it from the next
        period on. Safe to call from another thread (one attribute assignment)."""
        self.operator = operator or NoHand()

    @property
    def t_s(self) -> float:
        """Simulated time [s]."""
        return self._t_ns * 1e-9

    # --- RobotBackend -------------------------------------------------------------------------
    def connect(self) -> None:
        self._connected = True

    def disconnect(self) -> None:
        self._connected = False

    @property
    def period_s(self) -> float:
        return self._dt_s

    def read_state(self) -> RobotState:
        self._require_connected()
        # Positional (a call with keywords builds a dict of them first): the field order.
        return RobotState(
            self._t_ns,  # t_ns
            self._q.copy(),  # q_rad
            self._qd.copy(),  # qd_rad_s
            np.array(self._base_pose_world),  # base_pose_world
            np.array(self._base_twist_base),  # base_twist_base
            self._wrench_sensor.copy(),  # wrench_sensor
            self._seq,  # wrench_seq
            self._stop,  # protective_stop
            self._stop_reason,  # stop_reason
            gripper_closed=self._gripper_closed,
        )

    def set_gripper(self, closed: bool) -> None:
        """Close or open the simulated gripper (instantly); a close near the part grasps it."""
        self._require_connected()
        closed = bool(closed)
        if closed and not self._gripper_closed and self._part_position_world is not None:
            gap = float(np.linalg.norm(self._p_tcp_world - self._part_position_world))
            self._holding = self.part is not None and gap <= self.part.grasp_radius_m
        if not closed and self._holding:
            self._part_position_world = self._p_tcp_world.copy()  # put down where it is
            self._holding = False
        self._gripper_closed = closed  # the sensor reads the change from the next period on

    @property
    def holding_part(self) -> bool:
        """The gripper holds the part."""
        return self._holding

    def part_position_world(self) -> Array | None:
        """Where the part is in Σ_W [m] (at the TCP while held); None without a part."""
        if self._part_position_world is None:
            return None
        return self._p_tcp_world.copy() if self._holding else self._part_position_world.copy()

    def set_digital_output(self, target: str, index: int, value: bool) -> None:
        """Store an output value (the simulator has nothing wired to it)."""
        if target not in ("tool", "cabinet"):
            raise InvalidInputError(f"output target must be 'tool' or 'cabinet', not {target!r}")
        self.digital_outputs[(target, int(index))] = bool(value)

    def send_command(self, command: RobotCommand) -> RobotCommand:
        self._require_connected()
        qd_list: list[float] = np.asarray(command.qd_rad_s, dtype=float).reshape(6).tolist()
        v, w = float(command.base_v_m_s), float(command.base_omega_rad_s)
        if not self._stop:
            if not math.isfinite(sum(qd_list) + v + w):  # NaN/inf anywhere poisons the sum
                self._raise_stop("non-finite velocity command")
            else:
                # |q̇_i| / q̇_max,i with map (fewer interpreter steps than a comprehension).
                worst = max(map(truediv, map(abs, qd_list), self._qd_max_list))
                if worst > 1.0:  # rare: which joint (the last of equal ratios, like max((r, i)))
                    ratios = [abs(x) / m for x, m in zip(qd_list, self._qd_max_list, strict=True)]
                    k = 5 - ratios[::-1].index(worst)
                    self._raise_stop(
                        f"joint {k + 1} speed {abs(qd_list[k]):.2f} rad/s over its limit "
                        f"{self._qd_max_list[k]:.2f} rad/s"
                    )
        if self._stop:
            applied = RobotCommand.zero()
            qd_list = [0.0] * 6
        else:
            dt = self._dt_s
            # Joint position limits: never pass a limit.
            q, q_min, q_max = self._q_list, self._q_min_list, self._q_max_list
            for i in range(6):
                q_next = q[i] + qd_list[i] * dt
                if q_next > q_max[i]:
                    qd_list[i] = (q_max[i] - q[i]) / dt
                elif q_next < q_min[i]:
                    qd_list[i] = (q_min[i] - q[i]) / dt
            # Clamp v and ω to their limits (conditionals: the same values as min(max(·)), NaN
            # cannot reach here, without four calls).
            v_max, w_max = self.config.base_v_max_m_s, self.config.base_omega_max_rad_s
            v = v_max if v > v_max else -v_max if v < -v_max else v
            w = w_max if w > w_max else -w_max if w < -w_max else w
            applied = RobotCommand(np.array(qd_list), v, w)  # q̇ [rad/s], v [m/s], ω [rad/s]
        self._integrate(applied, qd_list)
        return applied

    def stop(self) -> None:
        """Operator stop: arm and base at rest now; the next command moves them again."""
        self._qd = np.zeros(6)
        self._base_twist_base = (0.0, 0.0)

    def reset_protective_stop(self) -> None:
        self._stop = False
        self._stop_reason = ""

    # --- simulation ---------------------------------------------------------------------------
    def tcp_pose_world(self) -> tuple[Array, Array]:
        """(p_tcp [m], R_world_tcp) in Σ_W at the current state."""
        return self._p_tcp_world.copy(), self._R_world_tcp.copy()

    def _require_connected(self) -> None:
        if not self._connected:
            raise RobotError("the simulated robot is not connected; call connect() first")

    def _raise_stop(self, reason: str) -> None:
        self._stop = True
        self._stop_reason = reason

    def _integrate(self, applied: RobotCommand, qd_list: list[float]) -> None:
        """One period with ``applied`` held; ``qd_list`` is ``applied.qd_rad_s`` as floats."""
        dt = self._dt_s
        self._qd = applied.qd_rad_s
        # q ← q + q̇ dt on floats (the same IEEE operations as on the arrays, fewer calls).
        self._q_list = [q + qd * dt for q, qd in zip(self._q_list, qd_list, strict=True)]
        self._q = np.array(self._q_list)
        v, w = applied.base_v_m_s, applied.base_omega_rad_s
        x, y, th = self._base_pose_world
        if abs(w) > 1e-9:
            th1 = th + w * dt
            x += v / w * (math.sin(th1) - math.sin(th))
            y -= v / w * (math.cos(th1) - math.cos(th))
        else:
            th1 = th + w * dt
            x += v * dt * math.cos(th + 0.5 * w * dt)
            y += v * dt * math.sin(th + 0.5 * w * dt)
        self._base_pose_world = (x, y, th1)
        self._base_twist_base = (v, w)
        self._t_ns += self._dt_ns
        # Singularity watch: stop when a measure falls below its threshold while approaching.
        metrics = self._singularity_metrics()
        if not self._stop:
            cfg = self.config
            limits = (cfg.elbow_stop, cfg.wrist_stop, cfg.shoulder_stop_m)
            e, wr, sh = metrics
            if e < limits[0] or wr < limits[1] or sh < limits[2]:  # rare: name the first one
                names = ("elbow (|sin q3|)", "wrist (|sin q5|)", "shoulder (|S| [m])")
                before_all = self._metrics
                for name, now, before, lim in zip(names, metrics, before_all, limits, strict=True):
                    if now < lim and now < before:
                        self._raise_stop(f"singularity: {name} = {now:.4f} below {lim}")
                        self._qd = np.zeros(6)
                        self._base_twist_base = (0.0, 0.0)
                        break
        self._metrics = metrics
        self._sample_sensor()

    def _singularity_metrics(self) -> tuple[float, float, float]:
        q = self._q_list
        a2, a3, d5 = self._a2_a3_d5_m
        s = shoulder_metric_of_m(a2, a3, d5, q[1], q[2], q[3])
        return abs(math.sin(q[2])), abs(math.sin(q[4])), abs(s)

    def _sample_sensor(self) -> None:
        """The operator's wrench at the EE as the FT sensor reports it (Σ_S, about its origin).

        f_B = R_WBᵀ f_W,  τ_B = R_WBᵀ τ_W (about the EE)
        f_S = R_BSᵀ f_B,  τ_S = R_BSᵀ (τ_B + (p_E − p_S) × f_B)
        """
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, self._q)
        # The two frames only (the products of framesForwardKinematics, without indexing
        # data.oMf); `.homogeneous` is one accessor call per frame; its rows as floats.
        (r00, r01, r02, ex), (r10, r11, r12, ey), (r20, r21, r22, ez), _ = pin.updateFramePlacement(
            model, data, self._tcp_id
        ).homogeneous.tolist()
        (s00, s01, s02, sx), (s10, s11, s12, sy), (s20, s21, s22, sz), _ = pin.updateFramePlacement(
            model, data, self._sensor_id
        ).homogeneous.tolist()
        x_b, y_b, th = self._base_pose_world
        c, s = math.cos(th), math.sin(th)
        self._p_tcp_world = np.array([x_b + c * ex - s * ey, y_b + s * ex + c * ey, ez])
        self._R_world_tcp = np.array(  # R_WB · R_BE, R_WB a rotation about z by θ (flat: faster)
            [
                *(c * r00 - s * r10, c * r01 - s * r11, c * r02 - s * r12),
                *(s * r00 + c * r10, s * r01 + c * r11, s * r02 + c * r12),
                *(r20, r21, r22),
            ]
        ).reshape(3, 3)
        w_world = np.asarray(
            self.operator.wrench_world(self._t_ns * 1e-9, self._p_tcp_world, self._R_world_tcp),
            dtype=float,
        )
        wx, wy, wz, tx, ty, tz = w_world.reshape(6).tolist()
        if self._holding and self.part is not None:  # its weight, at the TCP
            wz -= self.part.mass_kg * STANDARD_GRAVITY_M_S2
        # Into Σ_B (rotation about z by −θ), then the moment about the sensor origin:
        # τ_S = τ_E + (p_E − p_S) × f.
        fx, fy = c * wx + s * wy, -s * wx + c * wy
        taux, tauy = c * tx + s * ty, -s * tx + c * ty
        dx, dy, dz = ex - sx, ey - sy, ez - sz
        mx, my, mz = taux + dy * wz - dz * fy, tauy + dz * fx - dx * wz, tz + dx * fy - dy * fx
        # Into Σ_S: R_BSᵀ f and R_BSᵀ τ.
        wrench = np.array(
            [
                s00 * fx + s10 * fy + s20 * wz,
                s01 * fx + s11 * fy + s21 * wz,
                s02 * fx + s12 * fy + s22 * wz,
                s00 * mx + s10 * my + s20 * mz,
                s01 * mx + s11 * my + s21 * mz,
                s02 * mx + s12 * my + s22 * mz,
            ]
        )
        if self._has_bias:
            wrench += self._bias
        if self.config.sensor_noise_n > 0.0:
            sigma = self.config.sensor_noise_n
            if self._rng is None:  # numpy.random costs ≈ 16 ms to import: only when needed
                self._rng = np.random.default_rng(self.config.seed)
            wrench += self._rng.normal(0.0, 1.0, 6) * np.array([sigma] * 3 + [0.1 * sigma] * 3)
        self._wrench_sensor = wrench
        self._seq += 1
