"""``teachapp serve``: teach the simulated robot in the browser.

Example::

    teachapp serve --model chimera-ur10 --port 8080 --recordings recordings/
    teachapp serve --params my_params.toml --no-zero-bias
    teachapp serve --ros2 --zenoh-connect tcp/192.168.1.10:7447   # topics on ROS 2 (docs/ros2.md)
    teachapp serve --foxglove    # live in the Foxglove app: ws://127.0.0.1:8765 (docs/foxglove.md)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer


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
        ur_host: str | None = typer.Option(None, "--ur-host", help="UR controller address."),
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
        foxglove: int | None = typer.Option(
            None,
            "--foxglove",
            is_flag=False,
            flag_value=8765,
            metavar="[PORT]",
            help="Publish the live topics to the Foxglove app on this port (8765 if none given; "
            "loopback unless --allow-remote; docs/foxglove.md).",
        ),
    ) -> None:
        """Start the controller on the simulated robot and the teaching page; prints the URL
        and the control token. Keys on the page: W waypoint, R record, U undo, Space stop,
        P reset protective stop. The guards use the 'barrier' profile unless --params sets
        guard_profile; the force-torque sensor is tared at start unless --no-zero-bias.

        Example: teachapp serve --port 8080 --recordings recordings/
        """
        from teachapp.cli.boundary import quiet_handshake_failures
        from teachapp.webapp.serve import serve as run

        quiet_handshake_failures()  # a port scan is no traceback in the operator's terminal
        factory, robot_text = _robot(robot, ur_host, payload_kg)
        ros2_options = _ros2(ros2, ros_domain_id, zenoh_connect, allow_remote)
        foxglove_options = _foxglove(foxglove, allow_remote)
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
        )


def _foxglove(port: int | None, allow_remote: bool) -> Any:
    """The :class:`~teachapp.live.foxglove_transport.FoxgloveOptions` of ``--foxglove``, or
    None."""
    if port is None:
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


def _robot(robot: str, ur_host: str | None, payload_kg: float) -> tuple[Any, str | None]:
    """(backend_factory, text) of ``--robot``; (None, None) for the simulator."""
    from teachapp.errors import InvalidInputError

    if robot == "sim":
        return None, None
    if robot != "ur":
        raise InvalidInputError(f"--robot {robot!r}: one of sim, ur")
    if not ur_host:
        raise InvalidInputError("--robot ur needs --ur-host HOST")
    from functools import partial

    from teachapp.robot.ur.backend import ur_backend
    from teachapp.robot.ur.setup import URSetup

    return partial(ur_backend, URSetup(host=ur_host, payload_kg=payload_kg)), f"the UR at {ur_host}"
