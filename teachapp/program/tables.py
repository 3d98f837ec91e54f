"""A program's steps as a table (JSON or CSV): one row per step, with its motion parameters and
its action.

Columns: ``step``, ``kind`` (move, gripper, wait, set_output), ``label``; for a move ``q_0`` …
``q_5`` [rad], the TCP pose in the arm base frame (``tcp_x_m`` … ``tcp_qw``, quaternion xyzw,
``tcp_source``), the base pose in the world (``base_x_m``, ``base_y_m``, ``base_theta_rad``),
``motion``, ``speed`` [rad/s | m/s], ``acceleration`` [rad/s² | m/s²], ``blend_m`` (as written)
and ``blend_effective_m`` (0 where the move is a stop point); for an action ``action``
(close/open), ``wait_s``, ``output_target``, ``output_index``, ``output_value``.
"""

from __future__ import annotations

import csv
import io
import json
from typing import Any

from teachapp.program.model import (
    GripperStep,
    MoveStep,
    Program,
    SetOutputStep,
    WaitStep,
    effective_blend_m,
)

STEP_COLUMNS: tuple[str, ...] = (
    "step",
    "kind",
    "label",
    *(f"q_{k}" for k in range(6)),
    "tcp_x_m",
    "tcp_y_m",
    "tcp_z_m",
    "tcp_qx",
    "tcp_qy",
    "tcp_qz",
    "tcp_qw",
    "tcp_source",
    "base_x_m",
    "base_y_m",
    "base_theta_rad",
    "motion",
    "speed",
    "acceleration",
    "blend_m",
    "blend_effective_m",
    "action",
    "wait_s",
    "output_target",
    "output_index",
    "output_value",
)


def step_rows(program: Program) -> list[dict[str, Any]]:
    """One row per step with every column (empty where it does not apply)."""
    rows = []
    for i, step in enumerate(program.steps):
        row: dict[str, Any] = dict.fromkeys(STEP_COLUMNS, "")
        row.update(step=i, kind=step.kind, label=step.label)
        if isinstance(step, MoveStep):
            row.update({f"q_{k}": v for k, v in enumerate(step.q_rad)})
            p, q = step.tcp_pose.position_arm_m, step.tcp_pose.quat_arm_xyzw
            row.update(zip(("tcp_x_m", "tcp_y_m", "tcp_z_m"), p, strict=True))
            row.update(zip(("tcp_qx", "tcp_qy", "tcp_qz", "tcp_qw"), q, strict=True))
            row["tcp_source"] = step.tcp_pose.source
            row.update(
                zip(("base_x_m", "base_y_m", "base_theta_rad"), step.base_tuple(), strict=True)
            )
            row.update(
                motion=step.motion,
                speed=step.speed,
                acceleration=step.acceleration,
                blend_m=step.blend_m,
                blend_effective_m=effective_blend_m(program.steps, i),
            )
        elif isinstance(step, GripperStep):
            row["action"] = step.action
        elif isinstance(step, WaitStep):
            row["wait_s"] = step.seconds
        elif isinstance(step, SetOutputStep):
            row.update(
                output_target=step.target, output_index=step.index, output_value=int(step.value)
            )
        rows.append(row)
    return rows


def steps_csv(program: Program) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(STEP_COLUMNS), lineterminator="\n")
    writer.writeheader()
    for row in step_rows(program):
        writer.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
    return buf.getvalue()


def steps_json(program: Program) -> str:
    """The program's header and its steps as rows (for tools; the program file itself is the
    editable document)."""
    doc = {
        "program": program.name,
        "schema_version": program.schema_version,
        "source": program.source,
        "model": program.robot.arm.name,
        "payload_kg": program.payload_kg,
        "part_mass_kg": program.part_mass_kg,
        "units": {
            "speed": "joint move: rad/s (leading joint); linear move: m/s (TCP)",
            "acceleration": "joint move: rad/s^2; linear move: m/s^2",
            "blend_m": "m",
            "tcp": "arm base frame: position m, quaternion xyzw",
            "base": "world frame: x m, y m, theta rad",
        },
        "steps": [{k: v for k, v in row.items() if v != ""} for row in step_rows(program)],
    }
    return json.dumps(doc, indent=2) + "\n"
