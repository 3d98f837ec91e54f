"""``teachapp serve``'s real-robot options refused before anything starts: one line on
stderr, exit code 2. No robot and no emulator: these run in the parallel phase, away from the
tests with real-time deadlines (each starts a ``teachapp`` process)."""

from __future__ import annotations

import os
import subprocess
import sys

from tests.ur_emulator_helpers import REPO


def test_serve_robot_ur_without_host_is_one_line_and_exit_2() -> None:
    """``teachapp serve --robot ur`` without --ur-host: one line on stderr, exit 2."""
    proc = subprocess.run(
        [sys.executable, "-m", "teachapp", "serve", "--robot", "ur"],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        timeout=120,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--ur-host" in lines[0], proc.stderr


def test_serve_gripper_options_need_the_ur_and_a_tool_output() -> None:
    """--gripper-tool-output and --outputs on the simulator, a tool output that is not 0 or 1,
    a close level that is not 0 or 1 or comes without a tool output: one line on stderr, exit
    2, before anything starts."""
    cases = [
        (["--gripper-tool-output", "0"], "need --robot ur"),
        (["--outputs"], "need --robot ur"),
        (["--robot", "ur", "--ur-host", "127.0.0.1", "--gripper-tool-output", "2"], "0 or 1"),
        (["--robot", "ur", "--ur-host", "127.0.0.1", "--gripper-close-level", "5"], "0 or 1"),
        (["--robot", "ur", "--ur-host", "127.0.0.1", "--gripper-close-level", "0"], "needs"),
    ]
    for args, says in cases:
        proc = subprocess.run(
            [sys.executable, "-m", "teachapp", "serve", "--port", "0", *args],
            capture_output=True,
            text=True,
            timeout=120,
            cwd=REPO,
        )
        assert proc.returncode == 2, (args, proc.stdout, proc.stderr)
        (line,) = proc.stderr.splitlines()
        assert line.startswith("teachapp: error: ") and says in line, (args, line)
