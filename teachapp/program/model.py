"""The task program: a versioned, editable document of steps beside the recording.

A demonstration is recorded as it happened (``NAME.mcap``, never edited); its *program*
(``NAME.program.json``) is what a worker edits and runs::

    Program(schema_version=1, name, robot, tcp, payload_kg, part_mass_kg, gripper, steps=[
        MoveStep(kind="move", q_rad, tcp_pose, base_pose_world, motion, speed, acceleration,
                 blend_m),
        GripperStep(kind="gripper", action="close" | "open"),
        WaitStep(kind="wait", seconds),
        SetOutputStep(kind="set_output", target="tool" | "cabinet", index, value),
        ...])

Units and frames: joint targets in UR order and sign [rad]; the TCP pose in the arm base frame
Σ_M (position [m], quaternion ``xyzw``), as the robot reported it when taught
(``source="robot"``) or computed from teachapp's model (``source="model"``); the base pose in
the world frame Σ_W (x [m], y [m], θ [rad]). A joint move's ``speed``/``acceleration`` are the
leading joint's [rad/s] / [rad/s²] (UR ``movej``'s ``v``/``a``); a linear move's are the TCP's
[m/s] / [m/s²] (``movel``'s). ``blend_m`` is UR's ``r`` [m].

The JSON schema is :func:`program_json_schema` (published in ``docs/programs.md``). A file with
a newer ``schema_version`` than this teachapp knows, an unknown step kind, an unknown field or a
non-finite number is refused (:class:`InvalidInputError`, one line).

Validation (:mod:`teachapp.program.validate`) returns typed per-step findings; this module
holds only the document, its load/save and the small helpers the executor, the exporter and the
page share (:func:`effective_blend_m`, :func:`move_indices`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from teachapp.errors import InvalidInputError
from teachapp.kinematics.mobile_manipulator import RobotDescription

SCHEMA_VERSION = 1
"""The newest program schema this teachapp reads and writes."""
PROGRAM_SUFFIX = ".program.json"

Vec3 = Annotated[tuple[float, float, float], Field()]
Vec4 = Annotated[tuple[float, float, float, float], Field()]
Vec6 = Annotated[tuple[float, float, float, float, float, float], Field()]

_CONFIG = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

DEFAULT_JOINT_SPEED_RAD_S = 1.05  # [rad/s] UR movej default
DEFAULT_JOINT_ACCEL_RAD_S2 = 1.4  # [rad/s²] UR movej default
DEFAULT_LINEAR_SPEED_M_S = 0.25  # [m/s] UR movel default
DEFAULT_LINEAR_ACCEL_M_S2 = 1.2  # [m/s²] UR movel default
DEFAULT_GRIPPER_SETTLE_S = 0.5  # [s] wait after switching the gripper output
MAX_JOINT_SPEED_RAD_S = 3.2  # [rad/s] above any UR joint's limit
MAX_JOINT_ACCEL_RAD_S2 = 40.0  # [rad/s²]
MAX_LINEAR_SPEED_M_S = 3.0  # [m/s] UR's TCP speed limit range
MAX_LINEAR_ACCEL_M_S2 = 15.0  # [m/s²]
MAX_BLEND_M = 2.0  # [m]


class TcpPose(BaseModel):
    """The TCP pose of a move in the arm base frame Σ_M, and where it came from."""

    model_config = _CONFIG

    position_arm_m: Vec3 = Field(description="TCP position in Σ_M [m].")
    quat_arm_xyzw: Vec4 = Field(description="TCP orientation in Σ_M, unit quaternion (x, y, z, w).")
    source: Literal["robot", "model"] = Field(
        description="'robot': the pose the robot reported when taught; 'model': computed from "
        "teachapp's kinematic model of the joint target (calibration-dependent)."
    )

    @field_validator("quat_arm_xyzw")
    @classmethod
    def _unit(cls, q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        n = math.sqrt(sum(v * v for v in q))
        if not abs(n - 1.0) < 1e-3:
            raise ValueError(f"quat_arm_xyzw must be a unit quaternion (norm {n:.4f})")
        return q


class BasePose(BaseModel):
    """The mobile base pose in the world frame Σ_W."""

    model_config = _CONFIG

    x_m: float = Field(description="x in Σ_W [m].")
    y_m: float = Field(description="y in Σ_W [m].")
    theta_rad: float = Field(description="Heading about +z of Σ_W [rad].")

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x_m, self.y_m, self.theta_rad)


class MoveStep(BaseModel):
    """Move the robot to a taught pose: the base first (if it moved), then the arm."""

    model_config = _CONFIG

    kind: Literal["move"] = "move"
    label: str = Field("", description="The worker's name for the pose.")
    q_rad: Vec6 = Field(description="Joint target q1..q6, UR order and sign [rad].")
    tcp_pose: TcpPose = Field(description="The TCP pose of the target in Σ_M.")
    base_pose_world: BasePose = Field(description="The base pose of the target in Σ_W.")
    motion: Literal["joint", "linear"] = Field(
        "joint",
        description="'joint': a straight line in joint space (movej); 'linear': a straight "
        "line of the TCP in Σ_M with constant-rate orientation (movel).",
    )
    speed: float = Field(
        DEFAULT_JOINT_SPEED_RAD_S,
        gt=0.0,
        description="Joint move: leading joint speed [rad/s]; linear move: TCP speed [m/s].",
    )
    acceleration: float = Field(
        DEFAULT_JOINT_ACCEL_RAD_S2,
        gt=0.0,
        description="Joint move: leading joint acceleration [rad/s²]; linear: TCP [m/s²].",
    )
    blend_m: float = Field(
        0.0, ge=0.0, le=MAX_BLEND_M, description="Blend radius r [m]; 0 = stop at the target."
    )

    def base_tuple(self) -> tuple[float, float, float]:
        return self.base_pose_world.as_tuple()


class GripperStep(BaseModel):
    """Open or close the gripper (the simulated gripper, or a tool digital output on a UR)."""

    model_config = _CONFIG

    kind: Literal["gripper"] = "gripper"
    label: str = ""
    action: Literal["open", "close"]


class WaitStep(BaseModel):
    """Stand still for a time."""

    model_config = _CONFIG

    kind: Literal["wait"] = "wait"
    label: str = ""
    seconds: float = Field(ge=0.0, le=3600.0, description="Time to wait [s].")


class SetOutputStep(BaseModel):
    """Set one digital output of the tool flange or the control cabinet."""

    model_config = _CONFIG

    kind: Literal["set_output"] = "set_output"
    label: str = ""
    target: Literal["tool", "cabinet"]
    index: int = Field(ge=0, le=7, description="Output number (tool: 0–1, cabinet: 0–7).")
    value: bool

    @model_validator(mode="after")
    def _index(self) -> SetOutputStep:
        if self.target == "tool" and self.index > 1:
            raise ValueError(f"a tool output index is 0 or 1, not {self.index}")
        return self


Step = Annotated[MoveStep | GripperStep | WaitStep | SetOutputStep, Field(discriminator="kind")]
"""One step of a program, told apart by its ``kind``."""
ActionStep = GripperStep | WaitStep | SetOutputStep
"""A step that does not move the robot."""


class TcpConfig(BaseModel):
    """The tool centre point on the flange (URScript ``set_tcp(p[x, y, z, rx, ry, rz])``)."""

    model_config = _CONFIG

    offset_flange_m: Vec3 = Field((0.0, 0.0, 0.0), description="TCP in the flange frame [m].")
    rotvec_flange_rad: Vec3 = Field(
        (0.0, 0.0, 0.0), description="TCP orientation in the flange frame, rotation vector [rad]."
    )


class GripperConfig(BaseModel):
    """How the gripper is driven on a UR: one tool digital output, and a settle time."""

    model_config = _CONFIG

    tool_output: int = Field(0, ge=0, le=1, description="Tool digital output that drives it.")
    close_value: bool = Field(True, description="Output value that closes the gripper.")
    settle_s: float = Field(
        DEFAULT_GRIPPER_SETTLE_S, ge=0.0, le=10.0, description="Wait after switching [s]."
    )
    close_script: str = Field(
        "",
        description="URScript line that closes the gripper instead of the tool output (e.g. a "
        "URCap function: it exists only inside a PolyScope program with that URCap).",
    )
    open_script: str = Field("", description="URScript line that opens it (as close_script).")

    @field_validator("close_script", "open_script")
    @classmethod
    def _one_line(cls, text: str) -> str:
        if not text.isprintable() or "#" in text:
            raise ValueError("a gripper script is one printable line without comments")
        return text.strip()


class Program(BaseModel):
    """A task program: the robot it was taught on and its steps, in order."""

    model_config = _CONFIG

    schema_version: int = Field(SCHEMA_VERSION, ge=1, description="Program schema version.")
    name: str = Field(description="Program name (also the URScript function name).")
    robot: RobotDescription = Field(
        default_factory=RobotDescription, description="Arm model and mount it was taught on."
    )
    tcp: TcpConfig = Field(default_factory=TcpConfig)
    payload_kg: float = Field(
        0.0, ge=0.0, le=50.0, description="Tool payload without a part (gripper) [kg]."
    )
    part_mass_kg: float = Field(
        0.0,
        ge=0.0,
        le=50.0,
        description="Mass of the part the gripper holds [kg]: added to the payload when the "
        "gripper closes, removed when it opens.",
    )
    gripper: GripperConfig = Field(default_factory=GripperConfig)
    source: str = Field("", description="The recording the program was made from.")
    steps: list[Step] = Field(default_factory=list)

    @field_validator("schema_version")
    @classmethod
    def _known_version(cls, version: int) -> int:
        if version > SCHEMA_VERSION:
            raise ValueError(
                f"schema_version {version} is newer than this teachapp reads ({SCHEMA_VERSION}); "
                "update teachapp"
            )
        return version

    @field_validator("name")
    @classmethod
    def _identifier(cls, name: str) -> str:
        if not name.isidentifier() or not name.isascii():
            raise ValueError(f"name {name!r} must be an identifier (letters, digits, _)")
        return name

    def moves(self) -> list[tuple[int, MoveStep]]:
        """(step index, move) of every move step, in order."""
        return [(i, s) for i, s in enumerate(self.steps) if isinstance(s, MoveStep)]


def move_indices(steps: Sequence[Step]) -> list[int]:
    """Indices of the move steps."""
    return [i for i, s in enumerate(steps) if isinstance(s, MoveStep)]


def effective_blend_m(steps: Sequence[Step], index: int) -> float:
    """The blend radius move ``index`` is executed with [m]: its own, except 0 where the robot
    must stop there: the last move, and a move followed by an action (the action happens at the
    pose, so the move becomes a stop point)."""
    step = steps[index]
    if not isinstance(step, MoveStep) or step.blend_m == 0.0:
        return 0.0
    nxt = steps[index + 1] if index + 1 < len(steps) else None
    if not isinstance(nxt, MoveStep):
        return 0.0
    return step.blend_m


def gripper_closed_after(steps: Sequence[Step], index: int, initially_closed: bool = False) -> bool:
    """Whether the gripper is closed after step ``index`` (−1: before the first)."""
    closed = initially_closed
    for s in steps[: index + 1]:
        if isinstance(s, GripperStep):
            closed = s.action == "close"
    return closed


def program_json_schema() -> dict[str, object]:
    """The JSON schema of a program file."""
    return Program.model_json_schema()


def _first_error(exc: ValidationError) -> str:
    err = exc.errors()[0]
    where = ".".join(str(p) for p in err["loc"]) or "document"
    more = f" (and {exc.error_count() - 1} more)" if exc.error_count() > 1 else ""
    return f"{where}: {err['msg']}{more}"


def parse_program(text: str, origin: str = "program") -> Program:
    """A program from its JSON text; InvalidInputError (one line) if it is not a valid one."""
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InvalidInputError(f"{origin} is not JSON: {exc}") from None
    if not isinstance(data, dict):
        raise InvalidInputError(f"{origin} is not a program (a JSON object is expected)")
    version = data.get("schema_version")
    if isinstance(version, int) and version > SCHEMA_VERSION:
        raise InvalidInputError(
            f"{origin} has schema_version {version}, newer than this teachapp reads "
            f"({SCHEMA_VERSION}); update teachapp"
        )
    try:
        return Program.model_validate(data)
    except ValidationError as exc:
        raise InvalidInputError(f"{origin} is not a valid program: {_first_error(exc)}") from None


def load_program(path: Path) -> Program:
    """Read ``path`` (a ``.program.json``); InvalidInputError (one line) if unreadable/invalid."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InvalidInputError(f"cannot read {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InvalidInputError(f"{path} is not a text file") from None
    return parse_program(text, str(path))


def program_json(program: Program) -> str:
    """The file text of ``program`` (indented JSON, a trailing newline)."""
    return program.model_dump_json(indent=2) + "\n"


def save_program(program: Program, path: Path, *, force: bool = False) -> Path:
    """Write ``program`` to ``path``; an existing file is refused unless ``force``.

    Written to a temporary name beside it and renamed, so a failed write never leaves half a
    program in place of the old one."""
    path = Path(path)
    if path.exists() and not force:
        raise InvalidInputError(f"{path} exists; pass --force to overwrite it")
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(program_json(program), encoding="utf-8")
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise InvalidInputError(f"cannot write {path}: {exc.strerror or exc}") from None
    return path


def default_program_path(recording: Path) -> Path:
    """``NAME.program.json`` beside ``NAME.mcap``."""
    recording = Path(recording)
    stem = recording.name.removesuffix(".part").removesuffix(".mcap")
    return recording.with_name(stem + PROGRAM_SUFFIX)
