"""Arm models of the Universal Robots family: DH tables, joint limits and joint names.

Standard DH (``CONTROL_SPEC.md`` §2), one transform per joint::

    T_{i-1,i} = Rz(q_i) · Tz(d_i) · Tx(a_i) · Rx(α_i),   α = (π/2, 0, 0, π/2, −π/2, 0)

Universal Robots' own sign convention (``a2``, ``a3`` negative), so the joint angles a UR reports
are the ``q`` of the model. ``chimera-ur10`` (the paper's Table 1) is the default model.

A custom model comes from a TOML or JSON file with the fields of :class:`ArmModel`, or the six
UR-family numbers ``d1, a2, a3, d4, d5, d6`` instead of ``d_m``/``a_m`` (see
:func:`load_arm_model`). Every model must have the UR-family structure (α as above,
a1 = a4 = a5 = a6 = 0, d2 = d3 = 0): the closed-form singularity analysis depends on it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from teachapp.errors import ModelError

UR_JOINT_NAMES: tuple[str, str, str, str, str, str] = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
UR_ALPHA_RAD: tuple[float, ...] = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)

Vec6 = Annotated[tuple[float, ...], Field(min_length=6, max_length=6)]

DEFAULT_MODEL = "chimera-ur10"


class ArmModel(BaseModel):
    """A six-joint UR-family arm: DH table, limits and names. Immutable and validated."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field(description="Model name, e.g. 'ur10' or 'chimera-ur10'.")
    d_m: Vec6 = Field(description="DH offsets d1..d6 along z_{i-1} [m].")
    a_m: Vec6 = Field(description="DH lengths a1..a6 along x_i [m]; UR convention: a2, a3 < 0.")
    alpha_rad: Vec6 = Field(default=UR_ALPHA_RAD, description="DH twists α1..α6 about x_i [rad].")
    q_min_rad: Vec6 = Field(default=(-2 * math.pi,) * 6, description="Joint lower limits [rad].")
    q_max_rad: Vec6 = Field(default=(2 * math.pi,) * 6, description="Joint upper limits [rad].")
    qd_max_rad_s: Vec6 = Field(description="Joint speed limits [rad/s] (protective stop above).")
    joint_names: tuple[str, str, str, str, str, str] = Field(
        default=UR_JOINT_NAMES, description="Joint names, UR's by default."
    )

    @model_validator(mode="after")
    def _check(self) -> ArmModel:
        values = [*self.d_m, *self.a_m, *self.alpha_rad, *self.q_min_rad, *self.q_max_rad]
        if not all(math.isfinite(v) for v in [*values, *self.qd_max_rad_s]):
            raise ValueError("every DH parameter and limit must be a finite number")
        if any(lo >= hi for lo, hi in zip(self.q_min_rad, self.q_max_rad, strict=True)):
            raise ValueError("q_min_rad must be below q_max_rad for every joint")
        if any(v <= 0 for v in self.qd_max_rad_s):
            raise ValueError("qd_max_rad_s must be positive for every joint")
        if len(set(self.joint_names)) != 6:
            raise ValueError("joint_names must be six distinct names")
        if not self.is_ur_family():
            raise ValueError(
                "not a UR-family arm: teachapp needs alpha_rad = (pi/2, 0, 0, pi/2, -pi/2, 0), "
                "a1 = a4 = a5 = a6 = 0 and d2 = d3 = 0 (give d1, a2, a3, d4, d5, d6)"
            )
        if self.a2 == 0.0 or self.a3 == 0.0:
            raise ValueError("a2 and a3 must be non-zero (UR convention: negative) [m]")
        return self

    # Named accessors for the UR-family parameters used in closed forms.
    @property
    def d1(self) -> float:
        return self.d_m[0]

    @property
    def a2(self) -> float:
        return self.a_m[1]

    @property
    def a3(self) -> float:
        return self.a_m[2]

    @property
    def d4(self) -> float:
        return self.d_m[3]

    @property
    def d5(self) -> float:
        return self.d_m[4]

    @property
    def d6(self) -> float:
        return self.d_m[5]

    def is_ur_family(self) -> bool:
        """True when the closed-form singularity factorisation (§2.2) applies (always, once
        validated: the validator refuses anything else)."""
        return (
            all(abs(x - y) < 1e-12 for x, y in zip(self.alpha_rad, UR_ALPHA_RAD, strict=True))
            and self.a_m[0] == 0.0
            and self.a_m[3] == 0.0
            and self.a_m[4] == 0.0
            and self.a_m[5] == 0.0
            and self.d_m[1] == 0.0
            and self.d_m[2] == 0.0
        )

    def dh_summary(self) -> dict[str, float]:
        """The six numbers that make a UR-family arm: d1, a2, a3, d4, d5, d6 [m]."""
        return {
            "d1": self.d1,
            "a2": self.a2,
            "a3": self.a3,
            "d4": self.d4,
            "d5": self.d5,
            "d6": self.d6,
        }


def _deg(*values: float) -> tuple[float, ...]:
    return tuple(math.radians(v) for v in values)


# Joint speed limits from the UR manuals [°/s]: CB3 UR10 120/120/180/180/180/180,
# CB3 UR5 180 everywhere, CB3 UR3 180/180/180/360/360/360; e-series alike (UR10e/UR16e 120 on 1–2).
_SPEED_UR10 = _deg(120, 120, 180, 180, 180, 180)
_SPEED_UR5 = _deg(180, 180, 180, 180, 180, 180)
_SPEED_UR3 = _deg(180, 180, 180, 360, 360, 360)

# (d1, a2, a3, d4, d5, d6) [m] — CONTROL_SPEC.md §2.
_DH_TABLE: dict[str, tuple[tuple[float, float, float, float, float, float], tuple[float, ...]]] = {
    "ur3": ((0.1519, -0.24365, -0.21325, 0.11235, 0.08535, 0.0819), _SPEED_UR3),
    "ur5": ((0.089159, -0.425, -0.39225, 0.10915, 0.09465, 0.0823), _SPEED_UR5),
    "ur10": ((0.1273, -0.612, -0.5723, 0.163941, 0.1157, 0.0922), _SPEED_UR10),
    "ur3e": ((0.15185, -0.24355, -0.2132, 0.13105, 0.08535, 0.0921), _SPEED_UR3),
    "ur5e": ((0.1625, -0.425, -0.3922, 0.1333, 0.0997, 0.0996), _SPEED_UR5),
    "ur10e": ((0.1807, -0.6127, -0.57155, 0.17415, 0.11985, 0.11655), _SPEED_UR10),
    "ur16e": ((0.1807, -0.4784, -0.36, 0.17415, 0.11985, 0.11655), _SPEED_UR10),
    "chimera-ur10": ((0.118, -0.6127, -0.5716, 0.163941, 0.1157, 0.0922), _SPEED_UR10),
}

MODEL_NAMES: tuple[str, ...] = tuple(_DH_TABLE)


def _build(name: str) -> ArmModel:
    (d1, a2, a3, d4, d5, d6), speed = _DH_TABLE[name]
    return ArmModel(
        name=name,
        d_m=(d1, 0.0, 0.0, d4, d5, d6),
        a_m=(0.0, a2, a3, 0.0, 0.0, 0.0),
        qd_max_rad_s=speed,
    )


ARM_MODELS: dict[str, ArmModel] = {name: _build(name) for name in _DH_TABLE}


def get_arm_model(name_or_path: str) -> ArmModel:
    """A named model (``ur10``, ``chimera-ur10``, …) or a model file (``.toml`` / ``.json``)."""
    if name_or_path in ARM_MODELS:
        return ARM_MODELS[name_or_path]
    path = Path(name_or_path)
    if path.suffix.lower() in (".toml", ".json"):
        return load_arm_model(path)
    raise ModelError(
        f"unknown model {name_or_path!r}; valid: {', '.join(MODEL_NAMES)} or a .toml/.json file"
    )


def load_arm_model(path: Path) -> ArmModel:
    """Load a custom arm model from a TOML or JSON file with the fields of :class:`ArmModel`.

    Example TOML (``d_m = [...]`` and ``a_m = [...]`` may replace the six numbers)::

        name = "my-ur10"
        d1 = 0.118
        a2 = -0.6127
        a3 = -0.5716
        d4 = 0.163941
        d5 = 0.1157
        d6 = 0.0922
        qd_max_rad_s = [2.094, 2.094, 3.142, 3.142, 3.142, 3.142]

    Raises :class:`~teachapp.errors.ModelError` naming the file, the field and what is valid.
    """
    import json  # the parsers load with a model file only, not with every start
    import tomllib

    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"cannot read model file {path}: {exc}") from exc
    try:
        raw = tomllib.loads(text) if path.suffix.lower() == ".toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        kind = path.suffix[1:].upper()
        raise ModelError(f"model file {path} is not valid {kind}: {exc}") from exc
    if not isinstance(raw, dict):
        raise ModelError(f"model file {path} must hold a table/object of ArmModel fields")
    raw = _expand_dh_shorthand(raw, path)
    try:
        return ArmModel.model_validate(raw)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "model"
        raise ModelError(f"model file {path}: {where}: {first['msg']}") from exc


_SHORTHAND = ("d1", "a2", "a3", "d4", "d5", "d6")


def _expand_dh_shorthand(raw: dict[str, object], path: Path) -> dict[str, object]:
    """``d1, a2, a3, d4, d5, d6`` → ``d_m``, ``a_m`` (all six or none, not with d_m/a_m)."""
    given = [k for k in _SHORTHAND if k in raw]
    if not given:
        return raw
    missing = [k for k in _SHORTHAND if k not in raw]
    if missing:
        raise ModelError(f"model file {path}: missing {', '.join(missing)} (give all six)")
    if "d_m" in raw or "a_m" in raw:
        raise ModelError(f"model file {path}: give either d1..d6 or d_m/a_m, not both")
    values = {}
    for k in _SHORTHAND:
        v = raw[k]
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ModelError(f"model file {path}: {k} must be a number in metres, not {v!r}")
        values[k] = float(v)
    rest = {k: v for k, v in raw.items() if k not in _SHORTHAND}
    rest["d_m"] = [values["d1"], 0.0, 0.0, values["d4"], values["d5"], values["d6"]]
    rest["a_m"] = [0.0, values["a2"], values["a3"], 0.0, 0.0, 0.0]
    return rest
