"""``teachapp run``: run a task program on the simulated robot and record the run.

Example::

    teachapp simulate pick-place --out recordings/pick.mcap
    teachapp export recordings/pick.mcap --format program --out pick.program.json
    teachapp run pick.program.json --speed 0.5 --out recordings/pick-run.mcap
    teachapp run pick.program.json --step          # Enter: next step, q + Enter: stop

The program is validated first (an invalid one: one line, exit code 2, nothing moves). The
simulator starts where the program's source recording started if that file is beside the
program, else at the standard start pose on the first move's base pose; a part of the declared
mass lies where the first gripper close happens, so the simulated gripper really picks it up.
Ctrl+C stops the robot (the run is recorded up to there).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from teachapp.errors import InvalidInputError

if TYPE_CHECKING:
    from teachapp.program.model import Program

ROBOTS = ("sim", "ur")


def register(app: typer.Typer) -> None:
    """Add ``run`` to ``app``."""

    @app.command("run")
    def run(
        file: Path = typer.Argument(..., help="A program (.program.json) or a recording (.mcap)."),
        robot: str = typer.Option("sim", "--robot", help="sim (default) or ur (not yet)."),
        speed: float = typer.Option(
            1.0,
            "--speed",
            help="Fraction (0, 1] of each step's own speed and acceleration (joint moves "
            "rad/s, linear moves m/s).",
        ),
        step: bool = typer.Option(
            False, "--step", help="Single-step: wait for Enter before each next step."
        ),
        out: Path | None = typer.Option(
            None, "--out", "-o", help="The run's recording (default: NAME-run.mcap, fresh)."
        ),
        force: bool = typer.Option(False, "--force", help="Overwrite --out if it exists."),
    ) -> None:
        """Run a program on the simulated robot and record it with each step's arrival error.

        A slow, announced move to the first pose; the base driven between arm moves and the
        arm re-based on the base pose reached; gripper and outputs executed.

        Example: teachapp run pick.program.json --speed 0.5 --out recordings/pick-run.mcap
        """
        from teachapp.program.execute import record_run
        from teachapp.program.run import RunOptions, RunStatus, check_speed
        from teachapp.recording.paths import safe_recording_path

        if robot not in ROBOTS:
            raise InvalidInputError(f"--robot {robot!r}: one of {', '.join(ROBOTS)}")
        check_speed(speed)
        program, start = _load(file)
        if robot == "ur":
            raise InvalidInputError(
                "run --robot ur is not available yet: executing a program on the UR backend "
                "(tool outputs, the MiR) is not finished; export it with --format urscript "
                "and run that on the controller"
            )
        replace: Path | None = None
        if out is not None and out.exists():
            if not force:
                raise InvalidInputError(f"{out} exists; pass --force to overwrite it")
            replace, out = out, safe_recording_path(out.parent, out.name + ".new")
        if out is None:
            out = safe_recording_path(file.parent, f"{program.name}-run")
        backend = _simulator(program, start)
        backend.connect()
        echo = lambda s: typer.echo(s, err=True)  # noqa: E731

        def on_wait(run: Any) -> None:
            sys.stderr.write("Enter: next step, q + Enter: stop > ")
            sys.stderr.flush()
            line = sys.stdin.readline()
            if line.strip().lower().startswith("q") or line == "":
                run.stop()
            else:
                run.next_step()

        try:
            report = record_run(
                program,
                backend,
                out,
                options=RunOptions(speed=speed, single_step=step),
                note=f"teachapp run of {file.name}",
                metadata={"run_of": file.name},
                progress=echo,
                on_wait=on_wait if step else None,
            )
        except KeyboardInterrupt:
            backend.stop()
            raise
        if replace is not None and report.recording is not None:
            os.replace(report.recording, replace)
            report.recording = replace
        typer.echo(report.summary())
        if report.run.status is not RunStatus.FINISHED:
            raise typer.Exit(1)


def _load(file: Path) -> tuple[Program, tuple[Any, Any] | None]:
    """The program of ``file`` and the start pose of its source recording (if beside it)."""
    from teachapp.program.from_recording import program_of_recording, start_pose_of_recording
    from teachapp.program.model import load_program

    if file.name.endswith(".json"):
        program = load_program(file)
        source = file.parent / program.source if program.source else None
        start = None
        if source is not None and source.name.endswith(".mcap") and source.is_file():
            start = start_pose_of_recording(source)
        return program, start
    if not file.is_file():
        raise InvalidInputError(f"{file} is not a file; give a .program.json or a .mcap")
    return program_of_recording(file), start_pose_of_recording(file)


def _simulator(program: Program, start: tuple[Any, Any] | None) -> Any:
    """The simulated robot at the start pose, with the program's part where it is picked up."""
    import numpy as np

    from teachapp.program.model import GripperStep, MoveStep
    from teachapp.program.run import taught_tcp_world
    from teachapp.robot.sim import SimPart, SimulatedChimera, start_pose_behind

    desc = program.robot
    first = program.moves()[0][1] if program.moves() else None
    if start is not None:
        q0, b0 = start
    else:
        q0 = start_pose_behind(desc)
        b0 = np.array(first.base_tuple()) if first is not None else np.zeros(3)
    part = None
    last_move: MoveStep | None = None
    for s in program.steps:
        if isinstance(s, MoveStep):
            last_move = s
        elif isinstance(s, GripperStep) and s.action == "close" and last_move is not None:
            p, _ = taught_tcp_world(program, last_move)
            part = SimPart(
                mass_kg=program.part_mass_kg,
                position_world_m=(float(p[0]), float(p[1]), float(p[2])),
            )
            break
    return SimulatedChimera(desc, q0_rad=np.asarray(q0, float), base_pose0_world=b0, part=part)
