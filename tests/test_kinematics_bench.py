"""The kinematics benchmark runs and prints its table (it never asserts on timings)."""

from __future__ import annotations

import pytest

from teachapp.bench import kinematics


def test_quick_benchmark_prints_every_variant(capsys: pytest.CaptureFixture[str]) -> None:
    """`run(quick=True)` prints median, p99 and ratio rows for the bare pinocchio call, the
    lean update and the full update, plus the ratio line."""
    kinematics.run(quick=True)
    out = capsys.readouterr().out
    for row in ("bare pinocchio", "ArmKinematics.update ", "ArmKinematics.update_full"):
        assert row in out
    assert "median [µs]" in out and "p99 [µs]" in out
    assert "full update / bare call =" in out
