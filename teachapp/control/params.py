"""Parameters of the hand-guidance controller (paper Table 1, ``CONTROL_SPEC.md`` §3.9).

Usage::

    from teachapp.control.params import ControllerParams, ControllerGains, load_params

    params = ControllerParams()                       # Table 1 defaults, every guard on
    params = ControllerParams(elbow_guard=False)      # Fig. 8b
    params = ControllerParams(shoulder_guard=True)    # teachapp extension (not in the paper)
    params = ControllerParams(fixed_base=True)        # a UR on a table: no base, no zones
    params = load_params(Path("my_params.toml"))      # `--params FILE`
    text = params.model_dump_json()                   # into every recording
    gains = ControllerGains.from_params(params, desc) # plain floats for the 500 Hz step

A TOML file holds any subset of the fields of :class:`ControllerParams`, at the top level or
under a ``[controller]`` table::

    k_pull_n_m = 200.0
    elbow_guard = false
    damping_linear_n_s_m = [40.0, 40.0, 40.0]

The anchor point AP of Table 1 is not a controller parameter here: it is where the arm is
mounted, :attr:`teachapp.kinematics.mobile_manipulator.MountConfig.anchor_base_m` (default
(−0.28, 0, 0.6) m), and :class:`ControllerGains` takes it from the robot description.

The control step never touches pydantic: :class:`ControllerGains` is a frozen plain structure of
floats built once from the validated parameters.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from teachapp.control.barrier import SHOULDER_GAIN_N_M, SHOULDER_THRESHOLD_M
from teachapp.errors import InvalidInputError
from teachapp.kinematics.mobile_manipulator import RobotDescription

Vec3 = tuple[float, float, float]

R_INNER_DEFAULT_M = 0.48
"""Radius r_i of the inner circle, paper Table 1 [m]: the default of ``r_inner_m``."""
R_OUTER_DEFAULT_M = 0.8
"""Radius r_o of the outer circle, paper Table 1 [m]: the default of ``r_outer_m``."""

GuardProfileName = Literal["linear", "barrier"]
"""Shape of the guards' virtual springs: ``"linear"`` is the paper's (Eq. 11, 13), ``"barrier"``
stiffens without bound near the singularity (:func:`teachapp.control.barrier.barrier_profile`)."""

JointRateSolver = Literal["inverse", "dls"]
"""q̇ from the EE twist: ``"inverse"`` (the paper, q̇ = J⁻¹ ẋ) or damped least squares."""


class ControllerParams(BaseModel):
    """Every number of the hand-guidance controller, validated, with units.

    Defaults are the paper's Table 1. The wrist band is given for q5 ∈ (−π, 0); it is mirrored to
    [−t5,hi, −t5,lo] for q5 ∈ (0, π) (§3.7).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    # Zones (§3.1).
    r_inner_m: float = Field(
        R_INNER_DEFAULT_M, gt=0.0, description="Radius r_i of the inner circle [m]."
    )
    r_outer_m: float = Field(
        R_OUTER_DEFAULT_M, gt=0.0, description="Radius r_o of the outer circle [m]."
    )
    # Admittance (Eq. 6).
    damping_linear_n_s_m: Vec3 = Field(
        (40.0, 40.0, 40.0), description="Translational EE damping B_v, diagonal [N·s/m]."
    )
    damping_angular_nm_s_rad: Vec3 = Field(
        (2.0, 2.0, 2.0), description="Rotational EE damping B_ω, diagonal [N·m·s/rad]."
    )
    damping_base: Vec3 = Field(
        (50.0, 1.0, 7.0),
        description=(
            "Base damping B_mir = diag(b_x [N·s/m], b_y [unused: ẏ = 0], b_θ [N·m·s/rad])."
        ),
    )
    # Virtual springs (Eq. 10).
    k_pull_n_m: float = Field(140.0, ge=0.0, description="Spring stiffness in Pull-Mode [N/m].")
    k_push_n_m: float = Field(300.0, ge=0.0, description="Spring stiffness in Push-Mode [N/m].")
    # Elbow guard (Eq. 11-12, §3.6).
    elbow_guard: bool = Field(True, description="Elbow singularity guard on (Fig. 8a) or off.")
    k_elbow_n_rad: float = Field(30.0, ge=0.0, description="Elbow guard gain k3 [N/rad].")
    t_elbow_rad: float = Field(
        1.2, gt=0.0, lt=math.pi, description="Elbow guard margin t3: active when |q3| < t3 [rad]."
    )
    # Wrist guard (Eq. 13-21, §3.7).
    wrist_guard: bool = Field(True, description="Wrist singularity guard on (Fig. 10a) or off.")
    k_wrist_nm_rad: float = Field(1.0, ge=0.0, description="Wrist guard gain k5 [N·m/rad].")
    t_wrist_lo_rad: float = Field(
        -2.45, description="Lower edge t5,lo of the free band of q5 ∈ (−π, 0) [rad]."
    )
    t_wrist_hi_rad: float = Field(
        -0.6, description="Upper edge t5,hi of the free band of q5 ∈ (−π, 0) [rad]."
    )
    # Shoulder guard (teachapp extension, not in the paper; teachapp.control.barrier).
    shoulder_guard: bool = Field(
        False,
        description="Shoulder singularity guard on S (not in the paper; off by default).",
    )
    t_shoulder_m: float = Field(
        SHOULDER_THRESHOLD_M,
        gt=0.0,
        description="Shoulder guard threshold t_S: active when |S| < t_S [m].",
    )
    k_shoulder_n_m: float = Field(
        SHOULDER_GAIN_N_M, ge=0.0, description="Shoulder guard gain k_S [N/m]."
    )
    guard_profile: GuardProfileName = Field(
        "linear", description="Guard spring shape: 'linear' (paper Eq. 11, 13) or 'barrier'."
    )
    # Rotation compensation (Eq. 8, §3.4).
    rotation_compensation: bool = Field(
        True, description="Subtract the EE velocity caused by the base's rotation (Eq. 8)."
    )
    orientation_compensation: bool = Field(
        False,
        description="Also subtract θ̇ about z from the EE angular velocity (not in the paper).",
    )
    # Joint rates (§3.2).
    joint_rate_solver: JointRateSolver = Field(
        "inverse", description="'inverse' (q̇ = J⁻¹ ẋ, the paper) or 'dls' (damped least squares)."
    )
    dls_damping: float = Field(
        0.01, gt=0.0, description="Damping λ of the DLS inverse Jᵀ (J Jᵀ + λ² I)⁻¹ [m]."
    )
    # Fixed base (teachapp extension: an arm without a mobile base, e.g. a UR on a table).
    fixed_base: bool = Field(
        False,
        description=(
            "No mobile base: UR-Mode everywhere (zones and springs off, base command zero); "
            "the arm admittance and every guard unchanged."
        ),
    )

    @model_validator(mode="after")
    def _check(self) -> ControllerParams:
        numbers = [
            self.r_inner_m,
            self.r_outer_m,
            *self.damping_linear_n_s_m,
            *self.damping_angular_nm_s_rad,
            *self.damping_base,
            self.k_pull_n_m,
            self.k_push_n_m,
            self.k_elbow_n_rad,
            self.t_elbow_rad,
            self.k_wrist_nm_rad,
            self.t_wrist_lo_rad,
            self.t_wrist_hi_rad,
            self.t_shoulder_m,
            self.k_shoulder_n_m,
            self.dls_damping,
        ]
        if not all(math.isfinite(v) for v in numbers):
            raise ValueError("every parameter must be a finite number")
        if self.r_inner_m >= self.r_outer_m:
            raise ValueError(
                f"r_inner_m ({self.r_inner_m}) must be below r_outer_m ({self.r_outer_m})"
            )
        for name in ("damping_linear_n_s_m", "damping_angular_nm_s_rad", "damping_base"):
            if any(v <= 0.0 for v in getattr(self, name)):
                raise ValueError(f"{name} must be positive in every element (damping)")
        if not -math.pi < self.t_wrist_lo_rad < self.t_wrist_hi_rad < 0.0:
            raise ValueError(
                "the wrist band must satisfy −π < t_wrist_lo_rad < t_wrist_hi_rad < 0 "
                f"(got {self.t_wrist_lo_rad}, {self.t_wrist_hi_rad})"
            )
        return self


def zone_radii_m(params: Mapping[str, object] | BaseModel | None) -> tuple[float, float]:
    """(r_i, r_o) [m] as a recording's (or any) parameters hold them, Table 1's where they don't.

    ``params`` is the parameters dict read back from a recording (``r_inner_m``, ``r_outer_m``
    keys), a parameters model with those attributes, or None. Both radii come from ``params``
    when both are finite positive numbers with r_i < r_o; otherwise both are the defaults
    (a half-valid pair is not mixed with a default).
    """
    if isinstance(params, Mapping):
        r_i, r_o = params.get("r_inner_m"), params.get("r_outer_m")
    else:
        r_i, r_o = getattr(params, "r_inner_m", None), getattr(params, "r_outer_m", None)
    numbers = all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
        for v in (r_i, r_o)
    )
    if numbers and 0.0 < float(r_i) < float(r_o):  # type: ignore[arg-type]
        return float(r_i), float(r_o)  # type: ignore[arg-type]
    return R_INNER_DEFAULT_M, R_OUTER_DEFAULT_M


def load_params(path: Path) -> ControllerParams:
    """Controller parameters from a TOML (or JSON) file; missing fields keep Table 1 defaults.

    Raises :class:`teachapp.errors.InvalidInputError` with the file, the field and what is valid.
    """
    import json  # the parsers load with a parameter file only, not with every start
    import tomllib

    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInputError(f"cannot read parameter file {path}: {exc}") from exc
    try:
        raw = json.loads(text) if Path(path).suffix.lower() == ".json" else tomllib.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise InvalidInputError(f"parameter file {path} is not valid TOML/JSON: {exc}") from exc
    if not isinstance(raw, dict):
        raise InvalidInputError(f"parameter file {path} must hold a table of parameters")
    if isinstance(raw.get("controller"), dict):
        raw = raw["controller"]
    try:
        return ControllerParams.model_validate(raw)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "parameters"
        valid = ", ".join(ControllerParams.model_fields)
        hint = f" (valid fields: {valid})" if first["type"] == "extra_forbidden" else ""
        raise InvalidInputError(f"parameter file {path}: {where}: {first['msg']}{hint}") from exc


@dataclass(frozen=True, slots=True)
class ControllerGains:
    """The parameters as plain floats, precomputed for the control step (no pydantic inside).

    Inverse dampings are stored so the step multiplies instead of dividing.
    """

    r_inner_m: float
    r_outer_m: float
    inv_b_v: tuple[float, float, float]
    """1 / B_v diagonal [m/(N·s)]."""
    inv_b_w: tuple[float, float, float]
    """1 / B_ω diagonal [rad/(N·m·s)]."""
    b_v: tuple[float, float, float]
    b_w: tuple[float, float, float]
    inv_b_base_x: float
    """1 / b_x [m/(N·s)]."""
    inv_b_base_theta: float
    """1 / b_θ [rad/(N·m·s)]."""
    k_pull_n_m: float
    k_push_n_m: float
    elbow_guard: bool
    k_elbow_n_rad: float
    t_elbow_rad: float
    wrist_guard: bool
    k_wrist_nm_rad: float
    t_wrist_lo_rad: float
    t_wrist_hi_rad: float
    shoulder_guard: bool
    t_shoulder_m: float
    """Shoulder guard threshold t_S on |S| [m]."""
    k_shoulder_n_m: float
    """Shoulder guard gain k_S [N/m]."""
    guard_profile: str
    rotation_compensation: bool
    orientation_compensation: bool
    use_dls: bool
    dls_damping_sq: float
    """λ² of the DLS inverse [m²]."""
    anchor_x_m: float
    """AP_x, x of the arm base O_M in Σ_B [m] (the trailer hitch, p_x of Eq. 7)."""
    anchor_y_m: float
    """AP_y [m] (0 on CHIMERA)."""
    det_j_closed_form: bool
    """True when det J = a2·a3·sin q3·sin q5·S applies (UR family)."""
    a2_m: float
    a3_m: float
    fixed_base: bool
    """No mobile base: the zone is UR-Mode wherever the EE is (no spring, F_mir = τ_mir = 0)."""

    @staticmethod
    def from_params(params: ControllerParams, desc: RobotDescription) -> ControllerGains:
        """Pull the validated parameters and the mount (AP) into plain floats, once."""
        bv = params.damping_linear_n_s_m
        bw = params.damping_angular_nm_s_rad
        ap = desc.mount.anchor_base_m
        return ControllerGains(
            r_inner_m=float(params.r_inner_m),
            r_outer_m=float(params.r_outer_m),
            inv_b_v=(1.0 / bv[0], 1.0 / bv[1], 1.0 / bv[2]),
            inv_b_w=(1.0 / bw[0], 1.0 / bw[1], 1.0 / bw[2]),
            b_v=(float(bv[0]), float(bv[1]), float(bv[2])),
            b_w=(float(bw[0]), float(bw[1]), float(bw[2])),
            inv_b_base_x=1.0 / params.damping_base[0],
            inv_b_base_theta=1.0 / params.damping_base[2],
            k_pull_n_m=float(params.k_pull_n_m),
            k_push_n_m=float(params.k_push_n_m),
            elbow_guard=bool(params.elbow_guard),
            k_elbow_n_rad=float(params.k_elbow_n_rad),
            t_elbow_rad=float(params.t_elbow_rad),
            wrist_guard=bool(params.wrist_guard),
            k_wrist_nm_rad=float(params.k_wrist_nm_rad),
            t_wrist_lo_rad=float(params.t_wrist_lo_rad),
            t_wrist_hi_rad=float(params.t_wrist_hi_rad),
            shoulder_guard=bool(params.shoulder_guard),
            t_shoulder_m=float(params.t_shoulder_m),
            k_shoulder_n_m=float(params.k_shoulder_n_m),
            guard_profile=str(params.guard_profile),
            rotation_compensation=bool(params.rotation_compensation),
            orientation_compensation=bool(params.orientation_compensation),
            use_dls=params.joint_rate_solver == "dls",
            dls_damping_sq=float(params.dls_damping) ** 2,
            anchor_x_m=float(ap[0]),
            anchor_y_m=float(ap[1]),
            det_j_closed_form=desc.arm.is_ur_family(),
            a2_m=float(desc.arm.a2),
            a3_m=float(desc.arm.a3),
            fixed_base=bool(params.fixed_base),
        )
