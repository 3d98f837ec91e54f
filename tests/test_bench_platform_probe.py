"""The platform probe of ``teachapp bench web`` sees a machine that wakes it late.

The probe is a process of its own; stopping it (SIGSTOP) for 40 ms is what a host taking the
CPU away looks like to it. It must count that stall once (it re-synchronises to its grid as the
control loop does, so the deadlines it swallowed are neither counted nor caught up) and report
it as its worst case; when it cannot report, the benchmark gets None and a line saying so.
"""

from __future__ import annotations

import os
import signal
import time

import pytest

from teachapp.bench.platform_probe import PlatformProbe


def _pid(probe: PlatformProbe) -> int:
    proc = probe._proc
    assert proc is not None
    return proc.pid


def test_probe_counts_a_stall_of_its_process_once() -> None:
    probe = PlatformProbe(1.0).start()  # returns once the probe is on its grid
    time.sleep(0.2)
    os.kill(_pid(probe), signal.SIGSTOP)
    time.sleep(0.04)
    os.kill(_pid(probe), signal.SIGCONT)
    stats = probe.result()
    assert stats is not None
    assert stats.lateness_max_s >= 0.03
    assert 1 <= stats.late_over_5ms <= 5  # caught up deadline by deadline it would be ≈ 20
    assert stats.wakeups <= 500 - 15  # the ≥ 20 deadlines of the stall were skipped
    assert 0.0 <= stats.lateness_median_s <= stats.lateness_p99_s <= stats.lateness_max_s
    assert stats.lateness_median_s < 0.005  # the other wake-ups were on time


def test_probe_that_dies_gives_none_and_says_why(capsys: pytest.CaptureFixture[str]) -> None:
    probe = PlatformProbe(5.0).start()
    os.kill(_pid(probe), signal.SIGKILL)
    assert probe.result() is None
    assert "platform probe: failed" in capsys.readouterr().out


def test_probe_that_hangs_gives_none_and_is_reaped(capsys: pytest.CaptureFixture[str]) -> None:
    probe = PlatformProbe(0.2).start()
    os.kill(_pid(probe), signal.SIGSTOP)
    assert probe.result(grace_s=0.3) is None
    assert "did not finish" in capsys.readouterr().out
    proc = probe._proc
    assert proc is not None and proc.returncode is not None  # killed and waited for
