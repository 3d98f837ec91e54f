"""The command table of teachapp.cli.main: every command where the table says, loaded alone.

Oracles: the commands each module really registers on a Typer app, and `sys.modules` of a
fresh interpreter after a `simulate` run (what was imported, not how long it took).
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys

import pytest
import typer
from typer.main import get_command

from teachapp.cli.boundary import os_error_line, short_path
from teachapp.cli.main import COMMANDS, build_app, main


def _registered(module: str) -> set[str]:
    app = typer.Typer()
    importlib.import_module(f"teachapp.cli.{module}").register(app)
    group = get_command(app)
    names = getattr(group, "commands", None)
    return set(names) if names is not None else {group.name or ""}


@pytest.mark.parametrize("module", sorted(set(COMMANDS.values())))
def test_each_module_registers_exactly_its_commands(module: str) -> None:
    """A module of the table registers the commands the table gives it, no more, no fewer."""
    assert _registered(module) == {name for name, m in COMMANDS.items() if m == module}


def test_help_lists_every_command_in_table_order(capsys: pytest.CaptureFixture[str]) -> None:
    """`teachapp --help` lists every command of the table, in its order."""
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    listed = [line.split()[0] for line in out.split("Commands:")[1].splitlines() if line.strip()]
    assert listed == list(COMMANDS)
    assert set(get_command(build_app()).commands) == set(COMMANDS)  # type: ignore[attr-defined]


def test_simulate_loads_neither_the_web_view_nor_matplotlib() -> None:
    """A `simulate` run (here refused: unknown scenario, after its imports) never imports
    viser, matplotlib, the web app or the other command modules."""
    code = (
        "import json, sys\n"
        "from teachapp.cli.main import main\n"
        "rc = main(['simulate', 'no-such-scenario'])\n"
        "print(json.dumps([rc, sorted(sys.modules)]))\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300
    )
    rc, modules = json.loads(done.stdout.splitlines()[-1])
    assert rc == 2
    assert "teachapp.control.params" in modules  # it did get as far as its own imports
    unwanted = ("viser", "matplotlib", "teachapp.webapp", "teachapp.cli.kinematics_cmd")
    loaded = [m for m in modules if m.split(".")[0] in unwanted or m.startswith(unwanted)]
    assert loaded == []


def test_os_error_line_names_path_reason_and_errno() -> None:
    """An OSError becomes `PATH: reason (ENAME)`, both paths of a rename, a long path cut."""
    assert os_error_line(PermissionError(13, "Permission denied", "/sys/x")) == (
        "/sys/x: Permission denied (EACCES)"
    )
    two = os_error_line(IsADirectoryError(21, "Is a directory", "a.new", None, "a"))
    assert two == "a.new → a: Is a directory (EISDIR)"
    assert os_error_line(OSError(28, "No space left on device")) == (
        "No space left on device (ENOSPC)"
    )
    long = short_path("d/" + "x" * 5000)
    assert len(long) < 120 and long.startswith("d/x") and "(5002 characters)" in long
