"""The ``teachapp`` command.

Example::

    teachapp singularity --model ur10 --q 0,-1.57,1.57,0,1.57,0 --json
    teachapp simulate straight-pull --out recordings/pull.mcap
    teachapp serve

Each area registers its own subcommands in a module of this package with a
``register(app)`` function; :data:`COMMANDS` says which module holds which command, so that a
run imports only the module of the command it runs (``simulate`` never loads the web view,
matplotlib or the kinematics commands; ``--help`` and an unknown name load them all). A new
module adds its commands to :data:`COMMANDS`.

Every error a user can cause is a :class:`teachapp.errors.TeachappError` or an
:class:`OSError` on a path they gave; :func:`main` prints it as one line on stderr and exits
with code 2, as it does for a usage error (:mod:`teachapp.cli.boundary`). No traceback reaches
the user.
"""

from __future__ import annotations

import importlib
import os
import sys
from typing import TYPE_CHECKING

from teachapp import __version__
from teachapp.cli.boundary import one_line, os_error_line
from teachapp.cli.startup import pause_collector, resume_collector
from teachapp.errors import TeachappError

if TYPE_CHECKING:  # typer loads in build_app: after main() has paused the collector
    import typer

COMMANDS: dict[str, str] = {
    "singularity": "kinematics_cmd",
    "singularity-surface": "kinematics_cmd",
    "models": "kinematics_cmd",
    "urdf": "kinematics_cmd",
    "simulate": "simulate_cmd",
    "plot": "simulate_cmd",
    "info": "recording_cmd",
    "export": "recording_cmd",
    "recover": "recording_cmd",
    "label": "recording_cmd",
    "trim": "recording_cmd",
    "replay": "recording_cmd",
    "run": "run_cmd",
    "serve": "serve_cmd",
    "robot-check": "robot_cmd",
    "bench": "bench_cmd",
    "emulator": "emulator_cmd",
}
"""Command name → the module of ``teachapp.cli`` that registers it (in ``--help`` order)."""

PAUSES_COLLECTOR: frozenset[str] = frozenset({"simulate"})
"""Commands that start with the garbage collector paused (:mod:`teachapp.cli.startup`) when they
are the process's own command line; each calls ``startup_done()`` before its long work."""


def build_app(modules: list[str] | None = None) -> typer.Typer:
    """The ``teachapp`` Typer app with the commands of ``modules`` (all by default)."""
    import typer

    def _version(value: bool) -> None:
        if value:
            typer.echo(f"teachapp {__version__}")
            raise typer.Exit()

    def _root(
        version: bool = typer.Option(
            False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
        ),
    ) -> None:
        """Teach a mobile manipulator by hand guidance."""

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
    app.callback()(_root)
    for name in modules if modules is not None else list(dict.fromkeys(COMMANDS.values())):
        importlib.import_module(f"teachapp.cli.{name}").register(app)
    return app


def _command_of(argv: list[str]) -> str | None:
    """The command ``argv`` runs, or None for help, a version request and unknowns."""
    words = [a for a in argv if not a.startswith("-")]
    if not words or words[0] not in COMMANDS or "--help" in argv[: argv.index(words[0])]:
        return None
    return words[0]


def _modules_for(argv: list[str]) -> list[str] | None:
    """The one module the command of ``argv`` needs, or None (all) for help and unknowns."""
    command = _command_of(argv)
    return None if command is None else [COMMANDS[command]]


def fail(message: str) -> None:
    """One readable line on stderr (exit code 2 is the caller's)."""
    sys.stderr.write(f"teachapp: error: {one_line(message)}\n")
    sys.stderr.flush()


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code.

    Without ``argv`` (the process's own command line) a command of :data:`PAUSES_COLLECTOR`
    builds everything with the garbage collector paused (:mod:`teachapp.cli.startup`); with
    ``argv`` (a caller's process, a test) the collector stays as the caller has it.
    """
    args = sys.argv[1:] if argv is None else list(argv)
    # teachapp uses no pydantic plugin: skip pydantic's scan of every installed package's entry
    # points at the first model class (≈ 30 ms of CPU per start). A user's own setting wins;
    # an empty PYDANTIC_DISABLE_PLUGINS loads their plugins again.
    os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "__all__")
    # teachapp's matrices are small (6×6 in the control loop, a few thousand mesh vertices in
    # the view), but numpy's OpenBLAS starts a worker thread that spins at start-up (60–130 ms
    # of CPU beside numpy's import, taken from the main thread on a busy machine). One thread;
    # a user's own setting wins.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    if argv is None and _command_of(args) in PAUSES_COLLECTOR:
        pause_collector()
    try:
        return _run(args)
    finally:
        resume_collector()


def _run(args: list[str]) -> int:
    """Build the app for ``args``, run it, and map what it raised to the exit code."""
    import typer

    try:
        app = build_app(_modules_for(args))
        # Without standalone mode click returns a command's typer.Exit code instead of raising.
        code = app(args=args, prog_name="teachapp", standalone_mode=False)
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except typer.Abort:
        fail("aborted")
        return 130
    except typer.TyperException as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":
            sys.stdout.write(exc.format_message() + "\n")
            return 0
        fail(exc.format_message())
        return 2
    except TeachappError as exc:
        fail(str(exc))
        return 2
    except KeyboardInterrupt:
        fail("interrupted")
        return 130
    except BrokenPipeError:
        return 0
    except OSError as exc:  # a path the user gave: too long, not allowed, full, unreadable
        fail(os_error_line(exc))
        return 2
    return code if isinstance(code, int) else 0


if __name__ == "__main__":
    raise SystemExit(main())
