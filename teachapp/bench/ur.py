"""``teachapp bench ur``: the UR backend on the UR controller EMULATOR (a test double, not a
robot): control-loop lateness, and the command-to-state round trip through ur_rtde.

Example::

    teachapp bench ur --quick     # ~2 s of loop, 30 round trips
    teachapp bench ur             # 10 s of loop, 200 round trips

The emulator runs in its own process on a free loopback address (UR's ports are fixed).
Printed, never asserted:

1. round trip: ``speedJ`` of a small joint-6 speed sent at rest → the first ``read_state``
   whose q̇ is not zero (client → emulator step → its next 500 Hz RTDE package → ur_rtde's
   receive thread → the getter); median, p99, max over the trials, with the RTDE period (2 ms)
   beside it;
2. the 500 Hz control loop (``ControlLoop`` with the supervisor, ``RealtimeRunner``) on the
   UR backend: tick lateness and duration (:class:`~teachapp.runtime.realtime.JitterStats`).

The figures are those of this machine and the emulator; a real controller's network and
timing differ (docs/benchmarks.md says what was measured where).
"""

from __future__ import annotations

import os
import random
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from teachapp.control.params import ControllerParams
from teachapp.errors import RobotError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.robot.backend import RobotCommand
from teachapp.robot.ur.backend import URBackend
from teachapp.robot.ur.setup import URSetup
from teachapp.runtime.loop import ControlLoop
from teachapp.runtime.priority import CONTROL_PRIORITY, set_fifo_priority
from teachapp.runtime.realtime import RealtimeRunner
from teachapp.safety.config import SafetyConfig
from teachapp.safety.supervisor import SafetySupervisor

UR_PORTS = (29999, 30003, 30004)  # dashboard, script, RTDE
PROBE_QD_RAD_S = 0.05  # [rad/s] the joint-6 speed of one round-trip probe
PERIOD_S = 0.002  # [s] 500 Hz


def _free_loopback_host() -> str:
    """A 127.x.y.1 address on which UR's three ports are free."""
    for _ in range(50):
        host = f"127.{random.randint(100, 250)}.{random.randint(1, 250)}.1"
        try:
            for port in UR_PORTS:
                with socket.socket() as s:
                    s.bind((host, port))
        except OSError:
            continue
        return host
    raise RobotError("no free loopback address for the UR emulator")


@contextmanager
def ur_emulator_process() -> Iterator[str]:
    """``python -m teachapp.emulators.ur`` on a free loopback address; yields the address."""
    host = _free_loopback_host()
    proc = subprocess.Popen(
        [sys.executable, "-m", "teachapp.emulators.ur", "--host", host],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    ready = threading.Event()

    def read() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            if line.strip() == "ready":
                ready.set()

    threading.Thread(target=read, daemon=True).start()
    try:
        if not ready.wait(60.0):
            raise RobotError("the UR emulator did not start within 60 s")
        yield host
    finally:
        proc.terminate()
        try:
            proc.wait(10.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5.0)


def _feed_until_rest(backend: URBackend, timeout_s: float = 2.0) -> None:
    """Zero commands every period until the arm reports q̇ = 0."""
    deadline = time.perf_counter() + timeout_s
    while time.perf_counter() < deadline:
        state = backend.read_state()
        if state.protective_stop:
            raise RobotError(f"the emulator stopped the arm: {state.stop_reason}")
        backend.send_command(RobotCommand.zero())
        if not np.any(state.qd_rad_s):
            return
        time.sleep(PERIOD_S)
    raise RobotError("the emulated arm did not come to rest")


def round_trips_s(backend: URBackend, n: int) -> list[float]:
    """``n`` command-to-state round trips [s] (module docstring), alternating the sign."""
    out: list[float] = []
    for k in range(n):
        _feed_until_rest(backend)
        qd = np.zeros(6)
        qd[5] = PROBE_QD_RAD_S if k % 2 == 0 else -PROBE_QD_RAD_S
        cmd = RobotCommand(qd_rad_s=qd)
        t0 = time.perf_counter()
        backend.send_command(cmd)
        next_send = t0 + PERIOD_S
        while True:
            state = backend.read_state()
            now = time.perf_counter()
            if state.protective_stop:
                raise RobotError(f"the emulator stopped the arm: {state.stop_reason}")
            if state.qd_rad_s[5] != 0.0:
                out.append(now - t0)
                break
            if now - t0 > 1.0:
                raise RobotError("no state change within 1 s of a command")
            if now >= next_send:  # keep feeding the watchdog at the RTDE rate
                backend.send_command(cmd)
                next_send += PERIOD_S
            time.sleep(0.0001)
    _feed_until_rest(backend)
    return out


def _ms(values: list[float]) -> str:
    arr = np.array(values) * 1e3
    return (
        f"median {np.median(arr):.2f} ms, p99 {np.percentile(arr, 99):.2f} ms, "
        f"max {arr.max():.2f} ms (n = {len(arr)})"
    )


def run(quick: bool = False) -> None:
    n_trips = 30 if quick else 200
    loop_s = 2.0 if quick else 10.0
    desc = RobotDescription.named("ur10e")
    print("UR backend on the UR controller EMULATOR (a test double; figures of this machine)")
    with ur_emulator_process() as host:
        backend = URBackend(desc, URSetup(host=host))
        backend.connect()
        try:
            trips = round_trips_s(backend, n_trips)
        finally:
            backend.disconnect()
        print(f"command → state round trip: {_ms(trips)}; the RTDE period is 2.00 ms")

        backend = URBackend(desc, URSetup(host=host))
        loop = ControlLoop(
            desc,
            ControllerParams(fixed_base=True),
            backend,
            supervisor=SafetySupervisor(desc, SafetyConfig(), PERIOD_S),
        )
        loop.start()
        runner = RealtimeRunner(loop, rate_hz=1.0 / PERIOD_S)
        try:
            runner.start()
            thread = runner.thread
            priority = set_fifo_priority(
                thread.native_id if thread is not None else None, CONTROL_PRIORITY
            )
            time.sleep(0.5)  # warm-up (the first command arms the watchdog)
            runner.reset_stats()
            time.sleep(loop_s)
            stats = runner.stats()
            halted = runner.latest_tick is not None and runner.latest_tick.protective_stop
        finally:
            runner.stop()
            loop.close()
        print(f"control loop on the UR backend ({priority}): {stats.summary()}")
        print(
            f"  lateness median {stats.lateness_median_s * 1e6:.0f} µs, p99 "
            f"{stats.lateness_p99_s * 1e6:.0f} µs, max {stats.lateness_max_s * 1e6:.0f} µs; "
            f"tick median {stats.tick_median_s * 1e6:.0f} µs, p99 {stats.tick_p99_s * 1e6:.0f} "
            f"µs; {'HALTED by the robot during the run' if halted else 'no halt'}"
        )
