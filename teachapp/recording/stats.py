"""What a recording counted: records written, time per mode, the span of its clock.

:class:`RecordingStats` is updated by the writer thread only (the control thread's counters of
dropped records live in :class:`~teachapp.recording.record_queue.RecordQueue`); the other
threads read it for reporting. :meth:`RecordingStats.summary_metadata` is the
``teachapp.summary`` record of a clean close.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field


@dataclass
class RecordingStats:
    """Counters of one recording (writer thread)."""

    ticks_written: int = 0
    events_written: int = 0
    waypoints_written: int = 0
    bad_records: int = 0
    """Records skipped because they cannot be encoded (each kind of problem is an event)."""
    first_t_ns: int | None = None
    """Control clock of the first record written [ns]."""
    last_t_ns: int = 0
    """Latest control clock of any record written [ns]."""
    mode_time_ns: dict[str, int] = field(default_factory=dict)
    """Control time spent in each zone mode [ns], in the order first visited."""
    _last_mode: tuple[str, int] | None = None

    def started(self, t_ns: int) -> None:
        """The first record of the file, stamped ``t_ns`` [ns]."""
        self.first_t_ns = t_ns

    def count_tick(self, t_ns: int, mode: str) -> None:
        """A tick in ``mode`` at ``t_ns`` [ns]: the time since the previous tick goes to the
        previous tick's mode."""
        self.ticks_written += 1
        if self._last_mode is not None:
            prev_mode, t_prev = self._last_mode
            self.mode_time_ns[prev_mode] = self.mode_time_ns.get(prev_mode, 0) + max(
                t_ns - t_prev, 0
            )
        self.mode_time_ns.setdefault(mode, 0)
        self._last_mode = (mode, t_ns)
        self.last_t_ns = max(self.last_t_ns, t_ns)

    def count_event(self, t_ns: int) -> None:
        self.events_written += 1
        self.last_t_ns = max(self.last_t_ns, t_ns)

    def count_waypoint(self, t_ns: int) -> None:
        self.waypoints_written += 1
        self.last_t_ns = max(self.last_t_ns, t_ns)

    def summary_metadata(self, *, dropped_ticks: int, dropped_events: int) -> dict[str, str]:
        """The ``teachapp.summary`` record written at a clean close."""
        return {
            "clean_close": "true",
            "ticks": str(self.ticks_written),
            "events": str(self.events_written),
            "waypoints": str(self.waypoints_written),
            "dropped_ticks": str(dropped_ticks),
            "dropped_events": str(dropped_events),
            "first_t_ns": str(self.first_t_ns or 0),
            "last_t_ns": str(self.last_t_ns),
            "modes_visited": json.dumps(list(self.mode_time_ns)),
            "mode_time_s": json.dumps({m: t / 1e9 for m, t in self.mode_time_ns.items()}),
        }
