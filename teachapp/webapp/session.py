"""The control side of the teaching app, without any web code.

Data flow::

    browser ─drag─▶ HandProxy.set_target ──pipe──▶ SpringHand     ┐ control process
    keys, buttons ─▶ TeachSession.<method> ─pipe─▶ ControlLoop    │ (teachapp.runtime.process):
                                                     │ 500 Hz      │ robot, controller,
                                                     └─▶ DemoRecorder (while recording)
    view thread ◀─ ViewSink ◀──pipe── every 10th tick, every event and waypoint

:class:`TeachSession` is the web server's handle on the control process: the robot, the hand the
simulator feels, the loop, its runner and the recorder all live there
(:class:`teachapp.runtime.process.ControlProcess`), so no thread of the web server (viser, the
view, the plot) can delay a tick. Its methods are called from UI threads; the hand is fire and
forget, the rest waits (at most :data:`~teachapp.runtime.process.CALL_TIMEOUT_S`) for the
control thread's answer, which comes between two ticks. Nothing here waits for the page.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from teachapp.control.params import ControllerParams, GuardProfileName, load_params
from teachapp.errors import RecordingError, TeachappError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.live.encoder import LiveEncoder
from teachapp.live.tap import LiveTap, LiveTransport
from teachapp.recording.part_file import RECORDING_FAILED
from teachapp.recording.records import (
    EventLevel,
    EventRecord,
    TickRecord,
    WaypointAction,
    WaypointRecord,
)
from teachapp.robot.backend import RobotBackend
from teachapp.robot.operator import SpringHand
from teachapp.robot.sim import SimPart
from teachapp.runtime.control_protocol import (
    Bias,
    ControlSpec,
    DriveNextStep,
    DriveSpeed,
    DriveStatus,
    Grab,
    Halt,
    Halted,
    LastTick,
    LogEvent,
    MarkAction,
    MarkWaypoint,
    RemoveLastWaypoint,
    ResetProtectiveStop,
    ResetStats,
    SetParams,
    SetPartMass,
    StartDrive,
    StartRecording,
    Stats,
    StopDrive,
    StopRecording,
    TickStatus,
    ToggleGripper,
    Waypoints,
    ZeroBias,
)
from teachapp.runtime.drive import DriveFactory, DriveState
from teachapp.runtime.loop import ENABLE_EVENT_KIND
from teachapp.runtime.process import ControlProcess
from teachapp.runtime.realtime import JitterStats
from teachapp.safety.config import SafetyConfig
from teachapp.webapp.snapshot import ViewSink

Array = NDArray[np.float64]

DEFAULT_RATE_HZ = 500.0  # [Hz]


SERVE_GUARD_PROFILE: GuardProfileName = "barrier"
"""Guard profile of ``teachapp serve`` unless ``--params`` sets one: the barrier stiffens without
bound near a singularity (:mod:`teachapp.control.barrier`). ``teachapp simulate`` keeps the
paper's ``"linear"`` (the reproduced figures)."""
SERVE_SHOULDER_GUARD = True
"""``teachapp serve`` also guards the shoulder singularity (metric S) unless ``--params`` says
otherwise; the paper's controller relies on the inner circle alone."""


def serve_default_params() -> ControllerParams:
    """Table 1 with :data:`SERVE_GUARD_PROFILE` and the shoulder guard: ``teachapp serve``'s."""
    return ControllerParams(guard_profile=SERVE_GUARD_PROFILE, shoulder_guard=SERVE_SHOULDER_GUARD)


def serve_params(path: Path | None) -> tuple[ControllerParams, str]:
    """The parameters of ``teachapp serve --params FILE`` and where the guard profile comes from.

    A file that sets ``guard_profile`` is respected; otherwise (no file, or a file without that
    field) the profile is :data:`SERVE_GUARD_PROFILE`. Returns (params, "default" | "file").
    """
    if path is None:
        return serve_default_params(), "default"
    params = load_params(path)
    update: dict[str, object] = {}
    if "shoulder_guard" not in params.model_fields_set:
        update["shoulder_guard"] = SERVE_SHOULDER_GUARD
    if "guard_profile" in params.model_fields_set:
        return params.model_copy(update=update), "file"
    update["guard_profile"] = SERVE_GUARD_PROFILE
    return params.model_copy(update=update), "default"


SIM_PART_KG = 2.0  # [kg] the simulated cell's part
SIM_PART_BELOW_M = 0.15  # [m] it lies this far below the start pose's TCP


def sim_part_below_start(desc: RobotDescription) -> SimPart:
    """The simulated cell's part: 2 kg, 15 cm below the TCP of the start pose (base at the
    origin), so G closes on it after a short move down and its weight drifts the arm when no
    part mass is declared."""
    from teachapp.kinematics.mobile_manipulator import ArmKinematics
    from teachapp.robot.sim import start_pose_behind

    p = ArmKinematics(desc).update(start_pose_behind(desc)).p_ee_base_m
    return SimPart(
        mass_kg=SIM_PART_KG,
        position_world_m=(float(p[0]), float(p[1]), float(p[2]) - SIM_PART_BELOW_M),
    )


def default_task_name(now: float | None = None) -> str:
    """``demo-YYYYmmdd-HHMMSS`` (local time): the name of a recording when no task is typed."""
    return time.strftime("demo-%Y%m%d-%H%M%S", time.localtime(now))


class HandProxy:
    """The operator's hand as the web server sees it: validated and mirrored here, applied in
    the control process (where the simulator feels it).

    Same interface as :class:`teachapp.robot.operator.SpringHand` for the page: ``set_target``,
    ``release``, ``holding``, ``target(t_s)`` (the mirror, to draw the hand)."""

    def __init__(self, process: ControlProcess) -> None:
        self._process = process
        self._mirror = SpringHand()

    def set_target(self, position_world_m: Array, quat_world_xyzw: Array | None = None) -> None:
        """Hold the hand at this pose (Σ_W [m], quaternion x, y, z, w); raises
        :class:`InvalidInputError` for a non-finite pose, here, before anything is sent."""
        self._mirror.set_target(position_world_m, quat_world_xyzw)
        p = np.array(position_world_m, dtype=float).reshape(3)
        q = None if quat_world_xyzw is None else np.array(quat_world_xyzw, dtype=float)
        self._process.send_hand(p, q)

    def release(self) -> None:
        """Let go (also when the control process is gone: nothing to hold then)."""
        self._mirror.release()
        try:
            self._process.send_release()
        except Exception:  # the control process is gone: the robot is not driven anyway
            pass

    @property
    def holding(self) -> bool:
        return self._mirror.holding

    def target(self, t_s: float) -> Any:
        return self._mirror.target(t_s)


class TeachSession:
    """The robot under the controller at a fixed rate in its own process, a spring hand, an
    optional recording; the web server's handle on all of it (module docstring)."""

    def __init__(
        self,
        desc: RobotDescription,
        params: ControllerParams,
        *,
        recordings_dir: Path,
        rate_hz: float = DEFAULT_RATE_HZ,
        backend_factory: Callable[[RobotDescription], RobotBackend] | None = None,
        safety: SafetyConfig | None = None,
        supervised: bool = True,
        realtime: bool = True,
    ) -> None:
        """``backend_factory(desc)`` builds the robot in the control process (picklable; default
        the simulated CHIMERA). ``safety``: the supervisor's configuration (default
        :class:`SafetyConfig`); ``supervised=False``: no supervisor (tests only)."""
        self.desc = desc
        self._params = params
        self.recordings_dir = Path(recordings_dir)
        self.rate_hz = float(rate_hz)
        spec = ControlSpec(
            desc=desc,
            params=params,
            rate_hz=self.rate_hz,
            backend_factory=backend_factory,
            safety=(safety or SafetyConfig()) if supervised else None,
            realtime=realtime,
            sim_part=sim_part_below_start(desc) if backend_factory is None else None,
        )
        self.forwarded_rate_hz = self.rate_hz / spec.forward_every
        """Rate of the ticks that reach this process (the view, the live tap) [Hz]."""
        self.view = ViewSink(rate_hz=self.forwarded_rate_hz, decimation=1)
        self.part_position_world_m: tuple[float, float, float] | None = None
        """Where the simulated part is in Σ_W [m] as of the latest forwarded tick (at the TCP
        while the gripper holds it); None without a part (a real robot)."""
        self._recent_events: deque[EventRecord] = deque(maxlen=200)
        self.last_event_text: dict[str, str] = {}
        """kind → text of the latest event of the robot's state kinds (protective_stop,
        enable_input), for the page."""
        self.process = ControlProcess(
            spec, on_tick=self._on_tick, on_event=self._on_event, on_waypoint=self._on_waypoint
        )
        self.hand = HandProxy(self.process)
        self._recording_path: Path | None = None
        self.recording_failures: deque[EventRecord] = deque(maxlen=20)
        """``recording_failed`` events not shown on the page yet (take_recording_failure)."""
        self._rec_lock = threading.Lock()
        self._started = False
        self.realtime_priority = ""
        """How the control thread is scheduled (set by :meth:`start`)."""
        self.live: LiveTap | None = None
        """The live tap (:mod:`teachapp.live`), made by the first :meth:`add_live_transport`."""

    def _on_tick(self, tick: Any, status: TickStatus) -> None:
        self.part_position_world_m = status.part_position_world_m
        self.view.log_tick(tick)
        if self.live is not None:
            self.live.log_tick(tick)

    def _on_waypoint(self, waypoint: WaypointRecord) -> None:
        self.view.log_waypoint(waypoint)
        if self.live is not None:
            self.live.log_waypoint(waypoint)

    def add_live_transport(self, transport: LiveTransport) -> None:
        """Publish the forwarded ticks, the events and the waypoints on ``transport`` too
        (:class:`teachapp.live.tap.LiveTap`: encoded once, off the receiver thread)."""
        if self.live is None:
            tap = LiveTap(LiveEncoder(self.desc, self._params))
            tap.start()
            self.live = tap
        self.live.add_transport(transport)

    @property
    def recent_events(self) -> list[EventRecord]:
        """The last 200 events of the control loop (as they arrived here), oldest first.

        A copy: the event thread appends while a caller reads, and iterating the deque itself
        meanwhile raises "deque mutated during iteration" (``list`` copies it in one C call,
        which no other Python thread can interleave)."""
        return list(self._recent_events)

    def _on_event(self, event: EventRecord) -> None:
        self._recent_events.append(event)
        if event.kind in ("protective_stop", ENABLE_EVENT_KIND):
            self.last_event_text[event.kind] = event.text
        self.view.log_event(event)
        if self.live is not None:
            self.live.log_event(event)
        if event.kind == RECORDING_FAILED:  # the control process halted and let go already
            self._recording_path = None  # (no lock: start_recording may hold it, waiting for
            self.recording_failures.append(event)  # this very thread to bring its reply)
            self.hand.release()

    # --- lifecycle ------------------------------------------------------------------------
    def start(self) -> None:
        """Start the control process (robot connected, loop ticking)."""
        if self._started:
            return
        info = self.process.start()
        self._params = info.params
        self.realtime_priority = info.priority
        self._started = True

    def close(self) -> Path | None:
        """Finish a recording, release the hand, stop control; idempotent. Returns the finished
        recording's path, if one was running."""
        path: Path | None = None
        try:
            path = self.stop_recording() if self.process.alive else None
        except TeachappError:  # no answer: the shutdown below still finishes the file
            pass
        self.hand.release()
        if self._started:
            last = self.process.close()
            path = path or last
            self._started = False
        if self.live is not None:  # after the control process: its last events are in
            self.live.close()
        return path

    @property
    def error(self) -> str | None:
        """Why the control process ended or failed, if it did."""
        return self.process.error

    @property
    def n_ticks(self) -> int:
        """Control ticks run so far (as of the latest tick that reached the view)."""
        status = self.process.status
        return 0 if status is None else status.n_ticks

    # --- the hand -------------------------------------------------------------------------
    def set_hand_target(self, position_world_m: Array, quat_world_xyzw: Array | None) -> None:
        """The operator's hand is at this pose (Σ_W): spring wrench = stiffness × offset."""
        self.hand.set_target(position_world_m, quat_world_xyzw)

    def release_hand(self) -> None:
        self.hand.release()

    def grab_hand(self) -> None:
        """The operator takes the hand: undo an operator stop (the robot may move again)."""
        self.process.call(Grab())

    def stop(self) -> None:
        """Operator stop: release the hand and halt the robot (until the hand is grabbed again
        or P is pressed). Never raises: a control process that is gone does not move anything."""
        self.hand.release()
        try:
            self.process.call(Halt())
        except Exception:
            pass

    @property
    def halted(self) -> bool:
        """The operator stop is on (asked of the control loop now)."""
        return self.process.call(Halted())

    def reset_protective_stop(self) -> None:
        """Clear a protective stop and an operator stop."""
        self.process.call(ResetProtectiveStop())

    # --- parameters -----------------------------------------------------------------------
    @property
    def params(self) -> ControllerParams:
        """The controller's parameters, as the control process confirmed them."""
        return self._params

    def set_params(self, params: ControllerParams) -> None:
        """Apply validated parameters from the next tick on."""
        self._params = self.process.call(SetParams(params))

    # --- events ---------------------------------------------------------------------------
    def log_event(self, kind: str, text: str, level: EventLevel = EventLevel.WARN) -> EventRecord:
        """Record an event of the web side (``operator_lost``, …) with the control clock's time
        stamp: it reaches every sink of the loop, so a running recording keeps it."""
        return self.process.call(LogEvent(kind, text, EventLevel(level)))

    # --- force-torque sensor ---------------------------------------------------------------
    def zero_ft_bias(self) -> EventRecord:
        """Tare the force-torque sensor: its last raw reading becomes the bias (on the control
        thread, between two ticks); returns the ``bias`` event, which a recording also keeps.

        Nobody may touch the tool: refused (:class:`SafetyFault`) while the hand holds it, before
        the first valid reading, without a supervisor, or for an invalid reading.
        """
        from teachapp.errors import SafetyFault

        if self.hand.holding:
            raise SafetyFault("release the hand before zeroing the force-torque sensor")
        return self.process.call(ZeroBias())

    @property
    def bias_sensor(self) -> Array | None:
        """The bias the supervisor removes, in Σ_S [N, N·m], or None without a supervisor."""
        return self.process.call(Bias())

    # --- waypoints ------------------------------------------------------------------------
    def mark_waypoint(self, label: str = "") -> WaypointRecord:
        """Store the current pose as a waypoint (on the control thread, between two ticks)."""
        return self.process.call(MarkWaypoint(label))

    def toggle_gripper(self, label: str = "") -> WaypointRecord:
        """``G``: close the gripper when open, open when closed, at the current pose; the
        waypoint that carries the action (the payload follows the declared part mass)."""
        return self.process.call(ToggleGripper(label))

    def mark_action(self, action: WaypointAction, label: str = "") -> WaypointRecord:
        """A waypoint carrying a wait or set-output action, at the current pose."""
        return self.process.call(MarkAction(action, label))

    def set_part_mass(self, mass_kg: float) -> None:
        """Declare the mass of the part the gripper picks up [kg]."""
        self.process.call(SetPartMass(float(mass_kg)))

    def remove_last_waypoint(self) -> int | None:
        """Withdraw the last waypoint (an event); its index, or None if there is none."""
        return self.process.call(RemoveLastWaypoint())

    @property
    def waypoints(self) -> list[WaypointRecord]:
        """Waypoints marked and not removed."""
        return self.process.call(Waypoints())

    def last_tick(self) -> TickRecord | None:
        """The control loop's latest tick, fetched now (the view's may be up to 10 ticks old)."""
        return self.process.call(LastTick())

    # --- timing ---------------------------------------------------------------------------
    def stats(self) -> JitterStats:
        """The control thread's jitter statistics."""
        return self.process.call(Stats())

    def reset_stats(self) -> None:
        """Restart the jitter statistics (so that start-up is not measured)."""
        self.process.call(ResetStats())

    # --- program runs (drives) ---------------------------------------------------------------
    def start_drive(self, factory: DriveFactory) -> DriveState:
        """Let ``factory``'s drive (a program run) move the robot instead of the controller
        (:mod:`teachapp.runtime.drive`); its errors (an invalid program) come back, nothing
        moves then. Grabbing the hand or STOP ends it."""
        self.hand.release()
        return self.process.call(StartDrive(factory), timeout_s=10.0)

    def drive_next_step(self) -> DriveState | None:
        return self.process.call(DriveNextStep())

    def stop_drive(self) -> DriveState | None:
        return self.process.call(StopDrive())

    def set_drive_speed(self, fraction: float) -> DriveState | None:
        return self.process.call(DriveSpeed(float(fraction)))

    def drive_state(self) -> DriveState | None:
        """The running drive's state, else the last one's (None before the first)."""
        return self.process.call(DriveStatus())

    # --- recording ------------------------------------------------------------------------
    @property
    def recording_path(self) -> Path | None:
        """The file being written (``NAME.mcap``, written as ``NAME.mcap.part``), or None."""
        return self._recording_path

    def start_recording(self, task: str = "", note: str = "") -> Path:
        """Start a recording named after ``task`` (or :func:`default_task_name`); the control
        process writes it."""
        from teachapp.recording.paths import safe_recording_path

        with self._rec_lock:
            if self._recording_path is not None:
                raise RecordingError(f"already recording to {self._recording_path}")
            name = task.strip() or default_task_name()
            self.recordings_dir.mkdir(parents=True, exist_ok=True)
            path = safe_recording_path(self.recordings_dir, name)
            self.process.call(StartRecording(path, task.strip(), note))
            self._recording_path = path
            return path

    def take_recording_failure(self) -> EventRecord | None:
        """The oldest recording that stopped because its storage failed (a full disk, a
        vanished folder) and that was not taken yet, or None. The robot was halted then."""
        try:
            return self.recording_failures.popleft()
        except IndexError:
            return None

    def stop_recording(self) -> Path | None:
        """Finish the recording; returns the final ``.mcap`` path, or None if not recording."""
        with self._rec_lock:
            if self._recording_path is None:
                return None
            try:  # the path stays set until the file is finished and has its final name
                return self.process.call(StopRecording(), timeout_s=10.0)
            finally:
                self._recording_path = None
