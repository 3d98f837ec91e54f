"""Running a program on a robot backend: one executor for ``teachapp run``, ``replay --execute``
and the page.

:class:`ProgramRun` is steppable: the caller owns the clock and calls :meth:`ProgramRun.tick`
once per control period (the CLI in a loop, the page from its control loop)::

    run = ProgramRun(program, backend, RunOptions(speed=0.25, single_step=True), sink=recorder)
    run.start()                              # validates; announces the slow move to the first pose
    while run.status not in FINISHED_STATES:
        run.tick()                           # read_state → reference → tracking law → send_command
        for event in run.take_events(): ...  # STEP_STARTED, BASE_REACHED, ARRIVED (+ arrival), …
        if run.status is RunStatus.WAITING_FOR_STEP: run.next_step()   # single-step: a key
    run.stop()                               # Space: halt now (the run cannot resume)
    run.set_speed(0.5)                       # override from the next move on

Each step becomes phases, built when the previous one ends (from the state actually reached)::

    move:       [base: turn–drive–turn to the step's base pose, the arm held]   (if it moved)
                  └► re-base: the arm target recomputed for the base pose reached (a real base
                     stops a few cm off); beyond RunOptions.base_tolerance_m / _rad: FAILED
                [arm: joint line (movej) or TCP line (movel), trapezoid in time]
                [settle RunOptions.dwell_s, then the arrival error is measured: ARRIVED]
    gripper:    backend.set_gripper, then GripperConfig.settle_s
    wait:       hold for the step's seconds
    set_output: backend.set_digital_output

Speeds: a joint move's leading joint runs at ``speed × step.speed`` [rad/s] with
``speed × step.acceleration`` [rad/s²], capped at 0.98 of each joint's limit; a linear move's
TCP at ``speed × step.speed`` [m/s] and ``speed × step.acceleration`` [m/s²] (slower if a
joint would pass its limit). The first move runs at ``first_move_scale`` of that. Every move is
a stop point: blends are executed by a UR running the exported URScript, not by this executor.

Tracking law per period dt (reference r(t) of the current phase). The phase's clock t runs at
the rate the robot is let move: each period it advances by dt times the fraction of the last
command that the backend applied (:func:`progress_fraction`; behind the safety supervisor the
limiter scales a command down, e.g. to the TCP speed limit; at least MIN_PROGRESS; not at
all while the robot's enabling input is released), so the
reference does not run ahead of the robot and a move's arrival is measured where the robot has
really got to the move's end:

- arm: q̇ = (q_ref(t+dt) − q_ref(t)) / dt + K_q (q_ref(t) − q), clipped to 0.98 q̇_max;
- base (Kanayama et al. 1990, heading term not scaled by v_ref so a final turn converges at
  rest): with the pose error (e_x, e_y, e_θ) in the base frame,
  v = v_ref cos e_θ + k_x e_x,  ω = ω_ref + v_ref k_y e_y + k_θ sin e_θ.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from teachapp.control.params import R_INNER_DEFAULT_M, R_OUTER_DEFAULT_M, ControllerParams
from teachapp.errors import InvalidInputError, RobotError
from teachapp.geometry.rotation import (
    matrix_about_z,
    matrix_from_quat_xyzw,
    quat_xyzw_from_matrix,
)
from teachapp.kinematics.mobile_manipulator import ArmKinematics, T_base_arm
from teachapp.kinematics.singularity import det_j_closed_form
from teachapp.program.linear import linear_path, solve_pose
from teachapp.program.model import (
    GripperStep,
    MoveStep,
    Program,
    SetOutputStep,
    WaitStep,
)
from teachapp.program.profiles import Trapezoid
from teachapp.program.trajectory import (
    DEFAULT_BASE_ACCEL_M_S2,
    DEFAULT_BASE_SPEED_M_S,
    DEFAULT_BASE_TURN_ACCEL_RAD_S2,
    DEFAULT_BASE_TURN_RAD_S,
    ProgramLimits,
    base_moves,
    base_phases,
    base_pose_along,
    wrap_angle,
)
from teachapp.program.validate import Finding, require_valid
from teachapp.recording.records import (
    NO_ACTION,
    ActionKind,
    EventLevel,
    EventRecord,
    TickRecord,
    TickSink,
    WaypointAction,
    WaypointRecord,
)
from teachapp.robot.backend import RobotBackend, RobotCommand, RobotState

Array = NDArray[np.float64]

K_Q_PER_S = 10.0  # [1/s] joint position feedback gain
K_X_PER_S = 5.0  # [1/s] base along-track gain
K_Y_PER_M2 = 4.0  # [1/m²] base cross-track gain (times v_ref)
K_THETA_PER_S = 3.0  # [1/s] base heading gain
SPEED_CLIP = 0.98  # command at most this fraction of a joint's speed limit
FIRST_MOVE_SCALE = 0.25  # [-] the move to the first pose runs at this fraction
DWELL_S = 0.5  # [s] settle at each move before its arrival is measured
BASE_TOLERANCE_M = 0.05  # [m] a base further than this from its target stops the run
BASE_HEADING_TOLERANCE_RAD = 0.05  # [rad]
REBASE_EPS = 1e-6  # [m] and [rad]: a base this close needs no re-based arm target
ARRIVAL_JOINT_TOL_RAD = 0.01  # [rad] the arrival tolerance `run` reports against
ARRIVAL_TCP_TOL_M = 0.002  # [m]
MIN_PROGRESS = 0.1  # [-] the phase clock's slowest rate while anything of a command is applied


class RunStatus(StrEnum):
    READY = "ready"
    RUNNING = "running"
    WAITING_FOR_STEP = "waiting_for_step"
    """Single-step mode: the previous step is done; :meth:`ProgramRun.next_step` continues."""
    STOPPED = "stopped"
    """Stopped by the caller (Space)."""
    FINISHED = "finished"
    FAILED = "failed"
    """A protective stop, a base outside its tolerance or an unreachable target: see events."""


FINISHED_STATES = frozenset({RunStatus.STOPPED, RunStatus.FINISHED, RunStatus.FAILED})


class RunEventKind(StrEnum):
    STARTED = "started"
    STEP_STARTED = "step_started"
    BASE_REACHED = "base_reached"
    ARRIVED = "arrived"
    ACTION = "action"
    WAITING = "waiting"
    SPEED = "speed"
    STOPPED = "stopped"
    FINISHED = "finished"
    FAILED = "failed"


@dataclass(frozen=True)
class StepArrival:
    """The measured state at the end of a move, against its target."""

    step_index: int
    label: str
    t_ns: int
    joint_error_rad: float
    """max_j |q_j − q_target,j| [rad] (the target re-based on the base pose reached)."""
    tcp_error_m: float
    """|p_tcp − p_tcp,taught| in Σ_W [m] (the taught TCP at the taught base pose)."""
    base_position_error_m: float
    """|(x, y) − (x, y)_taught| [m]."""
    base_heading_error_rad: float
    """|θ − θ_taught| modulo 2π [rad]."""

    def within(
        self, joint_tol_rad: float = ARRIVAL_JOINT_TOL_RAD, tcp_tol_m: float = ARRIVAL_TCP_TOL_M
    ) -> bool:
        return self.joint_error_rad <= joint_tol_rad and self.tcp_error_m <= tcp_tol_m


@dataclass(frozen=True)
class RunEvent:
    """Something the run did (the page shows it; a recording gets it as an event)."""

    kind: RunEventKind
    t_ns: int
    step_index: int | None
    text: str
    arrival: StepArrival | None = None


@dataclass(frozen=True)
class RunOptions:
    """How a program is run."""

    speed: float = 1.0
    """Fraction (0, 1] of each step's own speed and acceleration."""
    single_step: bool = False
    """Wait for :meth:`ProgramRun.next_step` after every step."""
    first_move_scale: float = FIRST_MOVE_SCALE
    """The move to the first pose at this fraction of the (overridden) speed."""
    dwell_s: float = DWELL_S
    base_tolerance_m: float = BASE_TOLERANCE_M
    base_heading_tolerance_rad: float = BASE_HEADING_TOLERANCE_RAD
    base_speed_m_s: float = DEFAULT_BASE_SPEED_M_S
    base_accel_m_s2: float = DEFAULT_BASE_ACCEL_M_S2
    base_turn_rad_s: float = DEFAULT_BASE_TURN_RAD_S
    base_turn_accel_rad_s2: float = DEFAULT_BASE_TURN_ACCEL_RAD_S2

    def __post_init__(self) -> None:
        check_speed(self.speed)
        if not (math.isfinite(self.first_move_scale) and 0.0 < self.first_move_scale <= 1.0):
            raise InvalidInputError(
                f"first_move_scale must be in (0, 1], not {self.first_move_scale}"
            )


def check_speed(speed: float) -> float:
    if not (math.isfinite(speed) and 0.0 < speed <= 1.0):
        raise InvalidInputError(f"--speed must be in (0, 1], not {speed}")
    return float(speed)


@dataclass
class _Phase:
    """A time-parametrised reference of one part of a step."""

    duration_s: float
    reference: Callable[[float], tuple[Array, Array]]
    """t [s] since the phase began → (q_ref [rad], base_ref (x, y, θ))."""
    step_index: int | None
    label: str = ""
    open_ended: bool = False
    """Runs until the caller continues (single-step wait)."""


def _hold(q: Array, base: Array, duration_s: float, index: int | None, label: str) -> _Phase:
    q, base = q.copy(), base.copy()
    return _Phase(duration_s, lambda _t: (q, base), index, label)


@dataclass
class _Tracking:
    """The tracking law (module docstring) and the TickRecords of a run."""

    program: Program
    dt_s: float
    kin: ArmKinematics
    r_inner_m: float = R_INNER_DEFAULT_M
    r_outer_m: float = R_OUTER_DEFAULT_M
    qd_clip: Array = field(init=False)

    def __post_init__(self) -> None:
        self.qd_clip = SPEED_CLIP * np.asarray(self.program.robot.arm.qd_max_rad_s)

    def command(self, phase: _Phase, t_s: float, q: Array, base: Array) -> RobotCommand:
        q_ref, b_ref = phase.reference(t_s)
        q_next, b_next = phase.reference(t_s + self.dt_s)
        qd = (q_next - q_ref) / self.dt_s + K_Q_PER_S * (q_ref - q)
        qd = np.clip(qd, -self.qd_clip, self.qd_clip)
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
        return RobotCommand(qd_rad_s=qd, base_v_m_s=v, base_omega_rad_s=w)

    def tick_record(self, state: RobotState, qd_cmd: Array, applied: RobotCommand) -> TickRecord:
        arm_state = self.kin.update(np.asarray(state.q_rad, float))
        x, y, th = (float(v) for v in state.base_pose_world)
        c, s = math.cos(th), math.sin(th)
        pe = arm_state.p_ee_base_m
        R_world = matrix_about_z(th) @ arm_state.R_base_ee
        u = arm_state.p_ee_arm_m
        r = math.hypot(float(u[0]), float(u[1]))
        mode = "pull" if r > self.r_outer_m else "push" if r < self.r_inner_m else "ur"
        return TickRecord(
            t_ns=state.t_ns,
            q_rad=np.array(state.q_rad, float),
            qd_rad_s=np.array(applied.qd_rad_s, float),
            qd_cmd_rad_s=np.array(qd_cmd, float),
            base_pose_world=np.array(state.base_pose_world, float),
            base_twist_base=np.array([applied.base_v_m_s, applied.base_omega_rad_s]),
            tcp_position_world_m=np.array(
                [x + c * pe[0] - s * pe[1], y + s * pe[0] + c * pe[1], pe[2]]
            ),
            tcp_quat_world_xyzw=np.array(quat_xyzw_from_matrix(R_world.tolist())),
            mode=mode,
            r_m=r,
            beta_rad=math.atan2(float(u[1]), float(u[0])),
            elbow=arm_state.elbow,
            wrist=arm_state.wrist,
            shoulder_m=arm_state.shoulder_m,
            det_j=det_j_closed_form(self.program.robot.arm, state.q_rad),
            protective_stop=state.protective_stop,
            gripper_closed=bool(state.gripper_closed),
        )


class ProgramRun:
    """One run of a program on a backend, one control period per :meth:`tick` (module doc)."""

    def __init__(
        self,
        program: Program,
        backend: RobotBackend,
        options: RunOptions | None = None,
        *,
        sink: TickSink | None = None,
        params: ControllerParams | None = None,
        validate: bool = True,
    ) -> None:
        self.program = program
        self.backend = backend
        self.options = options or RunOptions()
        self.sink = sink
        self.params = params or ControllerParams()
        self._validate = validate
        self.findings: list[Finding] = []
        self.status = RunStatus.READY
        self.arrivals: list[StepArrival] = []
        self.events: list[RunEvent] = []
        """Every event of the run, in order."""
        self._new_events: list[RunEvent] = []
        self._speed = self.options.speed
        self.kin = ArmKinematics(program.robot)
        self._tracking = _Tracking(
            program, backend.period_s, self.kin, self.params.r_inner_m, self.params.r_outer_m
        )
        T = T_base_arm(program.robot.mount)
        self._R_ba = np.array(T.rotation)
        self._o_ba = np.array(T.translation)
        self._phases: Iterator[_Phase] | None = None
        self._phase: _Phase | None = None
        self._phase_t_s = 0.0
        """The phase's own clock [s]: it advances at the rate the robot is let move."""
        self._clock_t_ns = 0
        self._progress = 1.0
        self._continue = False
        self._state: RobotState | None = None
        self._n_moves_done = 0
        self._n_logged = 0
        self._ticks = 0
        self.current_step: int | None = None
        """The step being executed (None before the first and after the last)."""

    # --- control ------------------------------------------------------------------------------
    @property
    def speed(self) -> float:
        return self._speed

    @property
    def ticks(self) -> int:
        return self._ticks

    @property
    def state_t_ns(self) -> int:
        """The robot clock [ns] of the last state the run read (0 before :meth:`start`)."""
        return self._state.t_ns if self._state is not None else 0

    def set_speed(self, fraction: float) -> None:
        """Speed override (0, 1]: applies from the next move on."""
        self._speed = check_speed(fraction)
        self._event(RunEventKind.SPEED, None, f"speed override {100 * self._speed:.0f} %")

    def start(self) -> list[Finding]:
        """Validate the program from where the robot is and begin; its findings (warnings).

        InvalidInputError if the program has an error (nothing moves)."""
        if self.status is not RunStatus.READY:
            raise RobotError("this run was started already; make a new ProgramRun")
        state = self.backend.read_state()
        if not self.program.moves():
            raise InvalidInputError("the program has no move step: there is nothing to run")
        if self._validate:
            self.findings = require_valid(
                self.program, params=self.params, q_start_rad=np.asarray(state.q_rad, float)
            )
        self._state = state
        self._phases = self._plan()
        self.status = RunStatus.RUNNING
        first = self.program.moves()[0]
        self._event(
            RunEventKind.STARTED,
            None,
            f"program {self.program.name!r} started: {len(self.program.steps)} steps at "
            f"{100 * self._speed:.0f} % speed; moving slowly "
            f"({100 * self.options.first_move_scale:.0f} % of that) to the first pose "
            f"(step {first[0]})",
            EventLevel.WARN,
        )
        try:
            self._next_phase(state)
        except (_RunFailed, RobotError) as exc:
            self._fail(str(exc))
        return self.findings

    def next_step(self) -> None:
        """Single-step: continue with the next step (a key or button)."""
        if self.status is RunStatus.WAITING_FOR_STEP:
            self._continue = True

    def stop(self) -> None:
        """Halt now (Space); the run ends STOPPED."""
        if self.status in FINISHED_STATES:
            return
        self.backend.stop()
        self.status = RunStatus.STOPPED
        self._event(
            RunEventKind.STOPPED, self.current_step, "stopped by the operator", EventLevel.WARN
        )

    def take_events(self) -> list[RunEvent]:
        """The events since the last call."""
        out, self._new_events = self._new_events, []
        return out

    # --- the tick -----------------------------------------------------------------------------
    def tick(self) -> RunStatus:
        """One control period: read the robot, advance the phases, command it, record."""
        if self.status in FINISHED_STATES or self.status is RunStatus.READY:
            return self.status
        state = self.backend.read_state()
        self._state = state
        if state.protective_stop:
            self._fail(
                f"protective stop at step {self.current_step}: "
                f"{state.stop_reason or 'raised by the robot'}"
            )
            return self.status
        self._advance_clock(state.t_ns, state.enable_held is not False)
        try:
            while self._phase is not None:
                t_s = self._phase_t_s
                phase = self._phase
                if phase.open_ended:
                    if not self._continue:
                        break
                    self._continue = False
                    self.status = RunStatus.RUNNING
                elif t_s < phase.duration_s - 0.5 * self.backend.period_s:
                    break
                self._next_phase(state)
        except (_RunFailed, RobotError) as exc:  # e.g. a backend without a gripper
            self._fail(str(exc))
            return self.status
        if self._phase is None:
            self.status = RunStatus.FINISHED
            self.current_step = None
            self._event(
                RunEventKind.FINISHED,
                None,
                f"program finished: {len(self.arrivals)} moves, worst arrival "
                f"{max((a.joint_error_rad for a in self.arrivals), default=0.0):.1e} rad, "
                f"{1e3 * max((a.tcp_error_m for a in self.arrivals), default=0.0):.2f} mm",
            )
            self.backend.send_command(RobotCommand.zero())
            return self.status
        command = self._tracking.command(
            self._phase, self._phase_t_s, state.q_rad, state.base_pose_world
        )
        applied = self.backend.send_command(command)
        self._progress = progress_fraction(command, applied)
        self._ticks += 1
        if self.sink is not None:
            self.sink.log_tick(self._tracking.tick_record(state, command.qd_rad_s, applied))
        return self.status

    def _advance_clock(self, t_ns: int, enabled: bool = True) -> None:
        """Advance the phase's clock by the time since the last tick times the fraction of the
        last command the robot was let do (:func:`progress_fraction`): a reference the limiter
        slows (the TCP speed limit, the enabling input released, the loop halted) waits for the
        robot instead of running ahead of it, so a move ends where the robot really is.
        While the enabling input is released (``enabled`` False: ``RobotState.enable_held`` is
        False) the clock stands still: the robot is held, and the reference waits where it was,
        so holding the input again resumes the move from there instead of chasing a reference
        that ran on."""
        rate = self._progress if enabled else 0.0
        self._phase_t_s += max(0, t_ns - self._clock_t_ns) * 1e-9 * rate
        self._clock_t_ns = t_ns

    # --- phases -------------------------------------------------------------------------------
    def _next_phase(self, state: RobotState) -> None:
        assert self._phases is not None
        self._phase = next(self._phases, None)
        self._phase_t_s = 0.0
        self._clock_t_ns = state.t_ns
        self._progress = 1.0
        if self._phase is not None and self._phase.open_ended:
            self.status = RunStatus.WAITING_FOR_STEP

    def _plan(self) -> Iterator[_Phase]:
        """The phases of every step, each built when the previous one has ended."""
        steps = self.program.steps
        for index, step in enumerate(steps):
            self.current_step = index
            state = self._now()
            q, base = np.asarray(state.q_rad, float), np.asarray(state.base_pose_world, float)
            label = step.label
            self._event(
                RunEventKind.STEP_STARTED, index, f"step {index}: {step.kind} {label}".strip()
            )
            if isinstance(step, MoveStep):
                yield from self._move_phases(index, step)
            elif isinstance(step, GripperStep):
                closed = step.action == "close"
                self.backend.set_gripper(closed)
                payload = self.program.payload_kg + (self.program.part_mass_kg if closed else 0.0)
                self._event(
                    RunEventKind.ACTION,
                    index,
                    f"gripper {step.action}; payload {payload:g} kg",
                )
                self._log_action(
                    index,
                    label,
                    WaypointAction(ActionKind.GRIPPER_CLOSE if closed else ActionKind.GRIPPER_OPEN),
                )
                yield _hold(q, base, self.program.gripper.settle_s, index, label)
            elif isinstance(step, WaitStep):
                self._event(RunEventKind.ACTION, index, f"wait {step.seconds:g} s")
                self._log_action(index, label, WaypointAction(ActionKind.WAIT, wait_s=step.seconds))
                yield _hold(q, base, step.seconds, index, label)
            elif isinstance(step, SetOutputStep):
                self.backend.set_digital_output(step.target, step.index, step.value)
                self._event(
                    RunEventKind.ACTION,
                    index,
                    f"{step.target} output {step.index} = {int(step.value)}",
                )
                self._log_action(
                    index,
                    label,
                    WaypointAction(
                        ActionKind.SET_OUTPUT,
                        output_target=step.target,
                        output_index=step.index,
                        output_value=step.value,
                    ),
                )
            if self.options.single_step and index + 1 < len(steps):
                self._event(RunEventKind.WAITING, index, f"step {index} done: next step?")
                state = self._now()
                wait = _hold(
                    np.asarray(state.q_rad, float),
                    np.asarray(state.base_pose_world, float),
                    math.inf,
                    index,
                    "",
                )
                wait.open_ended = True
                yield wait
        self.current_step = None

    def _now(self) -> RobotState:
        assert self._state is not None
        return self._state

    def _move_phases(self, index: int, step: MoveStep) -> Iterator[_Phase]:
        state = self._now()
        q0 = np.asarray(state.q_rad, float)
        b0 = np.asarray(state.base_pose_world, float)
        b_target = np.array(step.base_tuple())
        scale = self._speed * (self.options.first_move_scale if self._n_moves_done == 0 else 1.0)
        # 1. The base, the arm held.
        if base_moves(b0, b_target):
            o = self.options
            limits = ProgramLimits(
                qd_max_rad_s=tuple(self.program.robot.arm.qd_max_rad_s),
                qdd_max_rad_s2=(1.0,) * 6,
                base_v_max_m_s=scale * o.base_speed_m_s,
                base_a_max_m_s2=scale * o.base_accel_m_s2,
                base_omega_max_rad_s=scale * o.base_turn_rad_s,
                base_alpha_max_rad_s2=scale * o.base_turn_accel_rad_s2,
            )
            phases = base_phases(b0, b_target, limits)
            duration = sum(p.profile.duration_s for p in phases)
            b_end = base_pose_along(b0, phases, duration + 1.0)
            b_end[:2] = b_target[:2]

            def base_ref(t: float) -> tuple[Array, Array]:
                if t >= duration:
                    return q0, b_end
                return q0, base_pose_along(b0, phases, t)

            yield _Phase(duration, base_ref, index, step.label)
            yield _hold(q0, b_end, self.options.dwell_s, index, step.label)
            state = self._now()
            reached = np.asarray(state.base_pose_world, float)
            err_pos = math.hypot(*(reached[:2] - b_target[:2]))
            err_th = abs(wrap_angle(float(reached[2] - b_target[2])))
            if (
                err_pos > self.options.base_tolerance_m
                or err_th > self.options.base_heading_tolerance_rad
            ):
                raise _RunFailed(
                    f"step {index}: the base stopped {100 * err_pos:.1f} cm / {err_th:.3f} rad "
                    f"from its target (tolerance {100 * self.options.base_tolerance_m:.1f} cm / "
                    f"{self.options.base_heading_tolerance_rad:.3f} rad): run stopped"
                )
            self._event(
                RunEventKind.BASE_REACHED,
                index,
                f"step {index}: base within {100 * err_pos:.1f} cm / {err_th:.3f} rad of its "
                "target",
            )
        # 2. The arm, its target re-based on the base pose reached.
        state = self._now()
        q_from = np.asarray(state.q_rad, float)
        base_now = np.asarray(state.base_pose_world, float)
        p_arm, R_arm = self._rebased_tcp(step, base_now)
        q_target = np.asarray(step.q_rad, float)
        if self._base_differs(step, base_now):
            q_target, ok = solve_pose(self.kin, self.program.robot, q_target, p_arm, R_arm)
            if not ok:
                raise _RunFailed(
                    f"step {index}: the target re-based on the base pose reached is out of reach"
                )
        v = scale * step.speed
        a = scale * step.acceleration
        if step.motion == "joint":
            arm = self._joint_phase(q_from, q_target, v, a)
        else:
            arm = self._linear_phase(index, q_from, p_arm, R_arm, v, a)
        q_end = arm.reference(arm.duration_s)[0]

        def arm_ref(t: float) -> tuple[Array, Array]:
            return arm.reference(t)[0], base_now

        yield _Phase(arm.duration_s, arm_ref, index, step.label)
        yield _hold(q_end, base_now, self.options.dwell_s, index, step.label)
        self._n_moves_done += 1
        self._arrive(index, step, q_end)

    def _base_differs(self, step: MoveStep, base_now: Array) -> bool:
        b = np.array(step.base_tuple())
        return bool(
            math.hypot(*(b[:2] - base_now[:2])) > REBASE_EPS
            or abs(wrap_angle(float(b[2] - base_now[2]))) > REBASE_EPS
        )

    def _tcp_world_taught(self, step: MoveStep) -> tuple[Array, Array]:
        return taught_tcp_world(self.program, step)

    def _rebased_tcp(self, step: MoveStep, base_now: Array) -> tuple[Array, Array]:
        """The taught TCP pose in Σ_M of the arm on the base where it is now."""
        p_w, R_w = self._tcp_world_taught(step)
        x, y, th = (float(v) for v in base_now)
        R_wb = matrix_about_z(th)
        p_base = R_wb.T @ (p_w - np.array([x, y, 0.0]))
        return self._R_ba.T @ (p_base - self._o_ba), self._R_ba.T @ R_wb.T @ R_w

    def _joint_phase(self, q_from: Array, q_to: Array, v: float, a: float) -> _Phase:
        delta = np.abs(q_to - q_from)
        moving = delta > 1e-12
        if not np.any(moving):
            return _hold(q_to, np.zeros(3), 0.0, None, "")
        v_j = np.minimum(v, self._tracking.qd_clip)
        prof = Trapezoid.fastest(
            1.0, float(np.min(v_j[moving] / delta[moving])), float(np.min(a / delta[moving]))
        )

        def ref(t: float) -> tuple[Array, Array]:
            return q_from + (q_to - q_from) * prof.position(t), np.zeros(3)

        return _Phase(prof.duration_s, ref, None)

    def _linear_phase(
        self, index: int, q_from: Array, p_arm: Array, R_arm: Array, v: float, a: float
    ) -> _Phase:
        path = linear_path(
            self.program.robot,
            q_from,
            p_arm,
            np.array(quat_xyzw_from_matrix(R_arm.tolist())),
            kin=self.kin,
        )
        if not path.reached:
            raise _RunFailed(f"step {index}: the linear move cannot be followed (out of reach)")
        # Path length: the TCP distance, or the rotation for a pure rotation (1 rad ≙ 1 m).
        length = path.length_m if path.length_m > 1e-4 else path.angle_rad
        if length <= 1e-9:
            return _hold(path.q_rad[-1], np.zeros(3), 0.0, None, "")
        dq_ds = np.abs(np.diff(path.q_rad, axis=0)) / np.diff(path.s)[:, None]
        worst = np.max(dq_ds, axis=0)  # [rad per unit s]
        safe = worst > 1e-12
        v_cap = float(np.min(self._tracking.qd_clip[safe] / worst[safe])) * length
        prof = Trapezoid.fastest(length, min(v, v_cap), a)
        s_grid, q_grid = path.s, path.q_rad

        def ref(t: float) -> tuple[Array, Array]:
            s = prof.position(t) / length
            q = np.array([np.interp(s, s_grid, q_grid[:, j]) for j in range(6)])
            return q, np.zeros(3)

        return _Phase(prof.duration_s, ref, None)

    # --- arrivals, events ---------------------------------------------------------------------
    def _arrive(self, index: int, step: MoveStep, q_target: Array) -> None:
        state = self._now()
        q = np.asarray(state.q_rad, float)
        base = np.asarray(state.base_pose_world, float)
        arm_state = self.kin.update(q)
        x, y, th = (float(v) for v in base)
        p_now_w = matrix_about_z(th) @ arm_state.p_ee_base_m + np.array([x, y, 0.0])
        p_taught_w, _ = self._tcp_world_taught(step)
        b = np.array(step.base_tuple())
        arrival = StepArrival(
            step_index=index,
            label=step.label,
            t_ns=state.t_ns,
            joint_error_rad=float(np.max(np.abs(q - q_target))),
            tcp_error_m=float(np.linalg.norm(p_now_w - p_taught_w)),
            base_position_error_m=math.hypot(*(base[:2] - b[:2])),
            base_heading_error_rad=abs(wrap_angle(float(base[2] - b[2]))),
        )
        self.arrivals.append(arrival)
        self._event(
            RunEventKind.ARRIVED,
            index,
            f"step {index} reached: joints {arrival.joint_error_rad:.1e} rad, "
            f"TCP {1e3 * arrival.tcp_error_m:.2f} mm, "
            f"base {1e3 * arrival.base_position_error_m:.2f} mm",
            arrival=arrival,
        )
        self._log_waypoint(index, step.label, NO_ACTION)

    def _log_action(self, index: int, label: str, action: WaypointAction) -> None:
        self._log_waypoint(index, label, action)

    def _log_waypoint(self, index: int, label: str, action: WaypointAction) -> None:
        """The run's recording gets a waypoint at every arrival and action (the measured pose)."""
        if self.sink is None:
            return
        state = self._now()
        q = np.asarray(state.q_rad, float)
        arm_state = self.kin.update(q)
        p = self._R_ba.T @ (arm_state.p_ee_base_m - self._o_ba)
        rotvec = np.array(pin.log3(self._R_ba.T @ arm_state.R_base_ee))
        self._n_logged += 1
        self.sink.log_waypoint(
            WaypointRecord(
                self._n_logged - 1,
                label or f"step {index}",
                state.t_ns,
                q,
                p,
                rotvec,
                np.array(state.base_pose_world, float),
                action,
            )
        )

    def _fail(self, text: str) -> None:
        self.backend.stop()
        self.status = RunStatus.FAILED
        self._event(RunEventKind.FAILED, self.current_step, text, EventLevel.ERROR)

    def _event(
        self,
        kind: RunEventKind,
        index: int | None,
        text: str,
        level: EventLevel = EventLevel.INFO,
        arrival: StepArrival | None = None,
    ) -> None:
        t_ns = self._state.t_ns if self._state is not None else 0
        event = RunEvent(kind, t_ns, index, text, arrival)
        self.events.append(event)
        self._new_events.append(event)
        if self.sink is not None:
            self.sink.log_event(EventRecord(t_ns, level, "program", text))


def progress_fraction(command: RobotCommand, applied: RobotCommand) -> float:
    """How much of ``command`` the backend applied, in [0, 1]: the projection
    s = ⟨u_applied, u⟩ / ⟨u, u⟩ of the applied 8-vector u = (q̇ [rad/s], v [m/s], ω [rad/s])
    on the commanded one (the safety limiter scales a command with its direction kept, so s is
    its scale). 1 for a command at rest; never below :data:`MIN_PROGRESS`, so that a robot
    ignoring a command it was let do (a base's dead band: it does not start below some speed,
    stops short of its goal) cannot stall the run; the base's own tolerance check judges where
    it stopped. (While the enabling input is released the run's clock stands still:
    :meth:`ProgramRun._advance_clock`.)"""
    u = np.array([*command.qd_rad_s, command.base_v_m_s, command.base_omega_rad_s], float)
    u_applied = np.array([*applied.qd_rad_s, applied.base_v_m_s, applied.base_omega_rad_s], float)
    norm2 = float(u @ u)
    if not (norm2 > 1e-12 and np.all(np.isfinite(u_applied))):
        return 1.0
    return float(np.clip((u_applied @ u) / norm2, MIN_PROGRESS, 1.0))


def taught_tcp_world(program: Program, step: MoveStep) -> tuple[Array, Array]:
    """The taught TCP pose of a move in Σ_W: T_WB(taught base) · T_BM · (p, R) in Σ_M;
    (position [m], rotation matrix)."""
    T = T_base_arm(program.robot.mount)
    R_ba, o_ba = np.array(T.rotation), np.array(T.translation)
    p_arm = np.array(step.tcp_pose.position_arm_m)
    R_arm = matrix_from_quat_xyzw(np.array(step.tcp_pose.quat_arm_xyzw))
    x, y, th = step.base_tuple()
    R_wb = matrix_about_z(th)
    return R_wb @ (R_ba @ p_arm + o_ba) + np.array([x, y, 0.0]), R_wb @ R_ba @ R_arm


class _RunFailed(Exception):
    """Inside the phase generator: the run cannot go on (the text says why)."""


@dataclass
class RunReport:
    """What a whole run did."""

    status: RunStatus
    duration_s: float
    ticks: int
    arrivals: list[StepArrival]
    events: list[RunEvent]

    @property
    def failure(self) -> str:
        return next((e.text for e in self.events if e.kind is RunEventKind.FAILED), "")

    @property
    def max_joint_error_rad(self) -> float:
        return max((a.joint_error_rad for a in self.arrivals), default=0.0)

    @property
    def max_tcp_error_m(self) -> float:
        return max((a.tcp_error_m for a in self.arrivals), default=0.0)


def run_to_end(
    run: ProgramRun,
    *,
    progress: Callable[[str], None] | None = None,
    on_wait: Callable[[ProgramRun], None] | None = None,
    max_s: float = 3600.0,
) -> RunReport:
    """Start ``run`` (if not started) and tick it until it ends; ``on_wait`` is called while it
    waits for the next step (single-step: it calls ``run.next_step()`` or ``run.stop()``)."""
    if run.status is RunStatus.READY:
        run.start()
    t0 = run.backend.read_state().t_ns
    t_ns = t0
    for event in run.take_events():
        if progress:
            progress(event.text)
    while run.status not in FINISHED_STATES:
        if run.status is RunStatus.WAITING_FOR_STEP and on_wait is not None:
            on_wait(run)
        run.tick()
        for event in run.take_events():
            if progress:
                progress(event.text)
        t_ns = run.state_t_ns  # the tick's own reading: a real robot's read_state costs time
        if (t_ns - t0) * 1e-9 > max_s:
            run.stop()
    return RunReport(run.status, (t_ns - t0) * 1e-9, run.ticks, run.arrivals, run.events)
