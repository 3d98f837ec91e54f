"""``teachapp emulator mir``: the MiR rosbridge emulator (a test double, not a MiR).

Example::

    teachapp emulator mir --host 127.0.0.1 --port 9090
    teachapp emulator mir --inject pause@5 --inject drop@10
"""

from __future__ import annotations

import typer


def register(emulator_app: typer.Typer) -> None:
    """Add ``mir`` to the ``emulator`` command group ``emulator_app``."""

    @emulator_app.command("mir")
    def mir(
        host: str = typer.Option("127.0.0.1", "--host", help="Address to bind."),
        port: int = typer.Option(9090, "--port", help="Port (rosbridge's 9090; 0: any free)."),
        inject: list[str] = typer.Option(
            [],
            "--inject",
            metavar="EVENT@T",
            help=(
                "At T s after the first client connected: manual, ready, pause, executing, "
                "estop, error (set the robot state) or drop (abort every connection)."
            ),
        ),
    ) -> None:
        """Run an EMULATOR of a MiR's rosbridge (websocket, rosbridge v2 JSON) until Ctrl-C:
        /cmd_vel TwistStamped (a plain Twist is ignored with a warning), /odom at 50 Hz,
        /robot_state. Its rules are its own (docs/hardware-mir.md), not a MiR's.

        Example: teachapp emulator mir --port 9090 --inject pause@5
        """
        from teachapp.emulators.mir import Injection, run
        from teachapp.errors import InvalidInputError

        injections = [Injection.parse(text) for text in inject]  # InvalidInputError: exit 2
        if not 0 <= port <= 65535:
            raise InvalidInputError(f"--port {port}: must be 0..65535")
        try:
            run(host, port, injections)
        except OSError as exc:
            raise InvalidInputError(f"cannot listen on {host}:{port}: {exc}") from None
