"""A real robot behind a caller that ticks as fast as it can: one command per control period of
the wall clock.

A simulator advances one period per :meth:`~teachapp.robot.backend.RobotBackend.send_command`,
so a program run (:func:`teachapp.program.run.run_to_end`) ticks it in a plain loop. A real
robot's clock runs by itself: :class:`PacedBackend` makes the same loop real time::

    backend = PacedBackend(URBackend(desc, setup))   # connect, read_state, … pass through
    run_to_end(ProgramRun(program, backend))          # send_command returns at the next period

Pacing is sleep-until-deadline on absolute deadlines t0 + k·T (T = the robot's ``period_s``, no
drift), as :class:`teachapp.runtime.realtime.RealtimeRunner` paces its loop: each command is
sent at once and :meth:`PacedBackend.send_command` returns at the next deadline, so the next
:meth:`read_state` is the state at the start of the next period. A caller later than one period
(planning a move) is counted (:attr:`PacedBackend.missed_deadlines`) and re-synchronised to the
next deadline, never a burst of catch-up commands.
"""

from __future__ import annotations

import time

from teachapp.robot.backend import RobotBackend, RobotCommand, WrappedBackend


class PacedBackend(WrappedBackend):
    """``inner`` with :meth:`send_command` paced to its control period (module docstring)."""

    def __init__(self, inner: RobotBackend) -> None:
        super().__init__(inner)
        self._period_ns = round(inner.period_s * 1e9)
        self._t0_ns: int | None = None
        self._k = 0
        self.missed_deadlines = 0
        """Commands that came more than one period after their deadline."""
        self.longest_gap_s = 0.0
        """The longest time between the returns of two commands of ``inner`` [s] (a real
        robot's watchdog limits it)."""
        self._last_send_ns: int | None = None

    def send_command(self, command: RobotCommand) -> RobotCommand:
        applied = self.inner.send_command(command)
        now = time.perf_counter_ns()
        if self._last_send_ns is not None:
            self.longest_gap_s = max(self.longest_gap_s, (now - self._last_send_ns) * 1e-9)
        self._last_send_ns = now
        if self._t0_ns is None:
            self._t0_ns, self._k = now, 0
        self._k += 1
        deadline = self._t0_ns + self._k * self._period_ns
        now = time.perf_counter_ns()
        if now > deadline + self._period_ns:  # late: re-synchronise, no burst
            self.missed_deadlines += 1
            self._k = (now - self._t0_ns) // self._period_ns + 1
            deadline = self._t0_ns + self._k * self._period_ns
        if deadline > now:
            time.sleep((deadline - now) * 1e-9)
        return applied


__all__ = ["PacedBackend"]
