"""The waypoints of a recording as JSON, CSV or URScript.

Per waypoint: index, label, time (``time_s`` from the start of the recording and ``t_ns`` of
the control clock), the six joint angles [rad] (``actual_q_0`` … ``actual_q_5`` in CSV, UR's
data-recorder names), the TCP pose in the arm base frame (position [m] and rotation vector
[rad], UR's convention) and the base pose in the world frame (x [m], y [m], θ [rad]).
"""

from __future__ import annotations

import csv
import io
import json
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from teachapp.errors import InvalidInputError, RecordingError
from teachapp.recording.info import recording_info
from teachapp.recording.records import EventRecord, WaypointRecord

_REMOVED = re.compile(r"waypoint (\d+)")
FORMATS: tuple[str, ...] = ("json", "csv", "urscript", "viser")
SUFFIXES = {
    "json": ".waypoints.json",
    "csv": ".waypoints.csv",
    "urscript": ".script",
    "viser": ".viser",
}
CSV_COLUMNS: tuple[str, ...] = (
    "index",
    "label",
    "time_s",
    "t_ns",
    *(f"actual_q_{k}" for k in range(6)),
    "tcp_x_m",
    "tcp_y_m",
    "tcp_z_m",
    "tcp_rx_rad",
    "tcp_ry_rad",
    "tcp_rz_rad",
    "base_x_m",
    "base_y_m",
    "base_theta_rad",
)


def effective_waypoints(
    waypoints: Sequence[WaypointRecord], events: Sequence[EventRecord]
) -> list[WaypointRecord]:
    """The waypoints still standing: those withdrawn by a later ``waypoint_removed`` event are
    dropped (the event names the index; without one, the last standing waypoint goes)."""
    items: list[tuple[int, int, object]] = [(w.t_ns, 0, w) for w in waypoints]
    items += [(e.t_ns, 1, e) for e in events if e.kind == "waypoint_removed"]
    standing: list[WaypointRecord] = []
    for _, _, item in sorted(items, key=lambda x: (x[0], x[1])):
        if isinstance(item, WaypointRecord):
            standing.append(item)
            continue
        assert isinstance(item, EventRecord)
        match = _REMOVED.search(item.text)
        index = int(match.group(1)) if match else None
        for k in range(len(standing) - 1, -1, -1):
            if index is None or standing[k].index == index:
                del standing[k]
                break
    return standing


def waypoint_rows(waypoints: Sequence[WaypointRecord], start_t_ns: int) -> list[dict[str, Any]]:
    """One flat dict per waypoint with the CSV columns."""
    rows = []
    for wp in waypoints:
        row: dict[str, Any] = {
            "index": wp.index,
            "label": wp.label,
            "time_s": (wp.t_ns - start_t_ns) / 1e9,
            "t_ns": wp.t_ns,
        }
        row.update({f"actual_q_{k}": float(v) for k, v in enumerate(wp.q_rad)})
        for key, v in zip(("tcp_x_m", "tcp_y_m", "tcp_z_m"), wp.tcp_position_arm_m, strict=True):
            row[key] = float(v)
        for key, v in zip(
            ("tcp_rx_rad", "tcp_ry_rad", "tcp_rz_rad"), wp.tcp_rotvec_arm_rad, strict=True
        ):
            row[key] = float(v)
        for key, v in zip(
            ("base_x_m", "base_y_m", "base_theta_rad"), wp.base_pose_world, strict=True
        ):
            row[key] = float(v)
        rows.append(row)
    return rows


def waypoints_csv(waypoints: Sequence[WaypointRecord], start_t_ns: int) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(CSV_COLUMNS), lineterminator="\n")
    writer.writeheader()
    for row in waypoint_rows(waypoints, start_t_ns):
        writer.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
    return buf.getvalue()


def waypoints_json(
    waypoints: Sequence[WaypointRecord],
    start_t_ns: int,
    metadata: dict[str, dict[str, str]],
    source: str,
) -> str:
    robot = metadata.get("teachapp.robot", {})
    try:
        joint_names = json.loads(robot.get("joint_names", "[]"))
    except json.JSONDecodeError:
        joint_names = []
    doc = {
        "recording": source,
        "model": robot.get("model", ""),
        "task": metadata.get("teachapp.session", {}).get("task", ""),
        "joint_names": joint_names,
        "frames": {
            "q_rad": "arm joint angles, UR order and sign",
            "tcp_pose_arm": "TCP in the arm base frame: position [m], rotation vector [rad]",
            "base_pose_world": "base in the world frame: x [m], y [m], theta [rad]",
        },
        "waypoints": [
            {
                "index": wp.index,
                "label": wp.label,
                "time_s": (wp.t_ns - start_t_ns) / 1e9,
                "t_ns": wp.t_ns,
                "q_rad": [float(v) for v in wp.q_rad],
                "tcp_pose_arm": {
                    "position_m": [float(v) for v in wp.tcp_position_arm_m],
                    "rotvec_rad": [float(v) for v in wp.tcp_rotvec_arm_rad],
                },
                "base_pose_world": {
                    "x_m": float(wp.base_pose_world[0]),
                    "y_m": float(wp.base_pose_world[1]),
                    "theta_rad": float(wp.base_pose_world[2]),
                },
            }
            for wp in waypoints
        ],
    }
    return json.dumps(doc, indent=2) + "\n"


def default_output(recording: Path, fmt: str) -> Path:
    stem = recording.name
    for suffix in (".mcap.part", ".mcap"):
        if stem.endswith(suffix):
            stem = stem[: -len(suffix)]
            break
    return recording.with_name(stem + SUFFIXES[fmt])


def export_recording(
    recording: Path,
    fmt: str,
    out: Path | None = None,
    *,
    force: bool = False,
    acceleration_rad_s2: float | None = None,
    speed_rad_s: float | None = None,
    blend_m: float = 0.0,
) -> Path:
    """Write the waypoints of ``recording`` in ``fmt``; returns the output path.

    Never overwrites ``out`` unless ``force``. ``viser`` delegates to the web app's exporter.
    """
    if fmt not in FORMATS:
        raise InvalidInputError(f"unknown export format {fmt!r}; valid: {', '.join(FORMATS)}")
    recording = Path(recording)
    target = Path(out) if out is not None else default_output(recording, fmt)
    if target.exists() and not force:
        raise InvalidInputError(f"{target} exists; pass --force to overwrite it")
    if fmt == "viser":
        return _export_viser(recording, target)
    info = recording_info(recording)
    waypoints = effective_waypoints(info.waypoints, info.events)
    metadata, start = info.metadata, info.start_t_ns
    if fmt == "csv":
        text = waypoints_csv(waypoints, start)
    elif fmt == "json":
        text = waypoints_json(waypoints, start, metadata, recording.name)
    else:
        from teachapp.program.urscript import (
            DEFAULT_ACCELERATION_RAD_S2,
            DEFAULT_SPEED_RAD_S,
            urscript_program,
        )

        session = metadata.get("teachapp.session", {})
        title = f"{recording.name}" + (f", task {session['task']}" if session.get("task") else "")
        text = urscript_program(
            waypoints,
            acceleration_rad_s2=acceleration_rad_s2 or DEFAULT_ACCELERATION_RAD_S2,
            speed_rad_s=speed_rad_s or DEFAULT_SPEED_RAD_S,
            blend_m=blend_m,
            title=title,
        )
    try:
        target.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise RecordingError(f"cannot write {target}: {exc.strerror}") from None
    return target


def _export_viser(recording: Path, target: Path) -> Path:
    try:
        from teachapp.webapp.scene_export import export_viser_scene
    except ImportError as exc:
        raise InvalidInputError(
            f"the viser scene export is not available in this installation ({exc})"
        ) from None
    return Path(export_viser_scene(recording, target))
