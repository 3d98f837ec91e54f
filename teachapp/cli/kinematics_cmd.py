"""Kinematics commands: ``singularity``, ``singularity-surface``, ``models``, ``urdf``.

Example::

    teachapp singularity --model ur10 --q 0,-1.57,1.57,0,1.57,0 --json
    teachapp singularity-surface --out figure1.png
    teachapp models
    teachapp urdf --model ur10 --out robot.urdf

``singularity`` is a contract scripts depend on (see ``docs/kinematics.md``): joint angles in
radians in the arm base frame Σ_M; with ``--json`` one JSON object with ``det_j``, ``elbow``,
``wrist``, ``shoulder``, ``manipulability``, ``sigma_min``, ``nearest``, ``p56``, ``flange``
(metres, Σ_M; the Jacobian numbers are those of the flange-point geometric Jacobian, linear rows
first).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import typer

from teachapp.errors import InvalidInputError
from teachapp.kinematics.arm_models import (
    ARM_MODELS,
    DEFAULT_MODEL,
    MODEL_NAMES,
    ArmModel,
    get_arm_model,
)
from teachapp.kinematics.singularity import singularity_report

_MODEL_HELP = f"Arm model: {', '.join(MODEL_NAMES)}, or a .toml/.json model file."


def parse_joint_angles(text: str) -> np.ndarray:
    """``"Q1,Q2,Q3,Q4,Q5,Q6"`` → six finite angles [rad]; InvalidInputError otherwise."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 6:
        raise InvalidInputError(
            f"--q needs 6 comma-separated joint angles in radians (Q1,...,Q6), got {len(parts)}:"
            f" {text!r}"
        )
    values = []
    for k, part in enumerate(parts, start=1):
        try:
            value = float(part)
        except ValueError:
            raise InvalidInputError(
                f"--q: joint {k} is not a number: {part!r} (give radians, e.g. -1.57)"
            ) from None
        if not math.isfinite(value):
            raise InvalidInputError(
                f"--q: joint {k} must be a finite number of radians, not {part}"
            )
        values.append(value)
    return np.array(values)


def check_joint_range(arm: ArmModel, q_rad: np.ndarray) -> None:
    """InvalidInputError naming the first angle outside the model's joint range [rad]."""
    for k, (q, lo, hi) in enumerate(zip(q_rad, arm.q_min_rad, arm.q_max_rad, strict=True), 1):
        if not lo <= q <= hi:
            raise InvalidInputError(
                f"--q: joint {k} = {q:g} rad is outside {arm.name}'s range [{lo:.4f}, {hi:.4f}]"
            )


def _fmt(v: float) -> str:
    return f"{v: .6g}"


def register(app: typer.Typer) -> None:
    """Add ``singularity``, ``singularity-surface``, ``models`` and ``urdf`` to ``app``."""

    @app.command("singularity")
    def singularity(
        q: str = typer.Option(
            ...,
            "--q",
            help="Joint angles q1..q6 in radians, comma-separated (UR convention, Σ_M).",
            metavar="Q1,Q2,Q3,Q4,Q5,Q6",
        ),
        model: str = typer.Option(DEFAULT_MODEL, "--model", help=_MODEL_HELP, metavar="NAME|FILE"),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    ) -> None:
        """How close the arm is to each singularity (elbow, wrist, shoulder) at joint angles q.

        Example: teachapp singularity --model ur10 --q 0,-1.57,1.57,0,1.57,0 --json
        """
        angles = parse_joint_angles(q)
        arm = get_arm_model(model)
        check_joint_range(arm, angles)
        report = singularity_report(arm, angles)
        if as_json:
            out = {"model": arm.name, "q": angles.tolist(), **report.as_dict()}
            typer.echo(json.dumps(out))
            return
        rows = [
            ("model", arm.name, ""),
            ("q", ", ".join(f"{v:.4f}" for v in angles), "rad"),
            ("elbow |sin q3|", _fmt(report.elbow), "-"),
            ("wrist |sin q5|", _fmt(report.wrist), "-"),
            ("shoulder S", _fmt(report.shoulder), "m"),
            ("det J", _fmt(report.det_j), "m^3"),
            ("manipulability", _fmt(report.manipulability), "m^3"),
            ("sigma_min", _fmt(report.sigma_min), "mixed (m, 1)"),
            ("nearest", report.nearest, ""),
            ("P56 (Σ_M)", ", ".join(f"{v:.4f}" for v in report.p56_m), "m"),
            ("flange (Σ_M)", ", ".join(f"{v:.4f}" for v in report.flange_m), "m"),
        ]
        width = max(len(r[0]) for r in rows)
        for label, value, unit in rows:
            typer.echo(f"{label:<{width}}  {value}  {unit}".rstrip())

    @app.command("singularity-surface")
    def singularity_surface(
        out: Path = typer.Option(..., "--out", help="PNG file to write.", metavar="FILE.png"),
        model: str = typer.Option(DEFAULT_MODEL, "--model", help=_MODEL_HELP, metavar="NAME|FILE"),
        v_max: float = typer.Option(3.0, "--v-max", help="Axis bound of v = tan(q/2)."),
        samples: int = typer.Option(241, "--samples", help="Grid points per axis (10..2000)."),
    ) -> None:
        """Draw the paper's Figure 1: the shoulder-singularity surface S = 0 in (v2, v3, v4).

        Example: teachapp singularity-surface --out figure1.png
        """
        from teachapp.kinematics.surface import check_figure_args, draw_singularity_surface

        arm = get_arm_model(model)
        check_figure_args(out, v_max, samples)
        typer.echo(f"drawing S = 0 for {arm.name} on a {samples}×{samples} grid …")
        path = draw_singularity_surface(arm, out, v_max=v_max, samples=samples)
        typer.echo(f"wrote {path}")

    @app.command("models")
    def models(
        as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    ) -> None:
        """List the named arm models with their DH numbers [m] and speed limits [°/s].

        Example: teachapp models --json
        """
        if as_json:
            typer.echo(json.dumps({n: m.model_dump(mode="json") for n, m in ARM_MODELS.items()}))
            return
        head = ("model", "d1", "a2", "a3", "d4", "d5", "d6", "speed limits [deg/s]")
        typer.echo(f"{head[0]:<13}" + "".join(f"{h:>10}" for h in head[1:7]) + f"  {head[7]}")
        for name, arm in ARM_MODELS.items():
            dh = "".join(f"{v:>10.6g}" for v in arm.dh_summary().values())
            speeds = "/".join(f"{math.degrees(v):.0f}" for v in arm.qd_max_rad_s)
            default = " (default)" if name == DEFAULT_MODEL else ""
            typer.echo(f"{name:<13}{dh}  {speeds}{default}")

    @app.command("urdf")
    def urdf(
        out: Path = typer.Option(..., "--out", help="URDF file to write.", metavar="FILE.urdf"),
        model: str = typer.Option(DEFAULT_MODEL, "--model", help=_MODEL_HELP, metavar="NAME|FILE"),
        package_uris: bool = typer.Option(
            False,
            "--package-uris",
            help="package://example-robot-data/... mesh URIs instead of file:// (portable).",
        ),
    ) -> None:
        """Write the whole robot (base, arm with UR meshes on our DH frames) as URDF.

        Example: teachapp urdf --model ur10 --out robot.urdf
        """
        from teachapp.kinematics.mobile_manipulator import RobotDescription
        from teachapp.kinematics.visual import robot_urdf

        desc = RobotDescription(arm=get_arm_model(model))
        if out.suffix.lower() != ".urdf":
            raise InvalidInputError(f"give a file name ending in .urdf, not {out}")
        if not out.parent.is_dir():
            raise InvalidInputError(f"directory {out.parent} does not exist")
        text = robot_urdf(desc, mesh_uri="package" if package_uris else "file")
        try:
            out.write_text(text, encoding="utf-8")
        except OSError as exc:
            raise InvalidInputError(f"cannot write {out}: {exc.strerror}") from exc
        typer.echo(f"wrote {out} ({desc.arm.name}, root link 'base')")
