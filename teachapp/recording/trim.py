"""A copy of a recording without the idle time at its start and end.

A demonstration usually starts with the worker walking up to the robot and ends with them
stepping back: seconds in which nothing happens. :func:`trim_recording` writes a **new**
recording (through the recorder, :class:`~teachapp.recording.writer.DemoRecorder`; the source
is only read) that keeps the ticks from the first *active* tick to the last one, with a margin:

- a tick is **active** when the operator pushes (``|f_ext| > IDLE_FORCE_N``, the force part of
  the measured wrench at the EE) or anything moves (``max |q̇_i| > IDLE_JOINT_RATE_RAD_S``,
  ``|v| > IDLE_BASE_V_M_S`` or ``|ω| > IDLE_BASE_OMEGA_RAD_S``);
- the kept window is ``[first active − MARGIN_S, last active + MARGIN_S]``, within the
  recording; ``start_s`` / ``end_s`` (seconds from the start of the recording, as
  ``teachapp info`` shows times) replace the detected edge they name.

Every waypoint and event is kept, with its time; one that lies outside the window is
stamped at the nearer edge of the window (a waypoint marked while standing still before the
first push is still a waypoint), and their number is written in the ``teachapp.trim``
metadata record (with the source, the window and the thresholds). The other metadata records
are copied as they were (the ``teachapp.summary`` is written anew).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from teachapp.control.params import ControllerParams
from teachapp.errors import InvalidInputError
from teachapp.recording.frames import robot_urdf_for
from teachapp.recording.metadata import META_SUMMARY
from teachapp.recording.part_file import PartFile
from teachapp.recording.paths import SUFFIX, is_taken
from teachapp.recording.reader import LoadedRecording, load_recording
from teachapp.recording.records import TickRecord
from teachapp.recording.writer import (
    DEFAULT_CHUNK_BYTES,
    DEFAULT_FLUSH_PERIOD_S,
    DEFAULT_MARKER_RATE_HZ,
    DEFAULT_QUEUE_TICKS,
    DemoRecorder,
)

IDLE_FORCE_N = 3.0
"""[N] an operator force above this is a hand on the robot: above the safety layer's default
force dead band (2 N, ``SafetyConfig.dead_band_force_n``), below which a reading moves
nothing; a deliberate push is tens of N."""
IDLE_JOINT_RATE_RAD_S = 0.01
"""[rad/s] a joint faster than this moves (0.6 °/s)."""
IDLE_BASE_V_M_S = 0.005
"""[m/s] the base moves."""
IDLE_BASE_OMEGA_RAD_S = 0.01
"""[rad/s] the base turns."""
MARGIN_S = 0.25
"""[s] kept before the first and after the last active tick."""
META_TRIM = "teachapp.trim"


@dataclass(frozen=True)
class TrimReport:
    out: Path
    kept_from_s: float
    """Window start [s from the start of the source]."""
    kept_to_s: float
    ticks_kept: int
    ticks_dropped: int
    moved_records: int
    """Waypoints and events outside the window, stamped at its edge."""

    def summary(self) -> str:
        return (
            f"wrote {self.out}: kept {self.kept_from_s:.3f} … {self.kept_to_s:.3f} s "
            f"({self.ticks_kept} ticks, {self.ticks_dropped} idle dropped)"
            + (
                f", {self.moved_records} waypoints/events moved to the edge"
                if self.moved_records
                else ""
            )
        )


def is_active(tick: TickRecord) -> bool:
    """The operator pushes or something moves (module docstring)."""
    force = float(np.linalg.norm(np.asarray(tick.wrench_ext_base, dtype=float)[:3]))
    qd = float(np.max(np.abs(np.asarray(tick.qd_rad_s, dtype=float))))
    v, omega = (abs(float(u)) for u in tick.base_twist_base)
    return (
        force > IDLE_FORCE_N
        or qd > IDLE_JOINT_RATE_RAD_S
        or v > IDLE_BASE_V_M_S
        or omega > IDLE_BASE_OMEGA_RAD_S
    )


def trim_window_ns(
    rec: LoadedRecording, start_s: float | None = None, end_s: float | None = None
) -> tuple[int, int]:
    """The kept window [t_from, t_to] of the control clock [ns] (module docstring)."""
    if not rec.ticks:
        raise InvalidInputError(f"{rec.path}: the recording has no ticks (nothing to trim)")
    t0 = rec.start_t_ns
    for name, value in (("--start", start_s), ("--end", end_s)):
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise InvalidInputError(f"{name} must be a time ≥ 0 s, not {value}")
    first, last = rec.ticks[0].t_ns, rec.ticks[-1].t_ns
    active = [t.t_ns for t in rec.ticks if is_active(t)]
    if (start_s is None or end_s is None) and not active:
        raise InvalidInputError(
            f"{rec.path}: no force on the hand and no motion anywhere: all of it is idle "
            "(give --start and --end to keep a part)"
        )
    margin = round(MARGIN_S * 1e9)
    lo = max(first, active[0] - margin) if start_s is None else t0 + round(start_s * 1e9)
    hi = min(last, active[-1] + margin) if end_s is None else t0 + round(end_s * 1e9)
    if hi <= lo:
        raise InvalidInputError(
            f"the window {(lo - t0) / 1e9:.3f} … {(hi - t0) / 1e9:.3f} s is empty"
        )
    return lo, hi


def trim_recording(
    source: Path,
    out: Path,
    *,
    start_s: float | None = None,
    end_s: float | None = None,
) -> TrimReport:
    """Write the trimmed copy of ``source`` to the new file ``out`` (module docstring).

    InvalidInputError if ``out`` (or its ``.part``) exists, is the source, or the window holds
    no tick."""
    source, out = Path(source), Path(out)
    if out.is_dir():
        raise InvalidInputError(f"--out {out} is a folder; give the new file's name")
    if not out.name.endswith(SUFFIX):
        out = out.with_name(out.name + SUFFIX)
    if out.resolve() == source.resolve():
        raise InvalidInputError("--out is the recording itself; a recording is never rewritten")
    if is_taken(out):
        raise InvalidInputError(f"{out} exists; a trimmed copy goes to a new file")
    rec = load_recording(source)
    lo, hi = trim_window_ns(rec, start_s, end_s)
    ticks = [t for t in rec.ticks if lo <= t.t_ns <= hi]
    if not ticks:
        raise InvalidInputError(f"{source}: no tick between the given --start and --end")
    description = rec.description()
    try:
        params: ControllerParams | None = ControllerParams.model_validate(rec.params_dict())
    except ValueError:
        params = None
    removed_at = {r.t_ns: r.index for r in rec.removals}
    moved = 0

    def clamp(t_ns: int) -> int:
        nonlocal moved
        if lo <= t_ns <= hi:
            return t_ns
        moved += 1
        return min(max(t_ns, lo), hi)

    metadata = {k: dict(v) for k, v in rec.metadata.items() if k not in (META_SUMMARY, META_TRIM)}
    urdf = rec.urdf or robot_urdf_for(description)[0]
    waypoints = [replace(w, t_ns=clamp(w.t_ns)) for w in rec.waypoints]
    events = []
    for e in rec.events:
        index = removed_at.get(e.t_ns) if e.kind == "waypoint_removed" else None
        events.append(replace(e, t_ns=clamp(e.t_ns), removed_waypoint_index=index))
    metadata[META_TRIM] = {
        "source": source.name,
        "kept_from_t_ns": str(lo),
        "kept_to_t_ns": str(hi),
        "kept_from_s": repr((lo - rec.start_t_ns) / 1e9),
        "kept_to_s": repr((hi - rec.start_t_ns) / 1e9),
        "explicit": ",".join(n for n, v in (("start", start_s), ("end", end_s)) if v is not None),
        "idle_force_n": repr(IDLE_FORCE_N),
        "idle_joint_rate_rad_s": repr(IDLE_JOINT_RATE_RAD_S),
        "idle_base_v_m_s": repr(IDLE_BASE_V_M_S),
        "idle_base_omega_rad_s": repr(IDLE_BASE_OMEGA_RAD_S),
        "margin_s": repr(MARGIN_S),
        "moved_records": str(moved),
    }
    part = PartFile.create(out, fsync=True)
    recorder = DemoRecorder(
        part,
        description=description,
        params=params,
        metadata=metadata,
        urdf=urdf,
        rate_hz=None,
        queue_ticks=DEFAULT_QUEUE_TICKS,
        flush_period_s=DEFAULT_FLUSH_PERIOD_S,
        chunk_bytes=DEFAULT_CHUNK_BYTES,
        marker_rate_hz=DEFAULT_MARKER_RATE_HZ,
        blocking=True,
    )
    # in time order, as the control loop hands them over
    timeline: list[tuple[int, int, object]] = [(t.t_ns, 1, t) for t in ticks]
    timeline += [(w.t_ns, 2, w) for w in waypoints] + [(e.t_ns, 0, e) for e in events]
    timeline.sort(key=lambda item: (item[0], item[1]))
    for _, kind, record in timeline:
        if kind == 1:
            recorder.log_tick(record)  # type: ignore[arg-type]
        elif kind == 2:
            recorder.log_waypoint(record)  # type: ignore[arg-type]
        else:
            recorder.log_event(record)  # type: ignore[arg-type]
    final = recorder.close()
    return TrimReport(
        out=final,
        kept_from_s=(lo - rec.start_t_ns) / 1e9,
        kept_to_s=(hi - rec.start_t_ns) / 1e9,
        ticks_kept=len(ticks),
        ticks_dropped=len(rec.ticks) - len(ticks),
        moved_records=moved,
    )
