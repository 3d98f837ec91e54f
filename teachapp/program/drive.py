"""A program run as a drive of the control loop: how the page runs a program.

``teachapp run`` ticks a :class:`~teachapp.program.run.ProgramRun` in its own loop; the page's
robot is ticked by the control process's loop, so the page hands that loop a drive
(:mod:`teachapp.runtime.drive`) that ticks the same ProgramRun, one control period at a time::

    page ──StartDrive(partial(program_drive, program, options, params))──▶ control process
            builds ProgramDrive(ProgramRun(program, supervised backend, options, sink=loop))
            ticks it instead of the controller until it is over

The program is validated on the page, from the robot's pose, before it is sent
(:func:`teachapp.program.validate.require_valid`, the same check ``run`` makes), so the control
thread does not plan the whole program between two ticks.
"""

from __future__ import annotations

import functools

from teachapp.control.params import ControllerParams
from teachapp.program.model import Program
from teachapp.program.run import FINISHED_STATES, ProgramRun, RunOptions
from teachapp.recording.records import TickSink
from teachapp.robot.backend import RobotBackend
from teachapp.runtime.drive import DriveFactory, DriveState


class ProgramDrive:
    """A :class:`ProgramRun` seen as a :class:`~teachapp.runtime.control_protocol.Drive`."""

    def __init__(self, run: ProgramRun) -> None:
        self.run = run
        self._text = ""

    def start(self) -> None:
        self.run.start()
        self._take_text()

    def tick(self) -> None:
        self.run.tick()
        self._take_text()

    def _take_text(self) -> None:
        events = self.run.take_events()
        if events:
            self._text = events[-1].text

    def state(self) -> DriveState:
        run = self.run
        return DriveState(
            status=str(run.status),
            finished=run.status in FINISHED_STATES,
            step_index=run.current_step,
            speed=run.speed,
            text=self._text,
        )

    def next_step(self) -> None:
        self.run.next_step()

    def stop(self) -> None:
        self.run.stop()
        self._take_text()

    def set_speed(self, fraction: float) -> None:
        self.run.set_speed(fraction)
        self._take_text()


def program_drive(
    program: Program,
    options: RunOptions,
    params: ControllerParams,
    backend: RobotBackend,
    sink: TickSink,
) -> ProgramDrive:
    """The drive of ``program`` on ``backend`` (a :data:`DriveFactory` once the first three
    arguments are bound: :func:`program_drive_factory`). Validated by the caller already."""
    return ProgramDrive(
        ProgramRun(program, backend, options, sink=sink, params=params, validate=False)
    )


def program_drive_factory(
    program: Program, options: RunOptions, params: ControllerParams
) -> DriveFactory:
    """A picklable factory of :func:`program_drive` (it travels to the control process)."""
    return functools.partial(program_drive, program, options, params)


__all__ = ["ProgramDrive", "program_drive", "program_drive_factory"]
