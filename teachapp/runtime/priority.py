"""Real-time scheduling of a thread (Linux ``SCHED_FIFO``), best effort.

A real-time thread is not descheduled for a normal one: a browser rendering in software or a
compile on the same machine cannot delay its ticks. It needs CAP_SYS_NICE (root, or
``setcap cap_sys_nice+ep`` on the interpreter); without it the thread stays at normal priority and
the functions here say so instead of raising.

Threads started by a real-time thread inherit its policy and priority (glibc's default
``PTHREAD_INHERIT_SCHED``), which is how :mod:`teachapp.runtime.process` makes every thread of the
control process real-time: none of them can be preempted by a normal thread while it holds the
interpreter lock, so the control thread never waits behind a descheduled lock holder.
"""

from __future__ import annotations

import os

CONTROL_PRIORITY = 10
"""SCHED_FIFO priority of the control thread (1..99)."""
HELPER_PRIORITY = 5
"""SCHED_FIFO priority of the other threads of the control process (commands, feeder, writer)."""


def set_fifo_priority(native_tid: int | None, priority: int) -> str:
    """Give the thread ``native_tid`` (0: the calling thread) ``SCHED_FIFO`` at ``priority``.

    Returns what was done, as a phrase for the start-up banner; never raises."""
    sched = getattr(os, "sched_setscheduler", None)
    if native_tid is None or sched is None or not hasattr(os, "SCHED_FIFO"):
        return "normal priority (real-time scheduling not available here)"
    try:
        sched(native_tid, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError) as exc:
        return f"normal priority (real-time scheduling refused: {exc.strerror or exc})"
    return f"real-time priority (SCHED_FIFO {priority})"
