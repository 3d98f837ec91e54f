"""The controller benchmark's figures of the user's simulate path: it runs the command itself
and prints both ratios with their baselines (it never asserts on timings)."""

from __future__ import annotations

import re

import pytest

from teachapp.bench.controller import bench_cli_path


def test_cli_path_prints_both_ratios_and_their_baselines(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """One run: start-up, the `import numpy, pinocchio` baseline, the libraries' floor, the
    tick with recording and the bare FK + Jacobian call, each a positive number, and the two
    ratios against the targets."""
    bench_cli_path(1, 500)
    out = capsys.readouterr().out
    for label in (
        "start-up to the first tick",
        "baseline `import numpy, pinocchio`",
        "the libraries alone",
        "tick with recording",
        "baseline bare FK + Jacobian",
    ):
        (line,) = [ln for ln in out.splitlines() if ln.strip().startswith(label)]
        value = float(re.search(r"median +([0-9.]+)", line).group(1))  # type: ignore[union-attr]
        assert value > 0, line
    assert re.search(r"ratio start-up / imports [0-9.]+x \(target ≤ 2x: (met|NOT met)\)", out)
    assert re.search(r"the libraries alone [0-9.]+x", out)
    assert re.search(r"ratio tick / bare call [0-9.]+x \(target ≤ 40x: (met|NOT met)\)", out)
