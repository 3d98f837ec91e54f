"""The ``teachapp`` command.

Example::

    teachapp singularity --model ur10 --q 0,-1.57,1.57,0,1.57,0 --json
    teachapp simulate straight-pull --out recordings/pull.mcap
    teachapp serve

Each area registers its own subcommands (``kinematics_cmd``, ``simulate_cmd``,
``recording_cmd``, ``serve_cmd``, ``bench_cmd``). Every error a user can cause is a
:class:`teachapp.errors.TeachappError`; :func:`main` prints it as one line on stderr and exits
with code 2, as it does for a usage error. No traceback reaches the user.
"""

from __future__ import annotations

import sys

import typer

from teachapp import __version__
from teachapp.cli import (
    bench_cmd,
    emulator_cmd,
    kinematics_cmd,
    recording_cmd,
    robot_cmd,
    serve_cmd,
    simulate_cmd,
)
from teachapp.errors import TeachappError

app = typer.Typer(
    name="teachapp",
    help=(
        "Teach a mobile manipulator by hand guidance: simulate, record, inspect, export.\n\n"
        "Example: teachapp singularity --model ur10 --q 0,-1.57,1.57,0,1.57,0 --json"
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"teachapp {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Teach a mobile manipulator by hand guidance."""


for _module in (
    kinematics_cmd,
    simulate_cmd,
    recording_cmd,
    serve_cmd,
    bench_cmd,
    emulator_cmd,
    robot_cmd,
):
    _module.register(app)


def fail(message: str) -> None:
    """One readable line on stderr and exit code 2."""
    sys.stderr.write(f"teachapp: error: {message}\n")
    sys.stderr.flush()


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    try:
        app(args=argv, prog_name="teachapp", standalone_mode=False)
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except typer.Abort:
        fail("aborted")
        return 130
    except typer.TyperException as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":
            sys.stdout.write(exc.format_message() + "\n")
            return 0
        fail(" ".join(exc.format_message().split()))
        return 2
    except TeachappError as exc:
        fail(" ".join(str(exc).split()))
        return 2
    except KeyboardInterrupt:
        fail("interrupted")
        return 130
    except BrokenPipeError:
        return 0
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
