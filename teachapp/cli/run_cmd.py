"""``teachapp run``: run a task program on the simulated robot, or a UR, and record the run.

Example::

    teachapp simulate pick-place --out recordings/pick.mcap
    teachapp export recordings/pick.mcap --format program --out pick.program.json
    teachapp run pick.program.json --speed 0.5 --out recordings/pick-run.mcap
    teachapp run pick.program.json --step          # Enter: next step, q + Enter: stop
    teachapp run pick.program.json --robot ur --ur-host 192.168.1.10 --speed 0.25
    teachapp run pick.program.json --robot ur --ur-host 192.168.1.10 --mir-host 192.168.12.20

The program is validated first (an invalid one: one line, exit code 2, nothing moves). The
simulator starts where the program's source recording started if that file is beside the
program, else at the standard start pose on the first move's base pose; a part of the declared
mass lies where the first gripper close happens, so the simulated gripper really picks it up.
Ctrl+C stops the robot (the run is recorded up to there).

``--robot ur`` (docs/programs.md, "Running on a UR"): the same executor on
:class:`~teachapp.robot.ur.backend.URBackend` over ur_rtde, paced to the UR's 2 ms period
(:class:`~teachapp.runtime.paced.PacedBackend`); the gripper is the program's tool output
(``gripper.tool_output`` at ``gripper.close_value``), a set-output step the tool (0–1) or cabinet
(standard, 0–7) digital output. Refused with one line before anything moves: a robot that does not
answer or is not ready (:meth:`URBackend.connect`), a gripper driven by URScript lines, and on a
fixed base (no ``--mir-host``) a move whose base pose differs from the first move's: the fixed
arm's base stands at the first move's base pose.
"""

from __future__ import annotations

import os
import sys
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from teachapp.cli.robot_options import (
    ENABLE_INPUT,
    MIR_HOST,
    MIR_PORT,
    UR_HOST,
    check_robot_options,
)
from teachapp.errors import InvalidInputError, TeachappError

if TYPE_CHECKING:
    from teachapp.program.model import Program
    from teachapp.robot.ur.backend import URBackend


def register(app: typer.Typer) -> None:
    """Add ``run`` to ``app``."""

    @app.command("run")
    def run(
        file: Path = typer.Argument(..., help="A program (.program.json) or a recording (.mcap)."),
        robot: str = typer.Option(
            "sim",
            "--robot",
            help="sim (default) or ur (a UR e-series over RTDE at --ur-host; on a MiR with "
            "--mir-host).",
        ),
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
        ur_host: str | None = UR_HOST,
        mir_host: str | None = MIR_HOST,
        mir_port: int = MIR_PORT,
        enable_input: int | None = ENABLE_INPUT,
    ) -> None:
        """Run a program on the simulated robot (or a UR with --robot ur) and record it with
        each step's arrival error.

        A slow, announced move to the first pose; the base driven between arm moves and the
        arm re-based on the base pose reached; gripper and outputs executed (on a UR: its tool
        and cabinet digital outputs).

        Example: teachapp run pick.program.json --speed 0.5 --out recordings/pick-run.mcap
        """
        from teachapp.program.execute import record_run
        from teachapp.program.run import RunOptions, RunStatus, check_speed
        from teachapp.recording.paths import safe_recording_path

        check_robot_options(robot, ur_host, mir_host, mir_port, enable_input)
        check_speed(speed)
        program, start = _load(file)
        if robot == "ur":
            _refuse_on_ur(program, fixed_base=mir_host is None)
        replace: Path | None = None
        if out is not None and out.exists():
            if not force:
                raise InvalidInputError(f"{out} exists; pass --force to overwrite it")
            replace, out = out, safe_recording_path(out.parent, out.name + ".new")
        if out is None:
            out = safe_recording_path(file.parent, f"{program.name}-run")
        echo = lambda s: typer.echo(s, err=True)  # noqa: E731
        ur: URBackend | None = None
        on_end = None
        if robot == "ur":
            assert ur_host is not None
            helpers = _real_time_helpers()  # before connect: its threads inherit it
            ur = _ur(program, ur_host, mir_host, mir_port, enable_input, echo)
            backend: Any = _paced_real_time(ur, echo, helpers)
            on_wait: Any = _StepKeys().on_wait if step else None  # reads stdin only with --step
            metadata = {"run_of": file.name, "robot": f"ur {ur_host}"}
            on_end = partial(_end_on_ur, ur, backend, echo)
        else:
            backend = _simulator(program, start)
            backend.connect()
            on_wait, metadata = _wait_for_enter, {"run_of": file.name}
        try:
            report = record_run(
                program,
                backend,
                out,
                options=RunOptions(speed=speed, single_step=step),
                note=f"teachapp run of {file.name}",
                metadata=metadata,
                progress=echo,
                on_wait=on_wait if step else None,
                real_time=ur is not None,
                on_end=on_end,
            )
        except KeyboardInterrupt:
            backend.stop()
            raise
        finally:
            if ur is not None:
                ur.disconnect()  # idempotent: on_end disconnected it already
        if replace is not None and report.recording is not None:
            os.replace(report.recording, replace)
            report.recording = replace
        typer.echo(report.summary())
        if report.run.status is not RunStatus.FINISHED:
            raise typer.Exit(1)


def _wait_for_enter(run: Any) -> None:
    """Single-step on the simulator: wait for Enter (its clock stands still meanwhile)."""
    sys.stderr.write("Enter: next step, q + Enter: stop > ")
    sys.stderr.flush()
    line = sys.stdin.readline()
    if line.strip().lower().startswith("q") or line == "":
        run.stop()
    else:
        run.next_step()


class _StepKeys:
    """Single-step on a real robot: the lines typed, read on a thread of their own, so that
    the run keeps commanding the robot (holding it; the UR's watchdog) while it waits."""

    def __init__(self) -> None:
        import queue
        import threading

        self._lines: queue.SimpleQueue[str] = queue.SimpleQueue()
        self._prompted = False
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in sys.stdin:
            self._lines.put(line)
        self._lines.put("")  # end of input: stop

    def on_wait(self, run: Any) -> None:
        import queue

        if not self._prompted:
            sys.stderr.write("Enter: next step, q + Enter: stop > ")
            sys.stderr.flush()
            self._prompted = True
        try:
            line = self._lines.get_nowait()
        except queue.Empty:
            return
        self._prompted = False
        if line.strip().lower().startswith("q") or line == "":
            run.stop()
        else:
            run.next_step()


def _refuse_on_ur(program: Program, *, fixed_base: bool) -> None:
    """InvalidInputError (one line) for what ``run --robot ur`` cannot execute (module doc)."""
    from teachapp.program.model import GripperStep
    from teachapp.program.trajectory import base_moves, base_offset

    g = program.gripper
    if (g.close_script or g.open_script) and any(isinstance(s, GripperStep) for s in program.steps):
        raise InvalidInputError(
            f"program {program.name!r}: its gripper is driven by URScript lines "
            "(gripper.close_script / open_script), which run only inside a PolyScope program; "
            "run --robot ur drives it by gripper.tool_output: clear the scripts, or export the "
            "program with --format urscript"
        )
    moves = program.moves()
    if not fixed_base or not moves:
        return
    i0, first = moves[0]
    b0 = first.base_tuple()
    for i, move in moves[1:]:
        b = move.base_tuple()
        if base_moves(b0, b):
            d_m, d_rad = base_offset(b0, b)
            raise InvalidInputError(
                f"program {program.name!r}: step {i} moves the base ({100 * d_m:.1f} cm, "
                f"{d_rad:.3f} rad from step {i0}'s base pose) and the UR has no base here: "
                "give --mir-host for the MiR, or run a program taught with a fixed base"
            )


def _ur(
    program: Program,
    ur_host: str,
    mir_host: str | None,
    mir_port: int,
    enable_input: int | None,
    echo: Any,
) -> URBackend:
    """The UR backend of the run, connected (RobotError, one line, when it cannot be)."""
    from teachapp.robot.ur.backend import URBackend, ur_mir_backend
    from teachapp.robot.ur.setup import URSetup

    g = program.gripper
    setup = URSetup(
        host=ur_host,
        payload_kg=program.payload_kg,
        enable_input=enable_input,
        digital_outputs=True,
        gripper_tool_output=g.tool_output,
        gripper_close_value=g.close_value,
        part_mass_kg=program.part_mass_kg,
    )
    if mir_host is None:
        moves = program.moves()
        pose = moves[0][1].base_tuple() if moves else (0.0, 0.0, 0.0)
        backend = URBackend(program.robot, setup, fixed_base_pose_world=pose)
        where = f"the UR at {ur_host} (fixed base)"
    else:
        backend = ur_mir_backend(setup, mir_host, mir_port, program.robot)
        where = f"the UR at {ur_host} on the MiR at {mir_host}:{mir_port}"
    echo(f"connecting to {where} …")
    backend.connect()
    echo(
        f"connected: PolyScope {backend.version}; gripper: tool output {g.tool_output} "
        f"({int(g.close_value)} closes it)"
    )
    if enable_input is None:
        echo(
            "⚠ no enabling input: the program moves the robot without an enabling device held "
            "(wire one to a digital input and pass --enable-input N)"
        )
    else:
        echo(f"enabling input: digital input {enable_input}: hold it for the robot to move")
    return backend


def _real_time_helpers() -> str:
    """This thread at the helper threads' real-time priority, so that the threads the
    connection starts (ur_rtde's, the MiR's rosbridge client's) inherit it, as in the control
    process of ``serve``: a normal thread preempted while it holds the interpreter lock would
    stall the commanding thread past the UR's watchdog (priority inversion)."""
    from teachapp.runtime.priority import HELPER_PRIORITY, set_fifo_priority

    if sys.getswitchinterval() > 0.0005:
        sys.setswitchinterval(0.0005)  # another thread gives the interpreter back within 0.5 ms
    return set_fifo_priority(0, HELPER_PRIORITY)


def _paced_real_time(backend: Any, echo: Any, helpers: str) -> Any:
    """``backend`` paced to its period, on this thread at the control thread's priority."""
    import gc

    from teachapp.runtime.paced import PacedBackend
    from teachapp.runtime.priority import CONTROL_PRIORITY, set_fifo_priority

    # Everything built so far (the program, the models, the connection) lives as long as the run:
    # out of the collector's sight, so that a full collection (the interpreter lock held) walks
    # only what came after and cannot hold up a command (as in serve's control process).
    gc.collect()
    gc.freeze()
    echo(f"control: {set_fifo_priority(0, CONTROL_PRIORITY)}; connection threads: {helpers}")
    return PacedBackend(backend)


def _end_on_ur(ur: URBackend, paced: Any, echo: Any) -> None:
    """The run is over: say what it left set and how regular the commands were, disconnect
    (the control script ends, before its watchdog would stop it)."""
    try:
        ur.read_state()
    except TeachappError:
        pass
    echo(
        f"UR digital outputs at the end: {_outputs_text(ur.digital_output_bits)}; longest gap "
        f"between two commands {1e3 * paced.longest_gap_s:.0f} ms (the watchdog stops the UR's "
        f"script after {1e3 / ur.setup.watchdog_hz:.0f} ms)"
    )
    ur.disconnect()


def _outputs_text(bits: int) -> str:
    """``tool 0=…, 1=…; cabinet 0..7 = ……`` of ``actual_digital_output_bits``."""
    from teachapp.robot.ur.setup import DIGITAL_OUTPUTS

    parts = []
    for target, (first, count) in DIGITAL_OUTPUTS.items():
        levels = "".join(str((bits >> (first + i)) & 1) for i in range(count))
        parts.append(f"{target} 0..{count - 1} = {levels}")
    return "; ".join(parts)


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
