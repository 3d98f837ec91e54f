"""Recorded runs of a program: ``teachapp run`` and ``replay --execute``, both through the one
executor :class:`teachapp.program.run.ProgramRun`.

Data flow::

    recording ─► program_of_recording ─┐
    NAME.program.json ─► load_program ─┴► ProgramRun(program, backend) ─► tick … ─► RunReport
                                                 │ TickRecords, events, a waypoint per arrival
                                                 ▼
                                           DemoRecorder (the run's recording, a fresh name)

``replay --execute`` is the program of the recording (joint moves at UR's defaults, the actions
it carries), run on the simulator from the recording's start pose with its speed scale.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import BaseModel

from teachapp.control.params import ControllerParams, zone_radii_m
from teachapp.errors import InvalidInputError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.program.from_recording import program_of_recording, program_of_waypoints
from teachapp.program.model import Program
from teachapp.program.run import (
    ProgramRun,
    RunOptions,
    RunReport,
    RunStatus,
    StepArrival,
    run_to_end,
)
from teachapp.program.validate import require_valid
from teachapp.recording.records import TickSink, WaypointRecord
from teachapp.robot.backend import RobotBackend


@dataclass
class ExecutionReport:
    """A recorded run: the executor's report and where its recording went."""

    recording: Path | None
    run: RunReport

    @property
    def arrivals(self) -> list[StepArrival]:
        return self.run.arrivals

    @property
    def duration_s(self) -> float:
        return self.run.duration_s

    @property
    def ticks(self) -> int:
        return self.run.ticks

    @property
    def max_joint_error_rad(self) -> float:
        return self.run.max_joint_error_rad

    @property
    def max_tcp_error_m(self) -> float:
        return self.run.max_tcp_error_m

    @property
    def max_base_error_m(self) -> float:
        return max((a.base_position_error_m for a in self.arrivals), default=0.0)

    @property
    def max_heading_error_rad(self) -> float:
        return max((a.base_heading_error_rad for a in self.arrivals), default=0.0)

    def summary(self) -> str:
        where = f" → {self.recording}" if self.recording else ""
        head = f"{self.run.status}: {len(self.arrivals)} moves in {self.duration_s:.2f} s{where}"
        if self.run.status is RunStatus.FAILED:
            head += f" ({self.run.failure})"
        return (
            f"{head}; worst arrival: joints {self.max_joint_error_rad:.2e} rad, "
            f"TCP {self.max_tcp_error_m * 1e3:.3f} mm, "
            f"base {self.max_base_error_m * 1e3:.3f} mm / {self.max_heading_error_rad:.2e} rad"
        )


def run_program(
    backend: RobotBackend,
    program: Program,
    *,
    options: RunOptions | None = None,
    sink: TickSink | None = None,
    params: ControllerParams | None = None,
    progress: Callable[[str], None] | None = None,
    on_wait: Callable[[ProgramRun], None] | None = None,
) -> RunReport:
    """Run ``program`` on ``backend`` (connected, where the run starts) to its end."""
    run = ProgramRun(program, backend, options, sink=sink, params=params)
    return run_to_end(run, progress=progress, on_wait=on_wait)


def run_waypoints(
    backend: RobotBackend,
    desc: RobotDescription,
    waypoints: Sequence[WaypointRecord],
    *,
    speed: float = 1.0,
    sink: TickSink | None = None,
) -> RunReport:
    """Run the program of ``waypoints`` (joint moves at UR's defaults, their actions)."""
    program = program_of_waypoints(waypoints, name="waypoints", robot=desc)
    return run_program(backend, program, options=RunOptions(speed=speed), sink=sink)


def _params_model(params: dict[str, object]) -> BaseModel | None:
    """The recording's controller parameters as a model again (None if they do not validate)."""
    try:
        return ControllerParams.model_validate(params)
    except ValueError:
        return None


def record_run(
    program: Program,
    backend: RobotBackend,
    out: Path,
    *,
    options: RunOptions,
    params: ControllerParams | None = None,
    note: str,
    metadata: dict[str, str],
    progress: Callable[[str], None] | None = None,
    on_wait: Callable[[ProgramRun], None] | None = None,
    real_time: bool = False,
    on_end: Callable[[], None] | None = None,
) -> ExecutionReport:
    """Run ``program`` on ``backend`` (connected) and record the run to ``out`` (a new file).
    An invalid program is refused before the file is created. ``real_time``: the backend is a
    real robot paced by the wall clock: the recorder never makes a tick wait (a full queue
    drops and counts ticks) instead of pacing the run to the writer. ``on_end()`` is called as
    soon as the run is over (also on an exception), before the recording is closed: a real
    robot's connection ends at once instead of waiting for the writer (a UR's watchdog would
    stop its script meanwhile)."""
    from teachapp.recording.writer import DemoRecorder

    q_start = np.asarray(backend.read_state().q_rad, float)
    require_valid(program, params=params, q_start_rad=q_start, origin=f"program {program.name!r}")

    recorder = DemoRecorder.create(
        out,
        description=program.robot,
        params=params,
        task=program.name,
        note=note,
        metadata={"program": program.name, "speed": repr(options.speed), **metadata},
        # A simulation runs faster than real time: never drop a tick; a robot never waits.
        blocking=not real_time,
    )
    try:
        report = run_program(
            backend,
            program,
            options=options,
            sink=recorder,
            params=params,
            progress=progress,
            on_wait=on_wait,
        )
    finally:
        try:
            if on_end is not None:
                on_end()
        finally:
            path = recorder.close()
    return ExecutionReport(recording=path, run=report)


def execute_recording(
    recording: Path,
    *,
    out: Path | None = None,
    speed_scale: float = 1.0,
    progress: Callable[[str], None] | None = None,
) -> ExecutionReport:
    """``replay --execute``: run the program of ``recording`` on the simulator from the
    recording's start pose, and record it to ``out`` (default ``NAME-replay.mcap``, fresh)."""
    from teachapp.recording.paths import safe_recording_path
    from teachapp.recording.reader import load_recording
    from teachapp.robot.sim import SimulatedChimera

    recording = Path(recording)
    if progress:
        progress(f"loading {recording} …")
    rec = load_recording(recording)
    program = program_of_recording(recording)
    if not rec.ticks and not program.moves():
        raise InvalidInputError(f"{recording} has no waypoints: there is no program to execute")
    first = program.moves()[0][1]
    start = rec.ticks[0] if rec.ticks else None
    q0 = np.array(start.q_rad if start is not None else first.q_rad, float)
    b0 = np.array(start.base_pose_world if start is not None else first.base_tuple(), float)
    sim = SimulatedChimera(rec.description(), q0_rad=q0, base_pose0_world=b0)
    sim.connect()
    params_dict = rec.params_dict()
    r_i, r_o = zone_radii_m(params_dict)
    if out is None:
        stem = recording.name.removesuffix(".part").removesuffix(".mcap")
        out = safe_recording_path(recording.parent, f"{stem}-replay")
    model = _params_model(params_dict)
    params = model if isinstance(model, ControllerParams) else None
    if params is None:
        params = ControllerParams().model_copy(update={"r_inner_m": r_i, "r_outer_m": r_o})
    if progress:
        progress(f"executing {len(program.moves())} moves on the simulator …")
    return record_run(
        program,
        sim,
        out,
        options=RunOptions(speed=speed_scale),
        params=params,
        note=f"replay --execute of {recording.name}",
        metadata={"replay_of": recording.name, "speed_scale": repr(speed_scale)},
        progress=progress,
    )
