"""The real-robot options of ``serve`` and ``run`` (``--robot ur``): one definition each.

Example::

    teachapp serve --robot ur --ur-host 192.168.1.10 --mir-host 192.168.12.20 --enable-input 3
    teachapp run pick.program.json --robot ur --ur-host 192.168.1.10 --enable-input 3

A command declares the options by these defaults (``ur_host: str | None = UR_HOST``) and checks
them with :func:`check_robot_options` (one line, exit code 2, naming the option).
"""

from __future__ import annotations

from typing import Any

import typer

from teachapp.errors import InvalidInputError

ROBOTS = ("sim", "ur")

UR_HOST: Any = typer.Option(None, "--ur-host", help="UR controller address.")
MIR_HOST: Any = typer.Option(
    None,
    "--mir-host",
    help="MiR base address (rosbridge): the UR on the base; without it the UR is a fixed-base arm.",
)
MIR_PORT: Any = typer.Option(9090, "--mir-port", help="The MiR's rosbridge port.")
ENABLE_INPUT: Any = typer.Option(
    None,
    "--enable-input",
    help="UR digital input N (0-7 standard, 8-15 configurable, 16-17 tool) that must be held "
    "for the robot to move (hand guiding, a program run); without it a warning is shown.",
)

OUTPUTS: Any = typer.Option(
    False,
    "--outputs",
    help="Open the UR's digital outputs (ur_rtde's IO interface), so that a program run from "
    "the page switches them.",
)
GRIPPER_TOOL_OUTPUT: Any = typer.Option(
    None,
    "--gripper-tool-output",
    help="The UR tool output (0 or 1) that drives the gripper: G and a program's gripper steps "
    "switch it, and the UR's payload follows the declared part mass (implies --outputs).",
)
GRIPPER_CLOSE_LEVEL: Any = typer.Option(
    None,
    "--gripper-close-level",
    help="The level (0 or 1) of --gripper-tool-output that closes the gripper (default 1).",
)

NO_ENABLE_INPUT_WARNING = (
    "⚠ no enabling input: hand guiding moves the robot whenever the force-torque sensor "
    "measures a force (wire an enabling device to a digital input and pass --enable-input N)"
)


def check_robot_options(
    robot: str,
    ur_host: str | None,
    mir_host: str | None,
    mir_port: int,
    enable_input: int | None,
) -> None:
    """Raise InvalidInputError (one line naming the option) for a bad combination."""
    from teachapp.robot.ur.setup import ENABLE_INPUT_MAX

    if not 0 < mir_port <= 65535:
        raise InvalidInputError(f"--mir-port {mir_port}: must be 1..65535")
    if robot == "sim":
        if mir_host is not None:
            raise InvalidInputError("--mir-host needs --robot ur (the simulator has its base)")
        if enable_input is not None:
            raise InvalidInputError("--enable-input needs --robot ur (a digital input of the UR)")
        return
    if robot not in ROBOTS:
        raise InvalidInputError(f"--robot {robot!r}: one of {', '.join(ROBOTS)}")
    if not ur_host:
        raise InvalidInputError("--robot ur needs --ur-host HOST")
    if enable_input is not None and not 0 <= enable_input <= ENABLE_INPUT_MAX:
        raise InvalidInputError(
            f"--enable-input {enable_input}: a digital input 0..{ENABLE_INPUT_MAX} "
            "(0-7 standard, 8-15 configurable, 16-17 tool)"
        )


def robot_factory(
    robot: str,
    ur_host: str | None,
    payload_kg: float,
    mir_host: str | None,
    mir_port: int,
    enable_input: int | None = None,
    *,
    outputs: bool = False,
    gripper_tool_output: int | None = None,
    gripper_close_level: int | None = None,
) -> tuple[Any, str | None, str]:
    """``serve``'s (backend_factory, text, notice for the page) of ``--robot``; (None, None, "")
    for the simulator."""
    check_robot_options(robot, ur_host, mir_host, mir_port, enable_input)
    if gripper_close_level is not None:
        if gripper_close_level not in (0, 1):
            raise InvalidInputError(f"--gripper-close-level {gripper_close_level}: 0 or 1")
        if gripper_tool_output is None:
            raise InvalidInputError("--gripper-close-level needs --gripper-tool-output")
    close_level = 1 if gripper_close_level is None else gripper_close_level
    if robot == "sim":
        if outputs or gripper_tool_output is not None:
            raise InvalidInputError(
                "--outputs and --gripper-tool-output need --robot ur (the simulator's gripper "
                "and outputs need no option)"
            )
        return None, None, ""
    assert ur_host is not None
    from functools import partial

    from teachapp.robot.ur.backend import ur_backend
    from teachapp.robot.ur.setup import URSetup

    setup = URSetup(
        host=ur_host,
        payload_kg=payload_kg,
        enable_input=enable_input,
        digital_outputs=outputs or gripper_tool_output is not None,
        gripper_tool_output=gripper_tool_output,
        gripper_close_value=bool(close_level),
    )
    if enable_input is None:
        notice = NO_ENABLE_INPUT_WARNING
    else:
        notice = f"enabling input: digital input {enable_input} (hold it to move the robot)"
    io = ""
    if gripper_tool_output is not None:
        io = f", gripper on tool output {gripper_tool_output} (closed at {close_level})"
    elif outputs:
        io = ", digital outputs open"
    if mir_host is None:
        text = f"the UR at {ur_host} (fixed base: zones and springs off){io}"
        return partial(ur_backend, setup), text, "fixed base · " + notice
    from teachapp.robot.ur.backend import ur_mir_backend

    text = f"the UR at {ur_host} on the MiR at {mir_host}:{mir_port}{io}"
    return partial(ur_mir_backend, setup, mir_host, mir_port), text, "UR on MiR · " + notice
