"""How late the operating system wakes a real-time thread that does nothing else: the floor
under the control loop's lateness, measured in the same run.

Example::

    python -m teachapp.bench.platform_probe 10      # 10 s, prints one JSON line

:class:`PlatformProbe` starts this module as a process of its own: one thread, ``SCHED_FIFO``
at the control thread's priority (:data:`teachapp.runtime.priority.CONTROL_PRIORITY`) when the
OS allows it, waking on the same 2 ms grid with the same ``time.sleep`` as
:class:`~teachapp.runtime.realtime.RealtimeRunner`, and recording how late each wake-up is. It
imports only the standard library (and the priority helper), holds no lock and allocates
nothing per wake-up, so what it sees is the machine: the kernel's timer and scheduler,
interrupts, and a virtual machine's host taking the CPU away. A control loop late much more
often, or by much more, than the probe in the same seconds is the application's doing; within
the probe's figures it may be the platform's. The probe shares the CPUs with the control thread
at the same priority; it needs a few microseconds per wake-up.

``teachapp bench web`` runs it alongside each phase (docs/benchmarks.md, *Browser app*).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass

LATE_BOUND_S = 0.005  # [s] as teachapp.runtime.realtime.LATE_BOUND_S


@dataclass(frozen=True)
class ProbeStats:
    """Wake-up lateness of the probe thread over its run."""

    wakeups: int
    lateness_median_s: float
    lateness_p99_s: float
    lateness_max_s: float
    late_over_5ms: int
    priority: str

    def line(self, name: str) -> str:
        """One row for the benchmark's table (same columns as the control loop's rows)."""
        return (
            f"{name:<28} {'':38} | lateness median {self.lateness_median_s * 1e6:5.0f} µs  "
            f"p99 {self.lateness_p99_s * 1e6:6.0f} µs  max {self.lateness_max_s * 1e6:7.0f} µs | "
            f"> 5 ms late {self.late_over_5ms} of {self.wakeups}"
        )


def measure(duration_s: float, rate_hz: float = 500.0) -> ProbeStats:
    """Run the probe on this thread for ``duration_s`` [s] (see the module docstring)."""
    from teachapp.runtime.priority import CONTROL_PRIORITY, set_fifo_priority

    priority = set_fifo_priority(0, CONTROL_PRIORITY)
    period_ns = round(1e9 / rate_hz)
    n = max(1, int(duration_s * rate_hz))
    late_ns = [0] * n  # preallocated: no allocation between wake-ups
    clock = time.perf_counter_ns
    t0 = clock() + period_ns
    for k in range(n):
        deadline = t0 + k * period_ns
        now = clock()
        if now < deadline:
            time.sleep((deadline - now) * 1e-9)
        late_ns[k] = clock() - deadline
    late_ns.sort()
    bound_ns = LATE_BOUND_S * 1e9
    return ProbeStats(
        wakeups=n,
        lateness_median_s=late_ns[n // 2] * 1e-9,
        lateness_p99_s=late_ns[min(n - 1, int(0.99 * n))] * 1e-9,
        lateness_max_s=late_ns[-1] * 1e-9,
        late_over_5ms=sum(1 for v in late_ns if v > bound_ns),
        priority=priority,
    )


class PlatformProbe:
    """The probe as a process of its own, for ``duration_s`` [s] from :meth:`start`."""

    def __init__(self, duration_s: float) -> None:
        self.duration_s = float(duration_s)
        self._proc: subprocess.Popen[str] | None = None

    def start(self) -> PlatformProbe:
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "teachapp.bench.platform_probe", str(self.duration_s)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"},
        )
        return self

    def result(self, timeout_s: float = 30.0) -> ProbeStats | None:
        """The probe's figures once it has finished; None if it failed (it says why)."""
        if self._proc is None:
            return None
        try:
            out, err = self._proc.communicate(timeout=self.duration_s + timeout_s)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            print("platform probe: did not finish; no floor measured")
            return None
        if self._proc.returncode != 0 or not out.strip():
            last = err.strip().splitlines()[-1:] or ["no output"]
            print(f"platform probe: failed ({last[0]}); no floor measured")
            return None
        return ProbeStats(**json.loads(out.strip().splitlines()[-1]))


def main(argv: list[str]) -> int:
    duration_s = float(argv[0]) if argv else 10.0
    stats = measure(duration_s)
    print(json.dumps(stats.__dict__))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
