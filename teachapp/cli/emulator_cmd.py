"""``teachapp emulator``: protocol-level emulators of robot controllers (test doubles).

Example::

    teachapp emulator ur --host 127.0.0.2 --hand-wrench 0,0,-20,0,0,0@2-4 \
        --inject protective-stop@10
"""

from __future__ import annotations

import typer

emulator_app = typer.Typer(
    name="emulator",
    help="Emulators of robot controllers' published protocols, with their own rules (not robots).",
    no_args_is_help=True,
)


@emulator_app.command("ur")
def ur(
    host: str = typer.Option("127.0.0.1", "--host", help="Address to listen on (fixed UR ports)."),
    model: str = typer.Option("ur10e", "--model", help="Arm model (ur3e, ur5e, ur10e, ...)."),
    controller: str = typer.Option(
        "5.15", "--controller", help="5.15 (e-series, 500 Hz, FT sensor) or 3.15 (CB3, 125 Hz)."
    ),
    hand_wrench: list[str] = typer.Option(
        [],
        "--hand-wrench",
        help="FX,FY,FZ,TX,TY,TZ@T0-T1: a wrench on the tool in the arm base frame at the TCP "
        "[N, N·m] during T0..T1 s after start (repeatable).",
    ),
    inject: list[str] = typer.Option(
        [],
        "--inject",
        help="EVENT@T: protective-stop, safeguard-stop, emergency-stop, local-mode, "
        "connection-drop, reduced-mode, fault, program-stop, speed-slider, freedrive, "
        "outputs-frozen, or "
        "inputN=on|off (digital input N held or released; repeatable).",
    ),
    clock: str = typer.Option(
        "start",
        "--clock",
        help="start or program: --hand-wrench and --inject times count from the emulator's "
        "start or from the first control program's start.",
    ),
) -> None:
    """A UR controller EMULATOR: RTDE 30004, dashboard 29999, script port 30003, with its own
    rules (docs/hardware.md). Runs until Ctrl-C.

    Example: teachapp emulator ur --host 127.0.0.2 --controller 3.15
    """
    from teachapp.emulators.ur.__main__ import build_config, run

    run(build_config(host, model, controller, hand_wrench, inject, clock))


def register(app: typer.Typer) -> None:
    """Add ``emulator`` (``ur``, and ``mir`` of :mod:`teachapp.cli.emulator_mir_cmd`)."""
    from teachapp.cli import emulator_mir_cmd

    emulator_mir_cmd.register(emulator_app)
    app.add_typer(emulator_app, name="emulator")
