"""``teachapp export``'s formats, composed from the layers that own them.

The input is a recording (``.mcap``) or a program (``.program.json``):

- ``program``: the program of a recording (:func:`teachapp.program.from_recording.
  program_of_recording`), validated, written as ``NAME.program.json``;
- ``urscript``: the program (of the file, or of the recording) validated and written by
  :func:`teachapp.program.urscript.urscript_of_program` (``--load polyscope|socket``);
- ``json``, ``csv``: a recording's waypoints with their actions (:mod:`teachapp.recording.export`),
  a program's steps with their motion parameters and actions (:mod:`teachapp.program.tables`);
- ``viser``: :func:`teachapp.webapp.scene_export.export_viser_scene` (a recording only; imported
  only when asked for: it needs the web app's dependencies).

Every program is validated before anything is written (InvalidInputError: one line, exit 2).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from teachapp.errors import InvalidInputError

if TYPE_CHECKING:
    from teachapp.program.model import Program

FORMATS: tuple[str, ...] = ("json", "csv", "urscript", "viser", "program")
VISER_SUFFIX = ".viser"
PROGRAM_TABLE_SUFFIXES = {"json": ".steps.json", "csv": ".steps.csv"}


def is_program_file(path: Path) -> bool:
    return Path(path).name.endswith(".json")


def _program_stem(path: Path) -> str:
    name = Path(path).name
    for ending in (".program.json", ".json"):
        if name.endswith(ending):
            return name[: -len(ending)]
    return name


def export_recording(
    recording: Path,
    fmt: str,
    out: Path | None = None,
    *,
    force: bool = False,
    acceleration_rad_s2: float | None = None,
    speed_rad_s: float | None = None,
    blend_m: float | None = None,
    load: str = "polyscope",
    part_mass_kg: float | None = None,
) -> Path:
    """Write ``recording`` (a ``.mcap``, or a ``.program.json``) in ``fmt``; the output path.
    Never overwrites ``out`` unless ``force``; the motion options apply to ``urscript`` and
    ``program`` and set every joint move's speed, acceleration or blend."""
    if fmt not in FORMATS:
        raise InvalidInputError(f"unknown export format {fmt!r}; valid: {', '.join(FORMATS)}")
    source = Path(recording)
    from teachapp.recording.export import output_path

    if fmt in ("urscript", "program") or is_program_file(source):
        from teachapp.program.model import load_program, save_program
        from teachapp.program.validate import require_valid

        if is_program_file(source):
            if fmt in ("program", "viser"):
                raise InvalidInputError(f"--format {fmt} takes a recording (.mcap), not a program")
            program = load_program(source)
            stem_path = source.with_name(_program_stem(source) + ".mcap")
        else:
            from teachapp.program.from_recording import program_of_recording

            program = program_of_recording(source, part_mass_kg=part_mass_kg)
            stem_path = source
        program = _with_motion(program, speed_rad_s, acceleration_rad_s2, blend_m)
        require_valid(program, origin=str(source))
        if fmt == "program":
            from teachapp.program.model import PROGRAM_SUFFIX

            target = output_path(stem_path, PROGRAM_SUFFIX, out, force=force)
            return save_program(program, target, force=True)
        if fmt == "urscript":
            from teachapp.program.urscript import SUFFIX, export_program_urscript

            target = output_path(stem_path, SUFFIX, out, force=force)
            return export_program_urscript(program, target, load=load)
        from teachapp.program.tables import steps_csv, steps_json
        from teachapp.recording.export import write_text

        target = output_path(stem_path, PROGRAM_TABLE_SUFFIXES[fmt], out, force=force)
        return write_text(target, steps_csv(program) if fmt == "csv" else steps_json(program))
    from teachapp.recording.export import export_recording as export_table

    if fmt != "viser":
        return export_table(source, fmt, out, force=force)
    target = output_path(source, VISER_SUFFIX, out, force=force)
    try:
        from teachapp.webapp.scene_export import export_viser_scene
    except ImportError as exc:
        raise InvalidInputError(
            f"the viser scene export is not available in this installation ({exc})"
        ) from None
    return Path(export_viser_scene(source, target))


def _with_motion(
    program: Program,
    speed_rad_s: float | None,
    acceleration_rad_s2: float | None,
    blend_m: float | None,
) -> Program:
    """``program`` with every joint move's speed/acceleration/blend set (where given)."""
    from pydantic import ValidationError

    from teachapp.program.model import MoveStep

    update: dict[str, float] = {}
    for key, value in (
        ("speed", speed_rad_s),
        ("acceleration", acceleration_rad_s2),
        ("blend_m", blend_m),
    ):
        if value is not None:
            update[key] = value
    if not update:
        return program
    try:
        steps = [
            MoveStep.model_validate({**s.model_dump(), **update})
            if isinstance(s, MoveStep) and s.motion == "joint"
            else s
            for s in program.steps
        ]
    except ValidationError as exc:
        err = exc.errors()[0]
        key = str(err["loc"][0]) if err["loc"] else ""
        option = {"speed": "--speed", "acceleration": "--acceleration", "blend_m": "--blend"}
        raise InvalidInputError(f"{option.get(key, key)}: {err['msg']}") from None
    return program.model_copy(update={"steps": steps})
