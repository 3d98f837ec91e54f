"""Running the waypoint program on a robot backend (the simulator) and recording it.

Data flow::

    recording ─► waypoints (minus removed ones) ─► plan_program ─► q_ref(t), base_ref(t)
                                                                        │
    each period:  read_state ─► tracking law ─► send_command ─► TickRecord ─► DemoRecorder

Tracking law per period dt (k: this tick, k+1: the next):

- arm:  q̇ = (q_ref,k+1 − q_ref,k) / dt + K_q (q_ref,k − q),  clipped to 0.98 · q̇_max
  (feedforward is the exact increment of the reference; K_q = 10 1/s corrects what is left);
- base (unicycle tracking, Kanayama et al. 1990, heading term not scaled by v_ref so the
  final turn converges at rest): with the pose error (e_x, e_y, e_θ) in the base frame,
  v = v_ref cos e_θ + k_x e_x,  ω = ω_ref + v_ref k_y e_y + k_θ sin e_θ.

At the end of each waypoint's dwell the measured state is compared with the waypoint and
written as a waypoint of the new recording.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
from pydantic import BaseModel

from teachapp.control.params import R_INNER_DEFAULT_M, R_OUTER_DEFAULT_M, zone_radii_m
from teachapp.errors import InvalidInputError, RobotError
from teachapp.geometry.rotation import matrix_about_z, quat_xyzw_from_matrix
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription, T_base_arm
from teachapp.kinematics.singularity import det_j_closed_form
from teachapp.program.trajectory import ProgramLimits, ProgramPlan, plan_program, wrap_angle
from teachapp.recording.records import EventLevel, EventRecord, TickRecord, WaypointRecord
from teachapp.robot.backend import RobotBackend, RobotCommand

K_Q_PER_S = 10.0  # [1/s] joint position feedback gain
K_X_PER_S = 5.0  # [1/s] base along-track gain
K_Y_PER_M2 = 4.0  # [1/m²] base cross-track gain (times v_ref)
K_THETA_PER_S = 3.0  # [1/s] base heading gain
SPEED_CLIP = 0.98  # command at most this fraction of a joint's speed limit
SETTLE_S = 1.0  # [s] extra time at the end for the last waypoint to settle


@dataclass
class WaypointArrival:
    """The measured state at the end of a waypoint's dwell, against the waypoint."""

    index: int
    label: str
    joint_error_rad: float
    """max_j |q_j − q_wp,j| [rad]."""
    tcp_error_m: float
    """|p_tcp − p_tcp,wp| in the arm base frame [m] (the waypoint's recorded TCP position)."""
    base_position_error_m: float
    base_heading_error_rad: float
    """|θ − θ_wp| modulo 2π [rad]."""


@dataclass
class ExecutionReport:
    recording: Path | None
    duration_s: float
    ticks: int
    arrivals: list[WaypointArrival] = field(default_factory=list)

    @property
    def max_joint_error_rad(self) -> float:
        return max((a.joint_error_rad for a in self.arrivals), default=0.0)

    @property
    def max_tcp_error_m(self) -> float:
        return max((a.tcp_error_m for a in self.arrivals), default=0.0)

    @property
    def max_base_error_m(self) -> float:
        return max((a.base_position_error_m for a in self.arrivals), default=0.0)

    @property
    def max_heading_error_rad(self) -> float:
        return max((a.base_heading_error_rad for a in self.arrivals), default=0.0)

    def summary(self) -> str:
        where = f" → {self.recording}" if self.recording else ""
        return (
            f"executed {len(self.arrivals)} waypoints in {self.duration_s:.2f} s{where}; worst "
            f"arrival: joints {self.max_joint_error_rad:.2e} rad, "
            f"TCP {self.max_tcp_error_m * 1e3:.3f} mm, "
            f"base {self.max_base_error_m * 1e3:.3f} mm / {self.max_heading_error_rad:.2e} rad"
        )


class _Tracker:
    """Turns the plan into commands and the measured state into TickRecords."""

    def __init__(
        self,
        desc: RobotDescription,
        plan: ProgramPlan,
        dt_s: float,
        r_inner_m: float,
        r_outer_m: float,
    ) -> None:
        self.desc = desc
        self.plan = plan
        self.dt_s = dt_s
        self.kin = ArmKinematics(desc)
        self.qd_clip = SPEED_CLIP * np.asarray(desc.arm.qd_max_rad_s)
        T = T_base_arm(desc.mount)
        self.R_base_arm = np.array(T.rotation)
        self.o_m_base = np.array(T.translation)
        self.r_inner_m, self.r_outer_m = r_inner_m, r_outer_m

    def command(
        self, t_s: float, q: np.ndarray, base: np.ndarray
    ) -> tuple[np.ndarray, float, float]:
        q_ref, b_ref = self.plan.reference(t_s)
        q_next, b_next = self.plan.reference(t_s + self.dt_s)
        qd = (q_next - q_ref) / self.dt_s + K_Q_PER_S * (q_ref - q)
        qd = np.clip(qd, -self.qd_clip, self.qd_clip)
        # Base feedforward from the reference increment (exact for pure turns and drives).
        heading = float(b_ref[2])
        v_ref = (
            math.cos(heading) * (b_next[0] - b_ref[0]) + math.sin(heading) * (b_next[1] - b_ref[1])
        ) / self.dt_s
        w_ref = (float(b_next[2]) - heading) / self.dt_s
        x, y, th = (float(v) for v in base)
        dx, dy = float(b_ref[0]) - x, float(b_ref[1]) - y
        e_x = math.cos(th) * dx + math.sin(th) * dy
        e_y = -math.sin(th) * dx + math.cos(th) * dy
        e_th = wrap_angle(heading - th)
        v = v_ref * math.cos(e_th) + K_X_PER_S * e_x
        w = w_ref + v_ref * K_Y_PER_M2 * e_y + K_THETA_PER_S * math.sin(e_th)
        return qd, v, w

    def tcp_arm(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """TCP position [m] and rotation vector [rad] in the arm base frame Σ_M."""
        state = self.kin.update(np.asarray(q, float))
        p = self.R_base_arm.T @ (state.p_ee_base_m - self.o_m_base)
        rotvec = np.array(pin.log3(self.R_base_arm.T @ state.R_base_ee))
        return p, rotvec

    def tick_record(
        self,
        t_ns: int,
        q: np.ndarray,
        qd: np.ndarray,
        qd_cmd: np.ndarray,
        base: np.ndarray,
        twist: np.ndarray,
        stop: bool,
    ) -> TickRecord:
        state = self.kin.update(np.asarray(q, float))
        x, y, th = (float(v) for v in base)
        c, s = math.cos(th), math.sin(th)
        pe = state.p_ee_base_m
        R_world = matrix_about_z(th) @ state.R_base_ee
        u = state.p_ee_arm_m
        r = math.hypot(float(u[0]), float(u[1]))
        mode = "pull" if r > self.r_outer_m else "push" if r < self.r_inner_m else "ur"
        return TickRecord(
            t_ns=t_ns,
            q_rad=np.array(q, float),
            qd_rad_s=np.array(qd, float),
            qd_cmd_rad_s=np.array(qd_cmd, float),
            base_pose_world=np.array(base, float),
            base_twist_base=np.array(twist, float),
            tcp_position_world_m=np.array(
                [x + c * pe[0] - s * pe[1], y + s * pe[0] + c * pe[1], pe[2]]
            ),
            tcp_quat_world_xyzw=np.array(quat_xyzw_from_matrix(R_world.tolist())),
            mode=mode,
            r_m=r,
            beta_rad=math.atan2(float(u[1]), float(u[0])),
            elbow=state.elbow,
            wrist=state.wrist,
            shoulder_m=state.shoulder_m,
            det_j=det_j_closed_form(self.desc.arm, q),
            protective_stop=stop,
        )


def run_program(
    backend: RobotBackend,
    desc: RobotDescription,
    waypoints: Sequence[WaypointRecord],
    *,
    limits: ProgramLimits | None = None,
    sink: object | None = None,
    r_inner_m: float = R_INNER_DEFAULT_M,
    r_outer_m: float = R_OUTER_DEFAULT_M,
    progress: Callable[[str], None] | None = None,
) -> ExecutionReport:
    """Drive ``backend`` (connected, at the start pose) through ``waypoints``; log to ``sink``.

    ``sink`` is a TickSink (e.g. a DemoRecorder) or None. Raises :class:`RobotError` if the
    robot raises a protective stop, :class:`InvalidInputError` for an unplannable program.
    """
    if not waypoints:
        raise InvalidInputError("the recording has no waypoints: there is no program to execute")
    limits = limits or ProgramLimits.for_arm(desc.arm)
    state = backend.read_state()
    plan = plan_program(
        desc.arm,
        state.q_rad,
        state.base_pose_world,
        [w.q_rad for w in waypoints],
        [w.base_pose_world for w in waypoints],
        limits,
    )
    dt = backend.period_s
    tracker = _Tracker(desc, plan, dt, r_inner_m, r_outer_m)
    t0_ns = state.t_ns
    arrivals_due = [(seg.t_end_s, i) for i, seg in enumerate(plan.segments)]
    arrivals_due[-1] = (arrivals_due[-1][0] + SETTLE_S, arrivals_due[-1][1])
    report = ExecutionReport(recording=None, duration_s=arrivals_due[-1][0], ticks=0)
    emit = getattr(sink, "log_event", None)
    log_tick = getattr(sink, "log_tick", None)
    log_wp = getattr(sink, "log_waypoint", None)
    if emit:
        emit(
            EventRecord(
                t0_ns,
                EventLevel.INFO,
                "program",
                f"program started: {len(waypoints)} waypoints, {plan.duration_s:.2f} s planned",
            )
        )
    next_arrival = 0
    n_ticks = math.ceil(arrivals_due[-1][0] / dt) + 1
    last_report = 0.0
    for k in range(n_ticks):
        state = backend.read_state()
        t_s = (state.t_ns - t0_ns) * 1e-9
        if state.protective_stop:
            raise RobotError(
                f"protective stop while executing the program at t = {t_s:.3f} s: "
                f"{state.stop_reason or 'raised by the robot'}"
            )
        while next_arrival < len(arrivals_due) and t_s >= arrivals_due[next_arrival][0] - 0.5 * dt:
            wp = waypoints[arrivals_due[next_arrival][1]]
            report.arrivals.append(_arrival(tracker, wp, state.q_rad, state.base_pose_world))
            if log_wp:
                p, rv = tracker.tcp_arm(state.q_rad)
                log_wp(
                    WaypointRecord(
                        len(report.arrivals) - 1,
                        wp.label,
                        state.t_ns,
                        np.array(state.q_rad, float),
                        p,
                        rv,
                        np.array(state.base_pose_world, float),
                    )
                )
            if emit:
                a = report.arrivals[-1]
                emit(
                    EventRecord(
                        state.t_ns,
                        EventLevel.INFO,
                        "waypoint",
                        f"waypoint {wp.index} reached: joints {a.joint_error_rad:.1e} rad, "
                        f"TCP {a.tcp_error_m * 1e3:.3f} mm",
                    )
                )
            next_arrival += 1
        if next_arrival >= len(arrivals_due):
            break
        qd, v, w = tracker.command(t_s, state.q_rad, state.base_pose_world)
        applied = backend.send_command(RobotCommand(qd_rad_s=qd, base_v_m_s=v, base_omega_rad_s=w))
        if log_tick:
            log_tick(
                tracker.tick_record(
                    state.t_ns,
                    state.q_rad,
                    applied.qd_rad_s,
                    qd,
                    state.base_pose_world,
                    np.array([applied.base_v_m_s, applied.base_omega_rad_s]),
                    state.protective_stop,
                )
            )
        report.ticks = k + 1
        if progress and t_s - last_report >= 5.0:
            last_report = t_s
            progress(f"  t = {t_s:6.1f} s of {report.duration_s:.1f} s")
    if emit:
        emit(EventRecord(backend.read_state().t_ns, EventLevel.INFO, "program", "program finished"))
    return report


def _arrival(
    tracker: _Tracker, wp: WaypointRecord, q: np.ndarray, base: np.ndarray
) -> WaypointArrival:
    p, _ = tracker.tcp_arm(q)
    return WaypointArrival(
        index=wp.index,
        label=wp.label,
        joint_error_rad=float(np.max(np.abs(np.asarray(q) - np.asarray(wp.q_rad)))),
        tcp_error_m=float(np.linalg.norm(p - np.asarray(wp.tcp_position_arm_m))),
        base_position_error_m=float(
            np.hypot(base[0] - wp.base_pose_world[0], base[1] - wp.base_pose_world[1])
        ),
        base_heading_error_rad=abs(wrap_angle(float(base[2]) - float(wp.base_pose_world[2]))),
    )


def _params_model(params: dict[str, object]) -> BaseModel | None:
    """The recording's controller parameters as a model again (None if they do not validate)."""
    try:
        from teachapp.control.params import ControllerParams

        return ControllerParams.model_validate(params)
    except (ImportError, ValueError):
        return None


def execute_recording(
    recording: Path,
    *,
    out: Path | None = None,
    speed_scale: float = 1.0,
    progress: Callable[[str], None] | None = None,
) -> ExecutionReport:
    """Load ``recording``, run its waypoint program on the simulator from the recording's start
    pose, and record it to ``out`` (default ``NAME-replay.mcap``, a fresh name)."""
    from teachapp.recording.paths import safe_recording_path
    from teachapp.recording.reader import load_recording
    from teachapp.recording.writer import DemoRecorder
    from teachapp.robot.sim import SimulatedChimera

    recording = Path(recording)
    if progress:
        progress(f"loading {recording} …")
    rec = load_recording(recording)
    desc = rec.description()
    waypoints = rec.standing_waypoints()
    if not waypoints:
        raise InvalidInputError(f"{recording} has no waypoints: there is no program to execute")
    start = rec.ticks[0] if rec.ticks else None
    q0 = start.q_rad if start is not None else waypoints[0].q_rad
    b0 = start.base_pose_world if start is not None else waypoints[0].base_pose_world
    sim = SimulatedChimera(desc, q0_rad=np.array(q0, float), base_pose0_world=np.array(b0, float))
    sim.connect()
    params = rec.params_dict()
    r_i, r_o = zone_radii_m(params)
    if out is None:
        stem = recording.name.removesuffix(".part").removesuffix(".mcap")
        out = safe_recording_path(recording.parent, f"{stem}-replay")
    limits = ProgramLimits.for_arm(desc.arm, speed_scale=speed_scale)
    session = rec.metadata.get("teachapp.session", {})
    recorder = DemoRecorder.create(
        out,
        description=desc,
        params=_params_model(params),
        task=session.get("task", ""),
        note=f"replay --execute of {recording.name}",
        metadata={"replay_of": recording.name, "speed_scale": repr(speed_scale)},
        blocking=True,  # the simulation runs faster than real time: never drop a tick
    )
    try:
        if progress:
            progress(f"executing {len(waypoints)} waypoints on the simulator …")
        report = run_program(
            sim,
            desc,
            waypoints,
            limits=limits,
            sink=recorder,
            r_inner_m=r_i,
            r_outer_m=r_o,
            progress=progress,
        )
    finally:
        path = recorder.close()
    report.recording = path
    return report
