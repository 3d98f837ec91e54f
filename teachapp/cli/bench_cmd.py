"""``teachapp bench NAME``: benchmarks that print numbers (median, p99, ratios); never assert.

Example::

    teachapp bench kinematics
    teachapp bench all

Each benchmark is a module ``teachapp.bench.<name>`` with a ``run(quick: bool) -> None``.
"""

from __future__ import annotations

import importlib

import typer

from teachapp.errors import InvalidInputError

BENCHES: tuple[str, ...] = ("kinematics", "controller", "recording", "web", "safety", "ur")


def register(app: typer.Typer) -> None:
    @app.command("bench")
    def bench(
        name: str = typer.Argument(
            "all", help=f"One of: {', '.join(BENCHES)}, or 'all'.", show_default=True
        ),
        quick: bool = typer.Option(False, "--quick", help="Fewer iterations (a smoke run)."),
    ) -> None:
        """Run a benchmark and print its figures.

        Example: teachapp bench kinematics
        """
        names = BENCHES if name == "all" else (name,)
        for n in names:
            if n not in BENCHES:
                raise InvalidInputError(
                    f"unknown benchmark {n!r}; valid: {', '.join(BENCHES)}, all"
                )
            try:
                module = importlib.import_module(f"teachapp.bench.{n}")
            except ModuleNotFoundError:
                if name == "all":
                    continue
                raise InvalidInputError(f"benchmark {n!r} is not available yet") from None
            typer.echo(f"== bench {n}")
            module.run(quick=quick)
