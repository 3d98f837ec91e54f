"""The control loop: one tick reads the robot, runs the pure controller step and commands it.

Usage::

    from teachapp.runtime.loop import ControlLoop

    loop = ControlLoop(desc, ControllerParams(), backend, sinks=[recorder], supervisor=None)
    loop.start()                       # backend.connect()
    for _ in range(500):               # 1 s at 500 Hz (a simulator advances one period per tick)
        tick = loop.tick()             # a complete TickRecord, also handed to every sink
    loop.mark_waypoint("above bin")    # WaypointRecord, to every sink
    loop.remove_last_waypoint()        # an event; history is never erased
    loop.close()                       # backend.disconnect()

For wall-clock pacing on a thread use :class:`teachapp.runtime.realtime.RealtimeRunner`.
:class:`ControlLoop` itself is not thread-safe: call it from one thread (the runner's).

One tick::

    backend.read_state() ─▶ supervisor.check_input (optional: bias, dead band, NaN/stale)
        ─▶ ArmKinematics.update(q) ─▶ controller_step ─▶ supervisor.limit_command (optional)
        ─▶ backend.send_command ─▶ TickRecord + EventRecords ─▶ every sink

Events (``EventRecord.kind``): ``mode`` (zone changes), ``guard`` (a guard engages/releases),
``protective_stop`` (raised / reset, and again when the reason grows while stopped, e.g. a
second connection lost), ``singular`` (J not invertible), ``halt``, ``params``,
``waypoint``, ``waypoint_removed``, ``enable_input`` (the enabling input held / released),
``operator_lost`` (the control process's watchdog,
:mod:`teachapp.runtime.process`); plus the supervisor's own events (``fault``, ``bias``, …),
passed through. ``TickRecord.fault`` carries the supervisor's verdict.

With ``supervisor=None`` the input is not filtered. When the supervisor rejects an input
(``ok = False``) or the loop is halted, the command is zero (the robot holds still).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from teachapp.control.params import ControllerParams
from teachapp.control.step import Controller, StepDiagnostics, controller_step
from teachapp.errors import RobotError
from teachapp.geometry.rotation import (
    matrix_about_z,
    quat_xyzw_from_matrix,
    quat_xyzw_turned_about_z,
)
from teachapp.kinematics.mobile_manipulator import ArmState, RobotDescription
from teachapp.kinematics.payload import payload_wrench_sensor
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
from teachapp.recording.standing import REMOVAL_EVENT_KIND, removal_text
from teachapp.robot.backend import RobotBackend, RobotCommand, RobotState
from teachapp.runtime.drive import DriveSlot, DriveState

if TYPE_CHECKING:  # the safety package may not exist yet; only its API is used
    from teachapp.safety.supervisor import SafetySupervisor

Array = NDArray[np.float64]


def _floats(values: Array, n: int) -> list[float]:
    """``values`` (shape (n,)) as a list of n floats; ValueError for any other shape."""
    out: list[float] = np.asarray(values, dtype=float).reshape(n).tolist()
    return out


ENABLE_EVENT_KIND = "enable_input"
"""Event kind of a change of the enabling input (held / released)."""
MAX_PART_MASS_KG = 50.0  # [kg] the largest part mass :meth:`ControlLoop.set_part_mass` accepts

_GUARDS = ("elbow", "wrist", "shoulder")  # the order of StepDiagnostics' *_guard_active flags


class ControlLoop:
    """Wires a backend, the controller, an optional safety supervisor and sinks (module doc)."""

    def __init__(
        self,
        desc: RobotDescription,
        params: ControllerParams,
        backend: RobotBackend,
        *,
        sinks: Iterable[TickSink] = (),
        supervisor: SafetySupervisor | Any | None = None,
    ) -> None:
        self.desc = desc
        self.backend = backend
        self.controller = Controller(desc, params)
        self.supervisor = supervisor
        self._sinks: list[TickSink] = list(sinks)
        self.recent_events: deque[EventRecord] = deque(maxlen=200)
        """The last events (for a view that joins late)."""
        self.waypoints: list[WaypointRecord] = []
        """Waypoints marked and not removed, in order."""
        self._n_marked = 0
        self._halted = False
        self._drive: DriveSlot | None = None
        self._last_drive_state: DriveState | None = None
        self._last_state: RobotState | None = None
        self._last_tick: TickRecord | None = None
        self._prev_mode: str | None = None
        self._prev_guards = (False, False, False)  # elbow, wrist, shoulder guard active
        self._prev_stop = False
        self._prev_enable: bool | None = None
        self._prev_reason = ""
        self._prev_singular = False
        self._R_base_arm = matrix_about_z(desc.mount.mount_yaw_rad)
        self._o_m_base = np.array(desc.mount.anchor_base_m, dtype=float)
        self.part_mass_kg = 0.0
        """The declared mass of the part the gripper picks up [kg] (0: none declared)."""
        self._held_mass_kg = 0.0  # the payload compensated now [kg]

    # --- set-up -------------------------------------------------------------------------------
    @property
    def params(self) -> ControllerParams:
        return self.controller.params

    @property
    def halted(self) -> bool:
        return self._halted

    @property
    def last_tick(self) -> TickRecord | None:
        """The most recent TickRecord (None before the first tick)."""
        return self._last_tick

    def start(self) -> None:
        """Connect the backend."""
        self.backend.connect()

    def close(self) -> None:
        """Stop and disconnect the backend (idempotent)."""
        try:
            self.backend.stop()
        finally:
            self.backend.disconnect()

    def add_sink(self, sink: TickSink) -> None:
        self._sinks.append(sink)

    def remove_sink(self, sink: TickSink) -> None:
        """Remove ``sink`` if present."""
        if sink in self._sinks:
            self._sinks.remove(sink)

    def set_params(self, params: ControllerParams) -> None:
        """New controller parameters from the next tick on (an event)."""
        self.controller.set_params(params)
        self._emit(EventLevel.INFO, "params", "controller parameters changed")

    def halt(self) -> None:
        """Operator stop: command zero from now on until :meth:`resume` (an event).

        The supervisor (if any) is told the robot was stopped (``stop_now``), so that after
        :meth:`resume` its limiter ramps up from rest, not down from the last command.
        """
        self._halted = True
        self.stop_drive()
        self.backend.stop()
        if self.supervisor is not None:
            self.supervisor.stop_now()
        self._emit(EventLevel.WARN, "halt", "halted by the operator")

    def resume(self) -> None:
        """Undo :meth:`halt`."""
        if self._halted:
            self._halted = False
            self._emit(EventLevel.INFO, "halt", "resumed")

    def reset_protective_stop(self) -> None:
        """Clear the backend's protective stop (and the supervisor's latched faults)."""
        self.backend.reset_protective_stop()
        if self.supervisor is not None and hasattr(self.supervisor, "reset"):
            self.supervisor.reset()

    # --- the tick -----------------------------------------------------------------------------
    def tick(self) -> TickRecord:
        """One control tick (module docstring); returns the TickRecord it gave every sink.

        While a drive runs (:meth:`start_drive`) the drive ticks instead of the controller and
        the latest tick is returned (the drive's, or the last one before it for a period it did
        not record)."""
        if self._drive is not None:
            latest = self._drive.tick()
            if latest is not None:
                return latest
        state = self.backend.read_state()
        t_ns = state.t_ns
        wrench = state.wrench_sensor
        fault = ""
        ok = True
        kin = self.controller.kinematics.update(state.q_rad)
        payload = None  # the held part's weight is not the operator's
        if self._held_mass_kg > 0.0:
            payload = payload_wrench_sensor(kin, self._held_mass_kg)
        sup = self.supervisor
        if sup is not None:  # removes the payload before its dead band
            verdict = sup.check_input(state, t_ns, payload)
            for event in verdict.events:
                self._emit_record(event)
            ok = bool(verdict.ok)
            fault = str(verdict.fault)
            wrench = verdict.wrench_sensor if ok else np.zeros(6)
        elif payload is not None:
            wrench = wrench - payload
        command, diag = controller_step(kin, wrench, self.controller.gains)
        qd_cmd = command.qd_rad_s  # what the controller asked for (recorded as qd_cmd_rad_s)
        applied = self.send_guarded(command, state, ok)

        record = self._record(state, kin, diag, qd_cmd, applied, fault)
        self._events(state, diag)
        self._last_state = state
        self._last_tick = record
        for sink in self._sinks:
            sink.log_tick(record)
        return record

    def send_guarded(self, command: RobotCommand, state: RobotState, ok: bool) -> RobotCommand:
        """Send ``command`` as every command is sent: zero when the input was rejected
        (``ok = False``), the loop halted, the robot in a protective stop or the enabling
        input released (hold still too); then through the supervisor's limiter (if any). What
        the backend applied."""
        if not ok or self._halted or state.protective_stop or state.enable_held is False:
            command = RobotCommand.zero()
        if self.supervisor is not None:
            command = self.supervisor.limit_command(command, state)
        return self.backend.send_command(command)

    # --- drives (a program run) -----------------------------------------------------------------
    @property
    def drive(self) -> DriveSlot | None:
        """The drive that ticks instead of the controller, if one runs."""
        return self._drive

    @property
    def drive_state(self) -> DriveState | None:
        """The running drive's state, else the last drive's (None before the first)."""
        return self._drive.state() if self._drive is not None else self._last_drive_state

    def start_drive(self, slot: DriveSlot) -> DriveState:
        """Let the drive of ``slot`` (:class:`teachapp.runtime.drive.DriveSlot`, built on this
        loop) move the robot from the next tick on; undoes an operator stop. Refused while a
        drive runs or the robot is in a protective stop; the drive's own errors at its start
        propagate and nothing moves."""
        if self._drive is not None:
            raise RobotError("a program is running already: stop it first")
        state = self._last_state if self._last_state is not None else self.backend.read_state()
        if state.protective_stop:
            raise RobotError("the robot is in a protective stop: reset it (P) first")
        slot.start()
        self.resume()
        self._drive = slot
        return slot.state()

    def stop_drive(self) -> DriveState | None:
        """Stop the running drive (the robot halts; the controller takes over at rest)."""
        if self._drive is None:
            return None
        self._drive.stop()
        return self.end_drive()

    def end_drive(self) -> DriveState | None:
        """The drive is over: the controller has the robot again from the next tick."""
        if self._drive is None:
            return None
        self._last_drive_state = self._drive.state()
        self._drive = None
        # The drive may have closed or opened the gripper: the payload follows the gripper the
        # controller takes the robot over with.
        self._held_mass_kg = self.part_mass_kg if self._gripper_closed() else 0.0
        if self.supervisor is not None:
            self.supervisor.stop_now()  # the limiter ramps up from rest again
        return self._last_drive_state

    def publish_tick(self, record: TickRecord) -> None:
        """A tick of a drive: the loop's latest and every sink's."""
        self._last_tick = record
        for sink in self._sinks:
            sink.log_tick(record)

    def publish_waypoint(self, waypoint: WaypointRecord) -> None:
        for sink in self._sinks:
            sink.log_waypoint(waypoint)

    def note_state(self, state: RobotState) -> None:
        """The latest state a drive read (for waypoints marked meanwhile)."""
        self._last_state = state

    def _record(
        self,
        state: RobotState,
        kin: ArmState,
        diag: StepDiagnostics,
        qd_cmd: Array,
        applied: RobotCommand,
        fault: str,
    ) -> TickRecord:
        # The loop's own seven vectors are copies (a backend may reuse its buffers), made as one
        # fresh array of floats and handed out as its slices: one allocation instead of seven.
        x, y, th = _floats(state.base_pose_world, 3)
        c, s = math.cos(th), math.sin(th)
        ex, ey, ez = kin.p_ee_base_m.tolist()
        # q_world = q_z(θ) ⊗ q_base_ee, quaternion (x, y, z, w).
        quat_xyzw = quat_xyzw_turned_about_z(th, quat_xyzw_from_matrix(kin.R_base_ee.tolist()))
        values = [
            *kin.q_rad.tolist(),  # [0:6] the kinematics' own copy of state.q_rad
            *_floats(applied.qd_rad_s, 6),  # [6:12]
            *qd_cmd.tolist(),  # [12:18] the controller's (6,) array
            *(x, y, th),  # [18:21]
            *(float(applied.base_v_m_s), float(applied.base_omega_rad_s)),  # [21:23]
            *(x + c * ex - s * ey, y + s * ex + c * ey, ez),  # [23:26] TCP in Σ_W
            *quat_xyzw,  # [26:30]
        ]
        v = np.fromiter(values, float, len(values))  # floats: no dtype discovery per element
        # Positional (a call with keywords builds a dict of them first): the field order.
        return TickRecord(
            state.t_ns,  # t_ns
            v[0:6],  # q_rad
            v[6:12],  # qd_rad_s
            v[12:18],  # qd_cmd_rad_s
            v[18:21],  # base_pose_world
            v[21:23],  # base_twist_base
            v[23:26],  # tcp_position_world_m
            v[26:30],  # tcp_quat_world_xyzw
            diag.wrench_ext_base,  # wrench_ext_base
            diag.wrench_feedback_base,  # wrench_feedback_base
            diag.wrench_spring_base,  # wrench_spring_base
            diag.wrench_elbow_base,  # wrench_elbow_base
            diag.wrench_wrist_base,  # wrench_wrist_base
            diag.wrench_shoulder_base,  # wrench_shoulder_base
            diag.mode,  # mode
            diag.r_m,  # r_m
            diag.beta_rad,  # beta_rad
            diag.f_radial_n,  # f_radial_n
            diag.f_mir_n,  # f_mir_n
            diag.tau_mir_nm,  # tau_mir_nm
            diag.elbow_guard_active,  # elbow_guard_active
            diag.wrist_guard_active,  # wrist_guard_active
            diag.shoulder_guard_active,  # shoulder_guard_active
            diag.elbow,  # elbow
            diag.wrist,  # wrist
            diag.shoulder_m,  # shoulder_m
            diag.det_j,  # det_j
            state.protective_stop,  # protective_stop
            fault,  # fault
            bool(state.gripper_closed),  # gripper_closed
        )

    def _events(self, state: RobotState, diag: StepDiagnostics) -> None:
        guards = (diag.elbow_guard_active, diag.wrist_guard_active, diag.shoulder_guard_active)
        if diag.mode != self._prev_mode:
            before = self._prev_mode or "start"
            self._emit(
                EventLevel.INFO,
                "mode",
                f"mode {before} -> {diag.mode} (r = {diag.r_m:.3f} m)",
                t_ns=state.t_ns,
            )
            self._prev_mode = diag.mode
        if guards != self._prev_guards:  # rare: a guard engaged or released
            for name, active, was_active in zip(_GUARDS, guards, self._prev_guards, strict=True):
                if active == was_active:
                    continue
                verb = "engaged" if active else "released"
                if name == "shoulder":
                    where = f"S = {diag.shoulder_m:.3f} m"
                else:
                    joint, k = ("q3", 2) if name == "elbow" else ("q5", 4)
                    where = f"{joint} = {float(state.q_rad[k]):.3f} rad"
                self._emit(
                    EventLevel.INFO, "guard", f"{name} guard {verb} ({where})", t_ns=state.t_ns
                )
            self._prev_guards = guards
        if state.enable_held != self._prev_enable and state.enable_held is not None:
            if state.enable_held:
                text = "enabling input held: hand guiding moves the robot"
            else:
                text = "enabling input released: the robot holds still"
            self._emit(EventLevel.INFO, ENABLE_EVENT_KIND, text, t_ns=state.t_ns)
        self._prev_enable = state.enable_held
        renamed = state.protective_stop and state.stop_reason != self._prev_reason
        if state.protective_stop != self._prev_stop or (self._prev_stop and renamed):
            if state.protective_stop:
                reason = state.stop_reason or "raised by the robot"
                if not state.status.ok:
                    reason = f"[{state.status.condition}] {reason}"
                text = f"protective stop: {reason}"
                self._emit(EventLevel.ERROR, "protective_stop", text, t_ns=state.t_ns)
            else:
                self._emit(EventLevel.INFO, "protective_stop", "protective stop reset", state.t_ns)
            self._prev_stop = state.protective_stop
        self._prev_reason = state.stop_reason
        if diag.jacobian_singular != self._prev_singular:
            if diag.jacobian_singular:
                text = "Jacobian not invertible: zero joint rates commanded"
                self._emit(EventLevel.WARN, "singular", text, t_ns=state.t_ns)
            self._prev_singular = diag.jacobian_singular

    # --- waypoints ----------------------------------------------------------------------------
    @property
    def held_mass_kg(self) -> float:
        """The payload the loop subtracts from the sensor reading now [kg]."""
        return self._held_mass_kg

    def set_part_mass(self, mass_kg: float) -> None:
        """Declare the part's mass [kg] (applied at the next gripper close; now if closed)."""
        mass = float(mass_kg)
        if not (math.isfinite(mass) and 0.0 <= mass <= MAX_PART_MASS_KG):
            raise ValueError(f"part mass must be in [0, {MAX_PART_MASS_KG:g}] kg, not {mass_kg}")
        self.backend.set_part_mass(mass)  # a UR's own payload setting (RobotError: unchanged)
        self.part_mass_kg = mass
        if self._held_mass_kg > 0.0 or self._gripper_closed():
            self._held_mass_kg = mass
        self._emit(EventLevel.INFO, "payload", f"part mass {mass:g} kg declared")

    def _gripper_closed(self) -> bool:
        return bool(self.backend.read_state().gripper_closed)

    def set_gripper(self, closed: bool, label: str = "") -> WaypointRecord:
        """Close or open the gripper at the current pose: the backend acts, the payload follows
        the declared part mass, and a waypoint carrying the action is marked.

        Closing with no part mass declared is a warning event asking for a hands-off re-tare
        (the part's weight would otherwise drift the admittance)."""
        self.backend.set_gripper(bool(closed))
        self._held_mass_kg = self.part_mass_kg if closed else 0.0
        verb = "closed" if closed else "opened"
        if closed and self.part_mass_kg <= 0.0:
            self._emit(
                EventLevel.WARN,
                "gripper",
                "gripper closed with no part mass declared: let go of the arm and zero the FT "
                "sensor (hands off), or declare the part mass",
            )
        else:
            self._emit(
                EventLevel.INFO, "gripper", f"gripper {verb}; payload {self._held_mass_kg:g} kg"
            )
        kind = ActionKind.GRIPPER_CLOSE if closed else ActionKind.GRIPPER_OPEN
        return self.mark_waypoint(label, WaypointAction(kind))

    def toggle_gripper(self, label: str = "") -> WaypointRecord:
        """``G``: close when open, open when closed (:meth:`set_gripper`)."""
        return self.set_gripper(not self._gripper_closed(), label)

    def mark_action(self, action: WaypointAction, label: str = "") -> WaypointRecord:
        """A waypoint carrying a wait or a set-output action (an output is set on the backend
        now, so teaching sees what the program will do)."""
        if action.kind is ActionKind.SET_OUTPUT:
            self.backend.set_digital_output(
                action.output_target, action.output_index, action.output_value
            )
        elif action.kind is not ActionKind.WAIT:
            raise ValueError(f"mark_action takes a wait or a set-output action, not {action.kind}")
        return self.mark_waypoint(label, action)

    def mark_waypoint(self, label: str = "", action: WaypointAction = NO_ACTION) -> WaypointRecord:
        """Mark the current pose as a waypoint (to every sink, and an event)."""
        state = self._last_state if self._last_state is not None else self.backend.read_state()
        kin = self.controller.kinematics.update(np.array(state.q_rad, dtype=float))
        R_ba = self._R_base_arm
        p_arm = R_ba.T @ (kin.p_ee_base_m - self._o_m_base)
        rotvec = np.array(pin.log3(R_ba.T @ kin.R_base_ee))
        wp = WaypointRecord(
            index=self._n_marked,
            label=label,
            t_ns=state.t_ns,
            q_rad=np.array(state.q_rad, dtype=float),
            tcp_position_arm_m=p_arm,
            tcp_rotvec_arm_rad=rotvec,
            base_pose_world=np.array(state.base_pose_world, dtype=float),
            action=action,
        )
        self._n_marked += 1
        self.waypoints.append(wp)
        for sink in self._sinks:
            sink.log_waypoint(wp)
        name = f" {label!r}" if label else ""
        what = f" ({action.describe()})" if action.kind is not ActionKind.NONE else ""
        self._emit(
            EventLevel.INFO, "waypoint", f"waypoint {wp.index}{name} marked{what}", state.t_ns
        )
        return wp

    def remove_last_waypoint(self) -> int | None:
        """Withdraw the last waypoint still standing; returns its index (None if there is none).

        The recording keeps it; a ``waypoint_removed`` event with ``removed_waypoint_index``
        says it no longer counts (a recorder writes the index as a ``WaypointRemoval``).
        """
        if not self.waypoints:
            return None
        wp = self.waypoints.pop()
        t_ns = self._last_state.t_ns if self._last_state is not None else wp.t_ns
        self._emit_record(
            EventRecord(t_ns, EventLevel.INFO, REMOVAL_EVENT_KIND, removal_text(wp.index), wp.index)
        )
        return wp.index

    # --- events -------------------------------------------------------------------------------
    def _emit(self, level: EventLevel, kind: str, text: str, t_ns: int | None = None) -> None:
        if t_ns is None:
            t_ns = self._last_state.t_ns if self._last_state is not None else 0
        self._emit_record(EventRecord(t_ns=t_ns, level=level, kind=kind, text=text))

    def emit_event(self, event: EventRecord) -> None:
        """Hand an event from outside the loop (e.g. a sensor tare) to the event list and every
        sink, as the loop does with its own; call on the control thread."""
        self.recent_events.append(event)
        for sink in self._sinks:
            sink.log_event(event)

    _emit_record = emit_event
