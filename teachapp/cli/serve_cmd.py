"""``teachapp serve``: teach the simulated robot in the browser.

Example::

    teachapp serve --model chimera-ur10 --port 8080 --recordings recordings/
    teachapp serve --params my_params.toml --no-zero-bias
    teachapp serve --ros2 --zenoh-connect tcp/192.168.1.10:7447   # topics on ROS 2 (docs/ros2.md)
    teachapp serve --foxglove    # live in the Foxglove app: ws://127.0.0.1:8765 (docs/foxglove.md)
    teachapp serve --record pick-demo                   # recording from the start; Ctrl-C ends it
    teachapp serve --robot ur --ur-host 192.168.1.10    # a UR on a table (fixed base)
    teachapp serve --robot ur --ur-host 192.168.1.10 --mir-host 192.168.12.20   # UR on a MiR
    teachapp serve --robot ur --ur-host 192.168.1.10 --enable-input 3   # hold DI 3 to move
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from teachapp.cli.robot_options import (
    ENABLE_INPUT,
    GRIPPER_CLOSE_LEVEL,
    GRIPPER_TOOL_OUTPUT,
    MIR_HOST,
    MIR_PORT,
    OUTPUTS,
    UR_HOST,
    robot_factory,
)


def register(app: typer.Typer) -> None:
    """Add ``serve`` to ``app``."""

    @app.command("serve")
    def serve(
        model: str = typer.Option("chimera-ur10", "--model", help="Arm model name or file."),
        host: str = typer.Option(
            "127.0.0.1", "--host", help="Address to bind (loopback unless --allow-remote)."
        ),
        port: int = typer.Option(8080, "--port", help="Port of the page."),
        recordings: Path = typer.Option(
            Path("recordings"), "--recordings", help="Directory for recordings (R)."
        ),
        params: Path | None = typer.Option(
            None,
            "--params",
            help=(
                "Controller parameters (TOML/JSON; Table 1 by default). Guard profile 'barrier' "
                "unless the file sets guard_profile."
            ),
        ),
        allow_remote: bool = typer.Option(
            False, "--allow-remote", help="Allow a non-loopback --host (prints a warning)."
        ),
        zero_bias: bool = typer.Option(
            True,
            "--zero-bias/--no-zero-bias",
            help="Tare the force-torque sensor at start (hand released); prints the bias removed.",
        ),
        robot: str = typer.Option("sim", "--robot", help="sim (default) or ur (a real UR arm)."),
        ur_host: str | None = UR_HOST,
        payload_kg: float = typer.Option(0.0, "--payload-kg", help="Payload on the UR [kg]."),
        ros2: bool = typer.Option(
            False, "--ros2", help="Publish the live topics on ROS 2 (rmw_zenoh; docs/ros2.md)."
        ),
        ros_domain_id: int = typer.Option(
            0, "--ros-domain-id", envvar="ROS_DOMAIN_ID", help="ROS domain id (with --ros2)."
        ),
        zenoh_connect: str | None = typer.Option(
            None,
            "--zenoh-connect",
            help="Zenoh router to join, e.g. tcp/HOST:7447 (rmw_zenohd); default: run one here.",
        ),
        foxglove: bool = typer.Option(
            False,
            "--foxglove",
            help="Publish the live topics to the Foxglove app (ws://127.0.0.1:8765; loopback "
            "unless --allow-remote; docs/foxglove.md).",
        ),
        foxglove_port: int | None = typer.Option(
            None,
            "--foxglove-port",
            help="Port of --foxglove (default 8765, the Foxglove app's own).",
        ),
        mir_host: str | None = MIR_HOST,
        mir_port: int = MIR_PORT,
        enable_input: int | None = ENABLE_INPUT,
        outputs: bool = OUTPUTS,
        gripper_tool_output: int | None = GRIPPER_TOOL_OUTPUT,
        gripper_close_level: int | None = GRIPPER_CLOSE_LEVEL,
        record: str | None = typer.Option(
            None,
            "--record",
            help="Start recording NAME at once; Ctrl-C (or SIGINT) finishes the recording.",
        ),
    ) -> None:
        """Start the controller on the simulated robot (or a UR with --robot ur, on a MiR with
        --mir-host) and the teaching page; prints the URL and the control token. Keys on the
        page: W waypoint, R record, U undo, Space stop, P reset protective stop (Space and P
        are not safety functions). The guards use the 'barrier' profile unless --params sets
        guard_profile; the force-torque sensor is tared at start unless --no-zero-bias.
        --record NAME records from the start; Ctrl-C or SIGINT finishes the file.

        Example: teachapp serve --port 8080 --recordings recordings/
        """
        from teachapp.cli.handshake_noise import quiet_websocket_noise
        from teachapp.webapp.serve import serve as run

        quiet_websocket_noise()  # no traceback for a port scan, no warning for a page closed early
        factory, robot_text, notice = robot_factory(
            robot,
            ur_host,
            payload_kg,
            mir_host,
            mir_port,
            enable_input,
            outputs=outputs,
            gripper_tool_output=gripper_tool_output,
            gripper_close_level=gripper_close_level,
        )
        if record is not None and not record.strip():
            from teachapp.errors import InvalidInputError

            raise InvalidInputError("--record NAME: the name is empty")
        ros2_options = _ros2(ros2, ros_domain_id, zenoh_connect, allow_remote)
        foxglove_options = _foxglove(foxglove, foxglove_port, allow_remote)
        run(
            model=model,
            host=host,
            port=port,
            recordings_dir=recordings,
            params_path=params,
            allow_remote=allow_remote,
            zero_bias=zero_bias,
            backend_factory=factory,
            robot_text=robot_text,
            ros2=ros2_options,
            foxglove=foxglove_options,
            fixed_base=robot == "ur" and mir_host is None,
            record=record,
            robot_notice=notice,
        )


def _foxglove(on: bool, port: int | None, allow_remote: bool) -> Any:
    """The :class:`~teachapp.live.foxglove_transport.FoxgloveOptions` of ``--foxglove
    [--foxglove-port PORT]``, or None."""
    if not on:
        if port is not None:
            from teachapp.errors import InvalidInputError

            raise InvalidInputError("--foxglove-port needs --foxglove")
        return None
    from teachapp.live.foxglove_transport import FoxgloveOptions

    return FoxgloveOptions.for_serve(port, allow_remote=allow_remote)


def _ros2(on: bool, domain_id: int, connect: str | None, allow_remote: bool) -> Any:
    """The :class:`~teachapp.live.zenoh_transport.ZenohOptions` of ``--ros2``, or None."""
    from teachapp.errors import InvalidInputError

    if not on:
        if connect is not None:
            raise InvalidInputError("--zenoh-connect needs --ros2")
        return None
    from teachapp.live.zenoh_transport import LOOPBACK_LISTEN, REMOTE_LISTEN, ZenohOptions

    return ZenohOptions(
        domain_id=domain_id,
        connect=() if connect is None else (connect,),
        listen=REMOTE_LISTEN if allow_remote else LOOPBACK_LISTEN,
    )
