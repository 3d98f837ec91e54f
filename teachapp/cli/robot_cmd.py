"""``teachapp robot-check``: check a real robot without moving or disturbing it.

Example::

    teachapp robot-check --robot ur --ur-host 192.168.1.10
    teachapp robot-check --robot ur --ur-host 192.168.1.10 --mir-host 192.168.12.20
"""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add ``robot-check`` to ``app``."""

    @app.command("robot-check")
    def robot_check(
        robot: str = typer.Option("ur", "--robot", help="Robot kind: ur."),
        ur_host: str = typer.Option(..., "--ur-host", help="Address of the UR controller."),
        mir_host: str | None = typer.Option(
            None, "--mir-host", help="Address of the MiR base (rosbridge; read only)."
        ),
        mir_port: int = typer.Option(9090, "--mir-port", help="The MiR's rosbridge port."),
        model: str = typer.Option("ur10e", "--model", help="teachapp's arm model."),
        payload_kg: float = typer.Option(0.0, "--payload-kg", help="teachapp's payload [kg]."),
    ) -> None:
        """Print controller version, RTDE rate, robot and safety mode, remote/local control,
        joints, payload against teachapp's, the FT reading; with --mir-host the base's state
        and odometry (read only: /cmd_vel is never advertised). Uses the receive interface and the
        dashboard only (the control interface would stop a running program). Exit 0, or 2 with
        one line naming what failed.

        Example: teachapp robot-check --robot ur --ur-host 192.168.1.10
        """
        from teachapp.errors import InvalidInputError
        from teachapp.kinematics.mobile_manipulator import RobotDescription
        from teachapp.robot.ur.check import check_ur
        from teachapp.robot.ur.setup import URSetup

        if robot != "ur":
            raise InvalidInputError(f"--robot {robot!r}: only 'ur' is supported")
        if not 0 < mir_port <= 65535:
            raise InvalidInputError(f"--mir-port {mir_port}: must be 1..65535")
        desc = RobotDescription.named(model)
        for line in check_ur(desc, URSetup(host=ur_host, payload_kg=payload_kg)):
            typer.echo(line)
        if mir_host is not None:
            from teachapp.robot.mir.check import check_mir

            for line in check_mir(mir_host, mir_port):
                typer.echo(line)
        typer.echo("robot-check: OK (nothing was moved, no program was started or stopped)")
