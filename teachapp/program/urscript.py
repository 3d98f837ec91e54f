"""The waypoint program as URScript: what a UR controller runs.

One ``movej`` per waypoint, in order, with the recorded joint angles (UR's order and sign, so
they are the angles the pendant shows)::

    def teach_program():
      # waypoint 0 "above bin": base pose x=1.2000 m, y=0.3000 m, theta=0.1000 rad (world)
      movej([0.00000000, -1.90000000, 1.90000000, -1.57000000, -1.57000000, 0.00000000],
            a=1.4, v=1.05)   (one line in the file)
      ...
    end
    teach_program()

``a`` [rad/s²] and ``v`` [rad/s] are the joint acceleration and speed of every move (UR's
defaults 1.4 and 1.05), ``r`` [m] an optional blend radius. The arm program cannot move the
mobile base: each waypoint's base pose is a comment, for the MiR mission or the operator.
Export ``.script`` text, never Polyscope ``.urp`` (XML tied to one installation).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from teachapp.errors import InvalidInputError
from teachapp.recording.records import WaypointRecord

DEFAULT_ACCELERATION_RAD_S2 = 1.4  # [rad/s²] UR's movej default
DEFAULT_SPEED_RAD_S = 1.05  # [rad/s] UR's movej default
PROGRAM_NAME = "teach_program"


def _comment(text: str) -> str:
    """Text safe inside a URScript comment (one line, printable)."""
    return "".join(ch if ch.isprintable() else " " for ch in text).replace('"', "'")


def _check_positive(name: str, value: float, upper: float) -> None:
    if not (math.isfinite(value) and 0 < value <= upper):
        raise InvalidInputError(f"{name} must be in (0, {upper}], not {value}")


def urscript_program(
    waypoints: Sequence[WaypointRecord],
    *,
    acceleration_rad_s2: float = DEFAULT_ACCELERATION_RAD_S2,
    speed_rad_s: float = DEFAULT_SPEED_RAD_S,
    blend_m: float = 0.0,
    title: str = "",
    name: str = PROGRAM_NAME,
) -> str:
    """A runnable URScript program: ``def name(): … end`` and a call, one ``movej`` per waypoint."""
    if not waypoints:
        raise InvalidInputError("the recording has no waypoints: there is nothing to export")
    _check_positive("acceleration", acceleration_rad_s2, 40.0)
    _check_positive("speed", speed_rad_s, 6.3)
    if not (math.isfinite(blend_m) and 0 <= blend_m <= 2.0):
        raise InvalidInputError(f"blend radius must be in [0, 2] m, not {blend_m}")
    if not name.isidentifier():
        raise InvalidInputError(f"program name {name!r} is not an identifier")
    lines = [
        f"# teachapp waypoint program{': ' + _comment(title) if title else ''}",
        f"# {len(waypoints)} waypoints; joint angles [rad] in UR order and sign.",
        "# The arm program cannot move the mobile base: drive it to the base pose noted at",
        "# each waypoint (world frame) before the arm moves there.",
        f"def {name}():",
    ]
    blend = f", r={blend_m:g}" if blend_m > 0 else ""
    for wp in waypoints:
        q = [float(v) for v in wp.q_rad]
        if len(q) != 6 or not all(math.isfinite(v) for v in q):
            raise InvalidInputError(f"waypoint {wp.index} has invalid joint angles {q}")
        x, y, theta = (float(v) for v in wp.base_pose_world)
        label = f' "{_comment(wp.label)}"' if wp.label else ""
        lines.append(
            f"  # waypoint {wp.index}{label}: base pose x={x:.4f} m, y={y:.4f} m, "
            f"theta={theta:.4f} rad (world)"
        )
        joints = ", ".join(f"{v:.8f}" for v in q)
        lines.append(f"  movej([{joints}], a={acceleration_rad_s2:g}, v={speed_rad_s:g}{blend})")
    lines += ["end", f"{name}()"]
    return "\n".join(lines) + "\n"


SUFFIX = ".script"


def export_urscript(
    recording: Path,
    out: Path | None = None,
    *,
    force: bool = False,
    acceleration_rad_s2: float | None = None,
    speed_rad_s: float | None = None,
    blend_m: float = 0.0,
) -> Path:
    """Write the program of ``recording``'s standing waypoints to ``out`` (default
    ``NAME.script`` next to it; never overwritten unless ``force``); returns the path."""
    from teachapp.recording.export import output_path, write_text
    from teachapp.recording.info import recording_info

    recording = Path(recording)
    target = output_path(recording, SUFFIX, out, force=force)
    info = recording_info(recording)
    task = info.metadata.get("teachapp.session", {}).get("task", "")
    text = urscript_program(
        info.standing_waypoints(),
        acceleration_rad_s2=DEFAULT_ACCELERATION_RAD_S2
        if acceleration_rad_s2 is None
        else acceleration_rad_s2,
        speed_rad_s=DEFAULT_SPEED_RAD_S if speed_rad_s is None else speed_rad_s,
        blend_m=blend_m,
        title=recording.name + (f", task {task}" if task else ""),
    )
    return write_text(target, text)
