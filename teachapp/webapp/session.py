"""The control side of the teaching app, without any web code.

Data flow::

    browser ─drag─▶ SpringHand.set_target                  (UI threads)
                          │ (read each period)
    RealtimeRunner 500 Hz ─▶ ControlLoop.tick ─▶ SimulatedChimera (operator = hand)
                          │
                          ├─▶ ViewSink (latest tick, plot history) ─▶ view thread ─▶ viser
                          └─▶ DemoRecorder (while recording; its own writer thread)

:class:`TeachSession` owns the robot, the hand, the loop and its runner, and the recorder. Its
methods are called from UI threads; they set the hand's target (thread-safe) or queue work on
the control thread through the runner (:meth:`RealtimeRunner.submit`: the loop is only ever
touched by its own thread). Nothing here waits for the page.
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from teachapp.control.params import ControllerParams, GuardProfileName, load_params
from teachapp.errors import RecordingError, SafetyFault
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.records import EventRecord, WaypointRecord
from teachapp.robot.backend import RobotBackend
from teachapp.robot.operator import SpringHand
from teachapp.webapp.snapshot import ViewSink

Array = NDArray[np.float64]

DEFAULT_RATE_HZ = 500.0  # [Hz]
CALL_TIMEOUT_S = 2.0  # [s] longest wait for the control thread to run a request


SERVE_GUARD_PROFILE: GuardProfileName = "barrier"
"""Guard profile of ``teachapp serve`` unless ``--params`` sets one: the barrier stiffens without
bound near a singularity (:mod:`teachapp.safety.barrier`). ``teachapp simulate`` keeps the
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


def default_task_name(now: float | None = None) -> str:
    """``demo-YYYYmmdd-HHMMSS`` (local time): the name of a recording when no task is typed."""
    return time.strftime("demo-%Y%m%d-%H%M%S", time.localtime(now))


REALTIME_PRIORITY = 10  # SCHED_FIFO priority of the control thread when allowed (1..99)


def raise_thread_priority(thread: threading.Thread | None) -> str:
    """Best effort: give the control thread real-time scheduling (Linux ``SCHED_FIFO``) so
    that a busy machine (a browser rendering in software, other processes) does not delay its
    ticks. Needs CAP_SYS_NICE (root, or ``setcap``); returns what was done, never raises.

    The thread sleeps most of each period (a tick takes ≈ 0.3 ms of 2 ms), so it cannot starve
    the rest of the machine."""
    tid = getattr(thread, "native_id", None)
    sched = getattr(os, "sched_setscheduler", None)
    if tid is None or sched is None or not hasattr(os, "SCHED_FIFO"):
        return "normal priority (real-time scheduling not available here)"
    try:
        sched(tid, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY))
    except (PermissionError, OSError) as exc:
        return f"normal priority (real-time scheduling refused: {exc.strerror or exc})"
    return f"real-time priority (SCHED_FIFO {REALTIME_PRIORITY})"


class TeachSession:
    """Simulated robot + controller at a fixed rate, a spring hand, optional recording."""

    def __init__(
        self,
        desc: RobotDescription,
        params: ControllerParams,
        *,
        recordings_dir: Path,
        rate_hz: float = DEFAULT_RATE_HZ,
        backend: RobotBackend | None = None,
        supervisor: Any = "default",
        hand: SpringHand | None = None,
    ) -> None:
        from teachapp.runtime.loop import ControlLoop
        from teachapp.runtime.realtime import RealtimeRunner

        self.desc = desc
        self._params = params
        self.recordings_dir = Path(recordings_dir)
        self.rate_hz = float(rate_hz)
        self.hand = hand or SpringHand()
        if backend is None:
            from teachapp.robot.sim import SimulatedChimera

            backend = SimulatedChimera(desc)
        self.backend = backend
        set_operator = getattr(backend, "set_operator", None)
        if set_operator is not None:
            set_operator(self.hand)
        if supervisor == "default":
            # The safety supervisor: bias and dead band, NaN/stale input, joint speed scaling
            # (a hard pull is slowed down instead of raising a protective stop).
            from teachapp.safety.config import SafetyConfig
            from teachapp.safety.supervisor import SafetySupervisor

            supervisor = SafetySupervisor(desc, SafetyConfig(), 1.0 / self.rate_hz)
        self.supervisor = supervisor
        self.view = ViewSink(rate_hz=self.rate_hz)
        self.loop = ControlLoop(desc, params, backend, sinks=(self.view,), supervisor=supervisor)
        self.runner = RealtimeRunner(self.loop, rate_hz=self.rate_hz)
        self._recorder: Any = None
        self._recording_path: Path | None = None
        self._rec_lock = threading.Lock()
        self._started = False
        self.realtime_priority = ""
        """How the control thread is scheduled (set by :meth:`start`)."""

    # --- lifecycle ------------------------------------------------------------------------
    def start(self) -> None:
        """Connect the robot and start the control thread."""
        if self._started:
            return
        self.loop.start()
        self.runner.start()
        self._started = True
        self.realtime_priority = raise_thread_priority(self.runner.thread)

    def _call(self, fn: Any, timeout_s: float = CALL_TIMEOUT_S) -> Any:
        """Run ``fn(loop)`` on the control thread and wait for its result."""
        return self.runner.submit(fn).result(timeout=timeout_s)

    def close(self) -> Path | None:
        """Stop recording (the file is finished), release the hand, stop control; idempotent."""
        path = self.stop_recording()
        self.hand.release()
        if self._started:
            self.runner.stop()
            self.loop.close()
            self._started = False
        return path

    # --- the hand -------------------------------------------------------------------------
    def set_hand_target(self, position_world_m: Array, quat_world_xyzw: Array | None) -> None:
        """The operator's hand is at this pose (Σ_W): spring wrench = stiffness × offset."""
        self.hand.set_target(position_world_m, quat_world_xyzw)

    def release_hand(self) -> None:
        self.hand.release()

    def grab_hand(self) -> None:
        """The operator takes the hand: undo an operator stop (the robot may move again)."""
        if self.loop.halted:
            self.runner.resume()

    def stop(self) -> None:
        """Operator stop: release the hand and halt the robot (until the hand is grabbed again
        or P is pressed)."""
        self.hand.release()
        self.runner.halt()

    @property
    def halted(self) -> bool:
        return self.loop.halted

    def reset_protective_stop(self) -> None:
        """Clear a protective stop and an operator stop."""
        self._call(lambda loop: (loop.reset_protective_stop(), loop.resume()))

    # --- parameters -----------------------------------------------------------------------
    @property
    def params(self) -> ControllerParams:
        return self._params

    def set_params(self, params: ControllerParams) -> None:
        """Apply validated parameters from the next tick on."""
        self._call(lambda loop: loop.set_params(params))
        self._params = params

    # --- force-torque sensor ---------------------------------------------------------------
    def zero_ft_bias(self) -> EventRecord:
        """Tare the force-torque sensor: its last raw reading becomes the bias (on the control
        thread, between two ticks); returns the ``bias`` event, also given to every sink of the
        loop (a recording keeps it).

        Nobody may touch the tool: refused (:class:`SafetyFault`) while the hand holds it, before
        the first valid reading, without a supervisor, or for an invalid reading.
        """
        if self.hand.holding:
            raise SafetyFault("release the hand before zeroing the force-torque sensor")

        def run(loop: Any) -> EventRecord:
            sup = loop.supervisor
            if sup is None or not hasattr(sup, "zero_bias"):
                raise SafetyFault("no safety supervisor: the force-torque bias cannot be zeroed")
            raw = sup.last_raw_wrench_sensor
            if raw is None:
                raise SafetyFault("no valid force-torque reading yet: cannot zero the sensor")
            tick = loop.last_tick
            ev: EventRecord = sup.zero_bias(raw, tick.t_ns if tick is not None else None)
            loop.emit_event(ev)
            return ev

        event: EventRecord = self._call(run)
        return event

    @property
    def bias_sensor(self) -> Array | None:
        """The bias the supervisor removes, in Σ_S [N, N·m], or None without a supervisor."""
        bias = getattr(self.supervisor, "bias_sensor", None)
        return None if bias is None else np.asarray(bias, dtype=float)

    # --- waypoints ------------------------------------------------------------------------
    def mark_waypoint(self, label: str = "") -> WaypointRecord:
        """Store the current pose as a waypoint (on the control thread, between two ticks)."""
        wp: WaypointRecord = self._call(lambda loop: loop.mark_waypoint(label))
        return wp

    def remove_last_waypoint(self) -> int | None:
        """Withdraw the last waypoint (an event); its index, or None if there is none."""
        index: int | None = self._call(lambda loop: loop.remove_last_waypoint())
        return index

    @property
    def waypoints(self) -> list[WaypointRecord]:
        """Waypoints marked and not removed (a copy)."""
        return list(self.loop.waypoints)

    # --- recording ------------------------------------------------------------------------
    @property
    def recording_path(self) -> Path | None:
        """The file being written (``NAME.mcap``, written as ``NAME.mcap.part``), or None."""
        return self._recording_path

    def start_recording(self, task: str = "", note: str = "") -> Path:
        """Start a recording named after ``task`` (or :func:`default_task_name`)."""
        from teachapp.recording.paths import safe_recording_path
        from teachapp.recording.writer import DemoRecorder

        with self._rec_lock:
            if self._recorder is not None:
                raise RecordingError(f"already recording to {self._recording_path}")
            name = task.strip() or default_task_name()
            self.recordings_dir.mkdir(parents=True, exist_ok=True)
            path = safe_recording_path(self.recordings_dir, name)
            recorder = DemoRecorder.create(
                path,
                description=self.desc,
                params=self._params,
                task=task.strip(),
                note=note,
                rate_hz=None,  # every tick
            )
            self._call(lambda loop: loop.add_sink(recorder))
            self._recorder = recorder
            self._recording_path = path
            return path

    def stop_recording(self) -> Path | None:
        """Finish the recording; returns the final ``.mcap`` path, or None if not recording."""
        with self._rec_lock:
            recorder, self._recorder = self._recorder, None
            self._recording_path = None
            if recorder is None:
                return None
            self._call(lambda loop: loop.remove_sink(recorder))
            final: Path = recorder.close()
            return final
