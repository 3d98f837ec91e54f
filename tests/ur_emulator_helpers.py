"""Start the UR controller emulator in its own process on a loopback address of its own.

UR's ports are fixed, so each emulator gets its own address 127.A.B.1, with A from this
process's id and, under pytest-xdist, its worker number (two workers of one run never share an
A), and B counting up: tests of one run, and concurrent runs, never share one.
"""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from teachapp.runtime.priority import HELPER_PRIORITY, set_fifo_priority

REPO = Path(__file__).resolve().parents[1]
_counter = itertools.count(1)


def next_host() -> str:
    """A loopback address no other emulator of this process uses."""
    n = next(_counter)
    worker = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw"))
    workers = max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
    a = 20 + worker + workers * (os.getpid() % (200 // workers))
    return f"127.{a}.{n % 250 + 1}.1"


class Emulator:
    """A running emulator process and the lines it printed."""

    def __init__(self, host: str, proc: subprocess.Popen[str]) -> None:
        self.host = host
        self.proc = proc
        self.lines: list[str] = []
        self._ready = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        # Real-time like the test thread that feeds the watchdog: a normal thread preempted
        # while it holds the interpreter lock would stall that thread (priority inversion).
        set_fifo_priority(0, HELPER_PRIORITY)
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))
            if line.strip() == "ready":
                self._ready.set()

    def wait_ready(self, timeout_s: float = 60.0) -> None:
        if not self._ready.wait(timeout_s):
            raise RuntimeError(f"emulator did not start: {self.lines}")

    def log(self) -> str:
        return "\n".join(self.lines)

    def count(self, text: str) -> int:
        return sum(text in line for line in self.lines)

    def wait_for(self, text: str, n: int = 1, timeout_s: float = 10.0) -> bool:
        """At least ``n`` lines with ``text`` arrived within ``timeout_s`` (the emulator's
        output reaches the test asynchronously)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.count(text) >= n:
                return True
            time.sleep(0.02)
        return False


WATCHDOG_TOLERANCE_S = 0.25
"""[s] what the emulator's RTDE watchdog allows beyond UR's rule in the tests that do not test
the watchdog: this shared test machine stalls a client's control loop for 40 ms and more (up to
half of its CPU time was seen stolen by the hypervisor), which would stop the program in tests of
something else. The watchdog's own tests start the emulator with ``strict_watchdog=True``."""


@contextmanager
def ur_emulator(*args: str, strict_watchdog: bool = False) -> Iterator[Emulator]:
    """``python -m teachapp.emulators.ur --host <own address> *args`` for the ``with`` block;
    the watchdog with :data:`WATCHDOG_TOLERANCE_S` unless ``strict_watchdog`` (UR's rule)."""
    host = next_host()
    env = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1"}
    tolerance = () if strict_watchdog else ("--watchdog-tolerance", str(WATCHDOG_TOLERANCE_S))
    proc = subprocess.Popen(
        [sys.executable, "-m", "teachapp.emulators.ur", "--host", host, *tolerance, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        cwd=REPO,
    )
    emu = Emulator(host, proc)
    try:
        emu.wait_ready()
        yield emu
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
