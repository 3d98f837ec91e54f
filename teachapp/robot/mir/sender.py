"""A rate-paced "latest wins" twist sender: one thread publishes the newest (v, ω) at a fixed rate.

Usage::

    sender = LatestTwistSender(publish, rate_hz=40.0, max_age_s=0.1)  # publish(v, ω)
    sender.set(0.1, 0.0)      # from the control thread: one tuple assignment, never blocks
    sender.zero_now()         # zero twist, published at once (not at the next period)
    sender.close()            # stop the thread (publishes nothing more)

The control loop runs at 500 Hz; a base takes commands at 25–50 Hz. Decoupling the two with one
reference that the control thread overwrites keeps the control thread free of any network call.

A twist older than ``max_age_s`` is published as zero: if the control thread hangs (or stops
calling :meth:`~LatestTwistSender.set`), the sender does not keep repeating its last command.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

Publish = Callable[[float, float], None]


class LatestTwistSender:
    """Publishes the latest (v [m/s], ω [rad/s]) every 1/rate_hz s from its own daemon thread."""

    def __init__(
        self,
        publish: Publish,
        rate_hz: float,
        *,
        max_age_s: float = 0.1,
        name: str = "twist-sender",
    ) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ValueError(f"rate_hz must be a positive number, got {rate_hz}")
        if not (math.isfinite(max_age_s) and max_age_s > 0.0):
            raise ValueError(f"max_age_s must be a positive number, got {max_age_s}")
        self._publish = publish
        self.period_s = 1.0 / rate_hz
        self._max_age_ns = int(max_age_s * 1e9)
        self._latest: tuple[float, float, int] = (0.0, 0.0, 0)
        """(v [m/s], ω [rad/s], monotonic time of set [ns])."""
        self._wake = threading.Event()
        self._stop = False
        self.errors = 0
        """Publish calls that raised (the thread keeps running)."""
        self.sent = 0
        """Publish calls made."""
        self.expired = 0
        """Periods that published zero because the latest twist was older than max_age_s."""
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    @property
    def latest(self) -> tuple[float, float]:
        """The latest twist set (v [m/s], ω [rad/s]), before the age check."""
        v, omega, _ = self._latest
        return v, omega

    def set(self, v_m_s: float, omega_rad_s: float) -> None:
        """Make (v, ω) the twist of the next periods (until it is older than ``max_age_s``);
        never blocks (one reference assignment)."""
        self._latest = (v_m_s, omega_rad_s, time.monotonic_ns())

    def zero_now(self) -> None:
        """Zero twist, published by the sender thread at once."""
        self._latest = (0.0, 0.0, time.monotonic_ns())
        self._wake.set()

    def close(self, timeout_s: float = 1.0) -> None:
        """Stop the thread; idempotent. Nothing is published after it returns."""
        self._stop = True
        self._wake.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout_s)

    def _run(self) -> None:
        next_s = time.monotonic()
        while True:
            self._wake.wait(max(0.0, next_s - time.monotonic()))
            self._wake.clear()
            if self._stop:
                return
            v, omega, t_set_ns = self._latest
            if (v != 0.0 or omega != 0.0) and time.monotonic_ns() - t_set_ns > self._max_age_ns:
                v = omega = 0.0  # a stale command is not repeated
                self.expired += 1
            try:
                self._publish(v, omega)
            except Exception:  # a failed send must not end the stream of later sends
                self.errors += 1
            self.sent += 1
            now = time.monotonic()
            next_s += self.period_s
            if next_s < now:  # late (a stall): resume the rate from now, no burst
                next_s = now + self.period_s
