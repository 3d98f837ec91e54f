"""Parameters of the safety supervisor (sensor validation, bias, limits), with their units.

The defaults are those of the safety issue (``docs/safety.md``): a 500 N / 50 N·m sensor range,
stale after 3 ticks, 0.2 s of valid data before control resumes, a 2 N / 0.2 N·m dead band,
0.5 m/s and 0.5 rad/s for the base, the TCP at 0.25 m/s and 1 rad/s in the world frame (arm
and base together; 0.25 m/s is ISO 10218-1's reduced speed), joint speeds at 90 % of the UR's
own limits (so that the UR's protective stop stays the last line) and joint accelerations
suited to hand guiding.

Example::

    config = SafetyConfig(joint_speed_fraction=0.8)
    config = load_safety_config(Path("safety.toml"))
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from teachapp.errors import InvalidInputError

_Positive = Annotated[float, Field(gt=0.0)]
PositiveVec6 = tuple[_Positive, _Positive, _Positive, _Positive, _Positive, _Positive]
"""Six positive values, one per arm joint."""


class SafetyConfig(BaseModel):
    """Everything the :class:`teachapp.safety.supervisor.SafetySupervisor` needs to know.

    Immutable, validated (no NaN, no infinity, signs checked), JSON-serialisable so it can be
    written into a recording beside the controller parameters.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    # --- force-torque sensor --------------------------------------------------------------
    force_range_n: float = Field(
        default=500.0,
        gt=0.0,
        description="Sensor range per force axis [N]; a reading beyond it is a fault.",
    )
    torque_range_nm: float = Field(
        default=50.0,
        gt=0.0,
        description="Sensor range per torque axis [N·m]; a reading beyond it is a fault.",
    )
    stale_ticks: int = Field(
        default=3,
        ge=1,
        description=(
            "Stale data: the FT sample sequence number (or the robot clock) unchanged for more "
            "than this many consecutive ticks is a fault [ticks]."
        ),
    )
    settle_s: float = Field(
        default=0.2,
        ge=0.0,
        description="Valid data needed after a fault before control resumes [s].",
    )
    dead_band_force_n: float = Field(
        default=2.0,
        ge=0.0,
        description="Force dead band on |f| after bias removal (shrinks |f| by this) [N].",
    )
    dead_band_torque_nm: float = Field(
        default=0.2,
        ge=0.0,
        description="Torque dead band on |τ| after bias removal (shrinks |τ| by this) [N·m].",
    )
    # --- arm limits -----------------------------------------------------------------------
    joint_speed_fraction: float = Field(
        default=0.9,
        gt=0.0,
        le=1.0,
        description=(
            "Commanded joint speeds stay below this fraction of the arm model's qd_max_rad_s, "
            "so the robot's own protective stop stays the last line [-]."
        ),
    )
    joint_accel_max_rad_s2: PositiveVec6 = Field(
        default=(40.0, 40.0, 40.0, 40.0, 40.0, 40.0),
        description=(
            "Joint acceleration limits q̈1..q̈6 of the command [rad/s²] (the whole command is "
            "rate-limited together, direction kept)."
        ),
    )
    joint_position_margin_rad: float = Field(
        default=0.05,
        ge=0.0,
        description="Commands keep q inside [q_min + margin, q_max − margin] [rad].",
    )
    # --- singularity keep-outs (the supervisor's last line; the guards act first) -----------
    elbow_keepout_rad: float = Field(
        default=0.05,
        ge=0.0,
        lt=1.5,
        description=(
            "Commands brake so that q3 stays this far from 0 and ±π (elbow) [rad]; 0: off."
        ),
    )
    wrist_keepout_rad: float = Field(
        default=0.05,
        ge=0.0,
        lt=1.5,
        description="Commands brake so that q5 stays this far from 0 and ±π (wrist) [rad]; 0: off.",
    )
    shoulder_keepout_m: float = Field(
        default=0.01,
        ge=0.0,
        description="Commands brake so that |S| stays ≥ this (shoulder singularity) [m]; 0: off.",
    )
    shoulder_accel_m_s2: float = Field(
        default=2.0,
        gt=0.0,
        description="Deceleration of S used to brake before the shoulder keep-out [m/s²].",
    )
    # --- TCP speed (arm and base together, in Σ_W) ----------------------------------------
    tcp_speed_max_m_s: float = Field(
        default=0.25,
        gt=0.0,
        description=(
            "Speed of the TCP in the world frame, arm and base together [m/s]; 0.25 m/s is the "
            "reduced speed of ISO 10218-1 for manual modes (hand guiding). Not a safety-rated "
            "function: set the robot's own tool speed limit too (docs/hardware.md)."
        ),
    )
    tcp_angular_speed_max_rad_s: float = Field(
        default=1.0,
        gt=0.0,
        description="Angular speed of the tool in the world frame, arm and base together [rad/s].",
    )
    # --- base limits ----------------------------------------------------------------------
    base_speed_max_m_s: float = Field(
        default=0.5, gt=0.0, description="Base forward speed limit |ẋ| [m/s]."
    )
    base_turn_rate_max_rad_s: float = Field(
        default=0.5, gt=0.0, description="Base turn rate limit |θ̇| [rad/s]."
    )
    base_accel_max_m_s2: float = Field(
        default=1.0, gt=0.0, description="Base forward acceleration limit |ẍ| [m/s²]."
    )
    base_turn_accel_max_rad_s2: float = Field(
        default=1.0, gt=0.0, description="Base turn acceleration limit |θ̈| [rad/s²]."
    )


def load_safety_config(path: Path) -> SafetyConfig:
    """A :class:`SafetyConfig` from a TOML or JSON file of its fields (missing ones: defaults)."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInputError(f"cannot read safety config {path}: {exc}") from exc
    try:
        raw = tomllib.loads(text) if path.suffix.lower() == ".toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise InvalidInputError(f"safety config {path} is not valid TOML/JSON: {exc}") from exc
    if not isinstance(raw, dict):
        raise InvalidInputError(f"safety config {path} must hold a table of SafetyConfig fields")
    try:
        return SafetyConfig.model_validate(raw)
    except ValidationError as exc:
        raise InvalidInputError(f"safety config {path}: {_first_error(exc)}") from exc


def _first_error(exc: ValidationError) -> str:
    first = exc.errors()[0]
    where = ".".join(str(p) for p in first["loc"]) or "config"
    return f"{where}: {first['msg']}"
