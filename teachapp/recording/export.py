"""The standing waypoints of a recording as JSON or CSV (the URScript program is in
:mod:`teachapp.program.urscript`, the ``.viser`` scene in :mod:`teachapp.webapp.scene_export`).

Per waypoint: index, label, time (``time_s`` from the start of the recording and ``t_ns`` of
the control clock), the six joint angles [rad] (``actual_q_0`` … ``actual_q_5`` in CSV, UR's
data-recorder names), the TCP pose in the arm base frame (position [m] and rotation vector
[rad], UR's convention), the base pose in the world frame (x [m], y [m], θ [rad]) and the
action the waypoint carries (``action``: '', 'gripper_close', 'gripper_open', 'wait',
'set_output'; ``wait_s``, ``output_target``, ``output_index``, ``output_value``). The motion
parameters (motion, speed, acceleration, blend) belong to a program's steps: the export of a
``.program.json`` as JSON or CSV (:mod:`teachapp.program.tables`).
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from teachapp.errors import InvalidInputError, RecordingError
from teachapp.recording.info import recording_info
from teachapp.recording.records import WaypointRecord

FORMATS: tuple[str, ...] = ("json", "csv")
"""The formats of this module (the CLI adds ``urscript`` from program, ``viser`` from webapp)."""
SUFFIXES = {"json": ".waypoints.json", "csv": ".waypoints.csv"}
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
    "action",
    "wait_s",
    "output_target",
    "output_index",
    "output_value",
)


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
        row.update(_action_fields(wp))
        rows.append(row)
    return rows


def _action_fields(wp: WaypointRecord) -> dict[str, Any]:
    a = wp.action
    return {
        "action": a.kind.value,
        "wait_s": float(a.wait_s),
        "output_target": a.output_target,
        "output_index": a.output_index,
        "output_value": int(a.output_value),
    }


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
                "action": _action_fields(wp),
            }
            for wp in waypoints
        ],
    }
    return json.dumps(doc, indent=2) + "\n"


def default_output(recording: Path, suffix: str) -> Path:
    """``NAME<suffix>`` next to ``NAME.mcap`` (or ``NAME.mcap.part``)."""
    stem = recording.name
    for ending in (".mcap.part", ".mcap"):
        if stem.endswith(ending):
            stem = stem[: -len(ending)]
            break
    return recording.with_name(stem + suffix)


def output_path(recording: Path, suffix: str, out: Path | None, *, force: bool) -> Path:
    """Where an export of ``recording`` goes: ``out``, or :func:`default_output`; refused
    (InvalidInputError) if it exists and not ``force``."""
    target = Path(out) if out is not None else default_output(Path(recording), suffix)
    if target.exists() and not force:
        raise InvalidInputError(f"{target} exists; pass --force to overwrite it")
    return target


def write_text(target: Path, text: str) -> Path:
    """Write an export; RecordingError (one line) if the file cannot be written."""
    try:
        target.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise RecordingError(f"cannot write {target}: {exc.strerror}") from None
    return target


def export_recording(
    recording: Path, fmt: str, out: Path | None = None, *, force: bool = False
) -> Path:
    """Write the standing waypoints of ``recording`` as ``fmt`` (json or csv); the output path.

    Never overwrites ``out`` unless ``force``. The URScript program is
    :func:`teachapp.program.urscript.export_urscript`, the ``.viser`` scene
    :func:`teachapp.webapp.scene_export.export_viser_scene`; the CLI offers all four.
    """
    if fmt not in FORMATS:
        raise InvalidInputError(f"unknown export format {fmt!r}; valid: {', '.join(FORMATS)}")
    recording = Path(recording)
    target = output_path(recording, SUFFIXES[fmt], out, force=force)
    info = recording_info(recording)
    waypoints = info.standing_waypoints()
    if fmt == "csv":
        text = waypoints_csv(waypoints, info.start_t_ns)
    else:
        text = waypoints_json(waypoints, info.start_t_ns, info.metadata, recording.name)
    return write_text(target, text)
