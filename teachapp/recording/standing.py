"""Which waypoints of a recording still stand: the one rule for export, replay, execute and info.

A recording never erases a waypoint. Withdrawing one (the page's "remove last waypoint") adds a
:class:`WaypointRemoval`; from its time on, that waypoint no longer counts. Where the removals
come from depends on the file's ``format_version`` (``teachapp.session`` record):

- **2 and later**: the ``teachapp_msgs/msg/WaypointRemoval`` messages of
  ``/teach/waypoint_removals``, whose ``index`` field names the waypoint. The ``waypoint_removed``
  events next to them are for people (a log panel) and are not read.
- **1** (or no version): only the ``waypoint_removed`` events exist. Their text,
  ``"waypoint N removed"``, is read once, here, by :func:`removals_from_events`: N is the number
  after the first word ``waypoint``. A text without one is a removal of **the last waypoint
  standing at that time** (what the only removal the app offers does).

:func:`standing_waypoints` then replays marks and removals in time order (a mark and a removal
at the same instant: the mark first). A removal that names no standing waypoint changes
nothing.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from teachapp.recording.metadata import META_SESSION
from teachapp.recording.records import EventRecord, WaypointRecord

REMOVAL_EVENT_KIND = "waypoint_removed"
FIRST_STRUCTURED_VERSION = 2
"""The first ``format_version`` whose removals are ``WaypointRemoval`` messages."""
_LEGACY_INDEX = re.compile(r"\bwaypoint (\d+)\b")


@dataclass(frozen=True, slots=True)
class WaypointRemoval:
    """A waypoint withdrawn at ``t_ns`` (control clock [ns])."""

    t_ns: int
    index: int | None
    """The ``WaypointRecord.index`` withdrawn; None (format 1 only, a text without a number):
    the last waypoint standing at ``t_ns``."""


def removal_text(index: int) -> str:
    """The readable line of a ``waypoint_removed`` event (for people; never parsed back in a
    format-2 file)."""
    return f"waypoint {index} removed"


def removals_from_events(events: Iterable[EventRecord]) -> list[WaypointRemoval]:
    """Format 1: the removals that the ``waypoint_removed`` events' texts describe (module doc)."""
    out: list[WaypointRemoval] = []
    for event in events:
        if event.kind != REMOVAL_EVENT_KIND:
            continue
        match = _LEGACY_INDEX.search(event.text)
        out.append(WaypointRemoval(event.t_ns, int(match.group(1)) if match else None))
    return out


def format_version(metadata: Mapping[str, Mapping[str, str]]) -> int:
    """The file's ``format_version`` (1 when absent or unreadable: the oldest layout)."""
    text = metadata.get(META_SESSION, {}).get("format_version", "")
    try:
        return max(int(text), 1)
    except ValueError:
        return 1


def recorded_removals(
    metadata: Mapping[str, Mapping[str, str]],
    removal_messages: Iterable[WaypointRemoval],
    events: Iterable[EventRecord],
) -> list[WaypointRemoval]:
    """The removals of a file: its ``WaypointRemoval`` messages from format 2 on, its events'
    texts before (module doc); in time order."""
    if format_version(metadata) >= FIRST_STRUCTURED_VERSION:
        removals = list(removal_messages)
    else:
        removals = removals_from_events(events)
    return sorted(removals, key=lambda r: r.t_ns)


def standing_waypoints(
    waypoints: Sequence[WaypointRecord],
    removals: Sequence[WaypointRemoval],
    *,
    until_t_ns: int | None = None,
) -> list[WaypointRecord]:
    """The waypoints marked and not withdrawn (up to ``until_t_ns`` inclusive, if given), in
    the order marked."""
    items: list[tuple[int, int, int]] = [(w.t_ns, 0, k) for k, w in enumerate(waypoints)]
    items += [(r.t_ns, 1, k) for k, r in enumerate(removals)]
    items.sort()
    standing: list[WaypointRecord] = []
    for t_ns, is_removal, k in items:
        if until_t_ns is not None and t_ns > until_t_ns:
            break
        if not is_removal:
            standing.append(waypoints[k])
            continue
        index = removals[k].index
        for j in range(len(standing) - 1, -1, -1):
            if index is None or standing[j].index == index:
                del standing[j]
                break
    return standing
