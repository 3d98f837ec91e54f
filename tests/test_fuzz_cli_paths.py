"""Every command × every kind of bad path: exit code 2, one line on stderr, never a traceback.

Inputs (a recording, a parameter file, a model file) and outputs (a recording, a PNG, a URDF, a
JSON export, a plot folder) are given paths that fail for any user, root included: a name too
long for the file system, a folder name too long, a special file whose read fails with an I/O
error (/proc/self/mem), a directory where a file is expected, a path below a regular file, a
file in /sys (where nobody may create one), a missing file, and a full disk (a symbolic link in
the test's folder to /dev/full, so that a rename replaces the link, never the device). The
oracle is the kind of path, chosen to be invalid: it never re-implements the checks.

A last test gives random names (any characters, any length) to the same commands: a result or
one error line. `serve` is run in a subprocess with a time-out, so that it can never serve
forever; it must refuse its bad inputs before it starts.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from teachapp.cli.main import COMMANDS, main
from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.synthetic import synthetic_tick, synthetic_waypoint
from teachapp.recording.writer import DemoRecorder

Q = "--q=0,-1.57,1.57,0,1.57,0"
LONG_NAME = "n" * 5000


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with a small good recording, a regular file and the /dev/full links."""
    d = tmp_path_factory.mktemp("paths")
    with DemoRecorder.create(
        d / "good.mcap",
        description=RobotDescription.named(),
        params=ControllerParams(),
        fsync=False,
        blocking=True,
    ) as rec:
        for i in range(200):
            rec.log_tick(synthetic_tick(i))
            if i % 50 == 0:
                rec.log_waypoint(synthetic_waypoint(i // 50, i * 2_000_000))
    (d / "file").write_text("a regular file\n")
    assert main(["export", str(d / "good.mcap"), "--format", "program"]) == 0
    return d


def _full(d: Path, suffix: str) -> str:
    link = d / f"full{suffix}"
    if link.is_symlink() or link.exists():
        link.unlink()
    link.symlink_to("/dev/full")
    return str(link)


# Kinds of bad input path, each invalid by construction, for any user.
INPUT_KINDS: dict[str, Callable[[Path], str]] = {
    "name too long": lambda d: LONG_NAME,
    "folder name too long": lambda d: str(d / ("n" * 300) / "x.toml"),
    "special file, read fails (EIO)": lambda d: "/proc/self/mem",
    "a directory": lambda d: str(d),
    "below a regular file": lambda d: str(d / "file" / "x.toml"),
    "missing": lambda d: str(d / "missing.toml"),
}

# Commands reading a path the user gave; each takes (path, workdir).
INPUT_COMMANDS: dict[str, Callable[[str, Path], list[str]]] = {
    "info": lambda p, d: ["info", p],
    "info --json": lambda p, d: ["info", p, "--json"],
    "export": lambda p, d: ["export", p, "--format", "csv", "--out", str(d / "o.csv"), "--force"],
    "recover": lambda p, d: ["recover", p, "--out", str(d / "recovered.mcap")],
    "plot": lambda p, d: ["plot", p, "--out", str(d / "plots")],
    "replay --execute": lambda p, d: ["replay", p, "--execute", "--out", str(d / "rp.mcap")],
    "run": lambda p, d: ["run", p, "--out", str(d / "run.mcap")],
    "singularity --model": lambda p, d: ["singularity", Q, "--model", p],
    "singularity-surface --model": lambda p, d: [
        "singularity-surface",
        "--model",
        p,
        "--out",
        str(d / "s.png"),
    ],
    "urdf --model": lambda p, d: ["urdf", "--model", p, "--out", str(d / "r.urdf")],
    "simulate --params": lambda p, d: ["simulate", "elbow", "--params", p],
    "simulate --model": lambda p, d: ["simulate", "elbow", "--model", p],
    "robot-check --model": lambda p, d: ["robot-check", "--ur-host", "127.0.0.1", "--model", p],
}

# Kinds of bad output path (suffix given by the command).
OUTPUT_KINDS: dict[str, Callable[[Path, str], str]] = {
    "name too long": lambda d, sfx: str(d / ("n" * 300 + sfx)),
    "a directory": lambda d, sfx: str(d),
    "below a regular file": lambda d, sfx: str(d / "file" / ("x" + sfx)),
    "no permission, even for root (/sys)": lambda d, sfx: "/sys/teachapp-test" + sfx,
    "full disk (link to /dev/full)": _full,
}

# Commands writing a path the user gave: (argv builder, suffix, kinds that apply). A full disk
# only applies to a command that writes in place: the others write beside the target and
# rename, which replaces the link (that is a success, not an error).
OUTPUT_COMMANDS: dict[str, tuple[Callable[[str, Path], list[str]], str, tuple[str, ...]]] = {
    "export --out": (
        lambda p, d: ["export", str(d / "good.mcap"), "--format", "json", "--out", p],
        ".json",
        (
            "name too long",
            "a directory",
            "below a regular file",
            "no permission, even for root (/sys)",
        ),
    ),
    "recover --out": (
        lambda p, d: ["recover", str(d / "good.mcap"), "--out", p],
        ".mcap",
        (
            "name too long",
            "a directory",
            "below a regular file",
            "no permission, even for root (/sys)",
        ),
    ),
    "plot --out": (
        lambda p, d: ["plot", str(d / "good.mcap"), "--out", p],
        "",
        ("name too long", "below a regular file", "no permission, even for root (/sys)"),
    ),
    "urdf --out": (lambda p, d: ["urdf", "--out", p], ".urdf", tuple(OUTPUT_KINDS)),
    "singularity-surface --out": (
        lambda p, d: ["singularity-surface", "--samples", "10", "--out", p],
        ".png",
        tuple(OUTPUT_KINDS),
    ),
    "simulate --out": (
        lambda p, d: ["simulate", "elbow", "--out", p],
        ".mcap",
        (
            "name too long",
            "a directory",
            "below a regular file",
            "no permission, even for root (/sys)",
        ),
    ),
    "run --out": (
        lambda p, d: ["run", str(d / "good.program.json"), "--out", p],
        ".mcap",
        (
            "name too long",
            "a directory",
            "below a regular file",
            "no permission, even for root (/sys)",
        ),
    ),
    "replay --execute --out": (
        lambda p, d: ["replay", str(d / "good.mcap"), "--execute", "--out", p],
        ".mcap",
        (
            "name too long",
            "a directory",
            "below a regular file",
            "no permission, even for root (/sys)",
        ),
    ),
}


def _one_error_line(code: int, out: str, err: str, short: bool = True) -> None:
    assert "Traceback" not in out + err, err
    assert code == 2, f"exit code {code}: {err}"
    lines = [line for line in err.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("teachapp: error: ")]
    assert len(errors) == 1 and lines[-1] == errors[0], err
    if short:  # a name without blanks is cut in the middle: the line stays readable
        assert len(errors[0]) < 400, err


def test_every_command_is_fuzzed() -> None:
    """Every command of the CLI reads or writes a path in this file, or takes none."""
    takes_no_path = {"models", "bench", "emulator"}  # names and hosts only
    fuzzed = {k.split()[0] for k in (*INPUT_COMMANDS, *OUTPUT_COMMANDS)} | {"serve"}
    assert set(COMMANDS) == fuzzed | takes_no_path


@pytest.mark.parametrize("kind", list(INPUT_KINDS))
@pytest.mark.parametrize("command", list(INPUT_COMMANDS))
def test_bad_input_path_is_one_line_and_exit_2(
    command: str, kind: str, workdir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A bad input path of any kind, for every command that reads one: exit 2, one line."""
    argv = INPUT_COMMANDS[command](INPUT_KINDS[kind](workdir), workdir)
    code = main(argv)
    out, err = capsys.readouterr()
    _one_error_line(code, out, err)


@pytest.mark.parametrize(
    ("command", "kind"),
    [(c, k) for c, (_, _, kinds) in OUTPUT_COMMANDS.items() for k in kinds],
)
def test_bad_output_path_is_one_line_and_exit_2(
    command: str, kind: str, workdir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A bad output path of any kind, for every command that writes one: exit 2, one line,
    and /dev/full is still the device (a link to it was given, never the device itself)."""
    build, suffix, _ = OUTPUT_COMMANDS[command]
    argv = build(OUTPUT_KINDS[kind](workdir, suffix), workdir)
    code = main(argv)
    out, err = capsys.readouterr()
    _one_error_line(code, out, err)
    assert not Path("/dev/full").is_file()


@pytest.mark.parametrize(
    ("option", "kind"),
    [(("--params", "--model")[i % 2], kind) for i, kind in enumerate(INPUT_KINDS)],
)
def test_serve_refuses_a_bad_input_path_before_it_starts(
    option: str, kind: str, workdir: Path
) -> None:
    """`serve` with a bad --params or --model path (each kind once, the options in turn):
    exit 2 and one line, before serving."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    argv = ["serve", "--port", "0", option, INPUT_KINDS[kind](workdir)]
    done = subprocess.run(
        [sys.executable, "-m", "teachapp", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=workdir,
    )
    _one_error_line(done.returncode, done.stdout, done.stderr)


@pytest.mark.parametrize("kind", ["below a regular file", "no permission, even for root (/sys)"])
def test_serve_refuses_a_bad_recordings_folder_before_it_starts(kind: str, workdir: Path) -> None:
    """`serve --recordings` that cannot be a folder: exit 2 and one line, before serving."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    folder = OUTPUT_KINDS[kind](workdir, "")
    done = subprocess.run(
        [sys.executable, "-m", "teachapp", "serve", "--port", "0", "--recordings", folder],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=workdir,
    )
    _one_error_line(done.returncode, done.stdout, done.stderr)


names = st.text(
    alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
    min_size=1,
    max_size=400,
).filter(lambda s: not s.startswith("-"))


@settings(
    max_examples=60, suppress_health_check=[HealthCheck.function_scoped_fixture], deadline=None
)
@given(
    command=st.sampled_from(sorted(INPUT_COMMANDS)),
    name=st.one_of(names, names.map(lambda s: s * 40)),
)
def test_random_names_give_a_result_or_one_line(
    command: str, name: str, workdir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Any name (unicode, slashes, blanks, thousands of characters) as the input of any
    command: exit 0 or 2 with one error line, never a traceback."""
    path = str(workdir / "random" / name.lstrip("/").replace("..", "__"))  # stays inside
    argv = INPUT_COMMANDS[command](path, workdir)
    code = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    if code != 0:
        _one_error_line(code, out, err, short=False)
