"""How late this machine wakes a Python real-time thread that does nothing else, measured in the
same seconds as the control loop: what of its lateness the machine would cause anyway.

Example::

    python -m teachapp.bench.platform_probe 10      # 10 s: "probe ready", then one JSON line

:class:`PlatformProbe` starts this module as a process of its own: one thread, ``SCHED_FIFO``
at the control thread's priority (:data:`teachapp.runtime.priority.CONTROL_PRIORITY`) when the
OS allows it, waking on the same 2 ms grid with the same ``time.sleep`` and the same
re-synchronisation after a late wake-up as :class:`~teachapp.runtime.realtime.RealtimeRunner`,
and recording how late each wake-up is. It imports only the standard library (and the priority
helper), shares no interpreter lock and makes no GC-tracked allocation per wake-up, so what it
sees is the machine: the kernel's timer and scheduler, interrupts, a virtual machine's host
taking the CPU away, and the interpreter's own wake-up path. A control loop late much more
often, or by much more, than the probe in the same seconds is the application's doing; within
the probe's figures it may be the machine's. It is not a hard floor: a stall hits one thread
and not another (a C thread with its memory locked, ``cyclictest``, saw shorter ones here), so
compare counts over a minute, not single worst cases. The probe shares the CPUs with the
control thread at the same priority and needs a few microseconds per wake-up.

``teachapp bench web`` runs it alongside each phase (docs/benchmarks.md, *Browser app*).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any

LATE_BOUND_S = 0.005  # [s] as teachapp.runtime.realtime.LATE_BOUND_S
READY = "probe ready"  # the probe's first line on stdout: it is on its grid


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


def measure(duration_s: float, rate_hz: float = 500.0, ready: Any = None) -> ProbeStats:
    """Run the probe on this thread for ``duration_s`` [s] (see the module docstring).

    After a wake-up later than one period the next deadline is the next one on the grid after
    now, as in :class:`~teachapp.runtime.realtime.RealtimeRunner`: one stall counts once, not
    once per deadline it swallowed. ``ready()`` is called just before the first wake-up."""
    from teachapp.runtime.priority import CONTROL_PRIORITY, set_fifo_priority

    priority = set_fifo_priority(0, CONTROL_PRIORITY)
    period_ns = round(1e9 / rate_hz)
    n_max = max(1, int(duration_s * rate_hz))
    late_ns = [0] * n_max  # preallocated: no GC-tracked allocation between wake-ups
    clock = time.perf_counter_ns
    if ready is not None:
        ready()
    t0 = clock() + period_ns
    end = t0 + round(duration_s * 1e9)
    k = 0
    n = 0
    while n < n_max:
        deadline = t0 + k * period_ns
        if deadline >= end:
            break
        now = clock()
        if now < deadline:
            time.sleep((deadline - now) * 1e-9)
        woke = clock()
        late_ns[n] = woke - deadline
        n += 1
        k += 1
        if woke - deadline > period_ns:  # re-synchronise as the control loop does
            k = (woke - t0) // period_ns + 1
    late = sorted(late_ns[:n])
    bound_ns = LATE_BOUND_S * 1e9
    return ProbeStats(
        wakeups=n,
        lateness_median_s=late[n // 2] * 1e-9,
        lateness_p99_s=late[min(n - 1, int(0.99 * n))] * 1e-9,
        lateness_max_s=late[-1] * 1e-9,
        late_over_5ms=sum(1 for v in late if v > bound_ns),
        priority=priority,
    )


class PlatformProbe:
    """The probe as a process of its own, for ``duration_s`` [s] from :meth:`start`."""

    def __init__(self, duration_s: float) -> None:
        self.duration_s = float(duration_s)
        self._proc: subprocess.Popen[str] | None = None

    def start(self, ready_timeout_s: float = 10.0) -> PlatformProbe:
        """Start the probe and return once it is on its grid (or after ``ready_timeout_s``)."""
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "teachapp.bench.platform_probe", str(self.duration_s)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"},
        )
        stdout = self._proc.stdout
        assert stdout is not None
        ready = threading.Event()

        def wait_ready() -> None:
            if stdout.readline().strip() == READY:
                ready.set()

        waiter = threading.Thread(target=wait_ready, name="probe-ready", daemon=True)
        waiter.start()
        ready.wait(ready_timeout_s)
        waiter.join(0.1)
        return self

    def result(self, grace_s: float = 30.0) -> ProbeStats | None:
        """The probe's figures once it has finished (waiting up to its duration + ``grace_s``
        [s]); None if it failed or hung (it says why)."""
        proc = self._proc
        if proc is None:
            return None
        try:
            out, err = proc.communicate(timeout=self.duration_s + grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            print("platform probe: did not finish; no floor measured")
            return None
        lines = [line for line in out.strip().splitlines() if line.strip() != READY]
        if proc.returncode != 0 or not lines:
            last = err.strip().splitlines()[-1:] or ["no output"]
            print(f"platform probe: failed ({last[0]}); no floor measured")
            return None
        try:
            return ProbeStats(**json.loads(lines[-1]))
        except (ValueError, TypeError) as exc:
            print(f"platform probe: unreadable result ({exc}); no floor measured")
            return None


def main(argv: list[str]) -> int:
    duration_s = float(argv[0]) if argv else 10.0
    stats = measure(duration_s, ready=lambda: print(READY, flush=True))
    print(json.dumps(stats.__dict__))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
