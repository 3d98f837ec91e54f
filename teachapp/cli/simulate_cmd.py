"""``teachapp simulate`` and ``teachapp plot``: the paper's experiments on the simulated CHIMERA.

Example::

    teachapp simulate straight-pull --out recordings/pull.mcap
    teachapp simulate elbow --no-guards --out recordings/elbow-noguards.mcap
    teachapp simulate pick-place --out recordings/pick-place.mcap   # a task with the gripper
    teachapp plot recordings/pull.mcap --out plots/

``simulate`` runs one scripted demonstration (headless, or at wall-clock pace with
``--realtime``), writes it as a recording and prints a one-line summary. ``plot`` draws the
signals of the paper's Figures 5–8 and 10 from a recording as PNG files.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from teachapp.cli.startup import startup_done
from teachapp.errors import InvalidInputError
from teachapp.kinematics.arm_models import DEFAULT_MODEL, MODEL_NAMES

if TYPE_CHECKING:
    import numpy as np

    from teachapp.control.params import ControllerParams
    from teachapp.kinematics.mobile_manipulator import RobotDescription

DEFAULT_RECORDINGS = Path("recordings")
"""Where ``simulate`` writes without ``--out`` (relative to the working directory; made if
missing)."""
_SCENARIO_HELP = "straight-pull, straight-push, curved-pull, elbow, wrist or pick-place."


def register(app: typer.Typer) -> None:
    """Add ``simulate`` and ``plot`` to ``app``."""

    @app.command("simulate")
    def simulate(
        scenario: str = typer.Argument(..., help=f"Scenario: {_SCENARIO_HELP}"),
        out: Path | None = typer.Option(
            None,
            "--out",
            help="Recording to write (FILE.mcap; never overwritten). "
            "Default: recordings/SCENARIO.mcap (the folder made if missing; a fresh name if "
            "taken).",
        ),
        no_guards: bool = typer.Option(
            False, "--no-guards", help="Turn the elbow and wrist guards off (Fig. 8b, 10b)."
        ),
        model: str = typer.Option(
            DEFAULT_MODEL, "--model", help=f"Arm model: {', '.join(MODEL_NAMES)} or a file."
        ),
        params: Path | None = typer.Option(
            None, "--params", help="Controller parameters (TOML); Table 1 defaults otherwise."
        ),
        realtime: bool = typer.Option(
            False, "--realtime", help="Run at wall-clock pace (500 Hz) instead of headless."
        ),
        rosbag2: bool = typer.Option(
            False, "--rosbag2", help="Also write a rosbag2 metadata.yaml next to the recording."
        ),
        timing: bool = typer.Option(
            False,
            "--timing",
            help="Also print the start-up time to the first tick and the tick's median/p99.",
        ),
    ) -> None:
        """Run one scripted demonstration of the paper and record it.

        Example: teachapp simulate straight-pull --out recordings/pull.mcap
        """
        from teachapp.control.params import ControllerParams, load_params
        from teachapp.kinematics.mobile_manipulator import RobotDescription
        from teachapp.recording.metadata import part_mass_metadata
        from teachapp.recording.paths import safe_recording_path
        from teachapp.recording.writer import DemoRecorder
        from teachapp.scenarios.definitions import SCENARIO_NAMES, SCENARIOS
        from teachapp.scenarios.runner import run_scenario, scenario_params

        if scenario not in SCENARIOS:
            raise InvalidInputError(
                f"unknown scenario {scenario!r}; valid: {', '.join(SCENARIO_NAMES)}"
            )
        desc = RobotDescription.named(model)
        base_params = load_params(params) if params is not None else ControllerParams()
        run_params = scenario_params(base_params, guards=not no_guards)
        suffix = "-noguards" if no_guards else ""
        if out is None:  # the default folder is made as `serve` makes its own
            DEFAULT_RECORDINGS.mkdir(parents=True, exist_ok=True)
            path = safe_recording_path(DEFAULT_RECORDINGS, scenario + suffix)
        elif out.exists() or out.is_symlink():
            raise InvalidInputError(f"{out} exists; a recording is never overwritten")
        else:
            path = out
        info = SCENARIOS[scenario]
        setup = info.build(desc)
        part_mass_kg = setup.part_mass_kg
        _warn_if_start_outside_ring(desc, setup.q0_rad, run_params)
        recorder = DemoRecorder.create(
            path,
            description=desc,
            params=run_params,
            task=scenario,
            note=f"simulated: {info.description} ({info.paper})",
            metadata={
                "scenario": scenario,
                "guards": str(not no_guards),
                "realtime": str(realtime),
                **part_mass_metadata(part_mass_kg),
            },
        )

        def progress(t_s: float, duration_s: float) -> None:
            sys.stderr.write(f"\r  t = {t_s:5.1f} / {duration_s:.1f} s")
            sys.stderr.flush()

        startup_done()  # the run collects garbage again (teachapp.cli.startup)
        try:
            result = run_scenario(
                scenario,
                guards=not no_guards,
                params=run_params,
                realtime=realtime,
                sinks=[recorder],
                progress=progress,
                desc=desc,
            )
        finally:
            sys.stderr.write("\n")
            written = recorder.close()
        typer.echo(result.summary())
        if result.jitter is not None:
            typer.echo(f"timing: {result.jitter.summary()}")
        if timing:
            typer.echo(f"timing: {_timing_line(result.first_tick_unix_s, result.tick_wall_ns)}")
        typer.echo(f"wrote {written}")
        if rosbag2:
            from teachapp.recording.rosbag2 import write_rosbag2_metadata

            typer.echo(f"wrote {write_rosbag2_metadata(written)}")

    @app.command("plot")
    def plot(
        recording: Path = typer.Argument(..., help="A recording (FILE.mcap)."),
        out: Path = typer.Option(Path("plots"), "--out", help="Directory for the PNG files."),
    ) -> None:
        """Draw the signals of the paper's Figures 5-8 and 10 from a recording.

        Example: teachapp plot recordings/pull.mcap --out plots/
        """
        from teachapp.scenarios.plots import plot_recording

        if not recording.is_file():
            raise InvalidInputError(f"{recording} is not a file; give a recording (FILE.mcap)")
        for path in plot_recording(recording, out):
            typer.echo(f"wrote {path}")


def _warn_if_start_outside_ring(
    desc: RobotDescription, q0_rad: np.ndarray, params: ControllerParams
) -> None:
    """Say so when the scripted start pose ``q0_rad`` is not in UR-Mode for this arm (Table 1
    is UR10's)."""
    import math

    from teachapp.kinematics.mobile_manipulator import ArmKinematics

    u = ArmKinematics(desc).update(q0_rad).p_ee_arm_m
    r = math.hypot(float(u[0]), float(u[1]))
    if not params.r_inner_m <= r <= params.r_outer_m:
        sys.stderr.write(
            f"note: on {desc.arm.name} the start pose has r = {r:.2f} m, outside the ring "
            f"[{params.r_inner_m}, {params.r_outer_m}] m of Table 1 (made for the UR10); "
            "pass --params with r_inner_m / r_outer_m that suit this arm\n"
        )


def _timing_line(first_tick_unix_s: float, tick_wall_ns: list[int]) -> str:
    """``start-up … s to the first tick (…); tick median … µs, p99 … µs over N ticks``.

    Start-up counts from the process's start as the kernel recorded it (Linux, 10 ms steps);
    the first tick's Unix time is printed too, for a caller that timed the start itself.
    """
    parts = []
    started = _process_start_unix_s()
    if started is not None:
        parts.append(f"start-up {first_tick_unix_s - started:.3f} s to the first tick")
    parts.append(f"first tick at unix {first_tick_unix_s:.6f} s")
    if tick_wall_ns:
        ticks = sorted(tick_wall_ns)
        median = ticks[len(ticks) // 2] / 1e3
        p99 = ticks[min(len(ticks) - 1, round(0.99 * (len(ticks) - 1)))] / 1e3
        parts.append(
            f"tick median {median:.1f} µs, p99 {p99:.1f} µs over {len(ticks)} ticks "
            "(wall clock, sinks included)"
        )
    return "; ".join(parts)


def _process_start_unix_s() -> float | None:
    """When this process started (Unix time [s]) from /proc, or None where there is none."""
    import os
    import time

    try:
        with open(f"/proc/{os.getpid()}/stat", encoding="ascii") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        start_ticks = int(fields[19])  # field 22 of stat(5): start time after boot [clock ticks]
        hz = os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None
    boot_elapsed_s = time.clock_gettime(time.CLOCK_BOOTTIME)
    return time.time() - boot_elapsed_s + start_ticks / hz
