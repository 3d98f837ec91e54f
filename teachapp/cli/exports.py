"""``teachapp export``'s formats, composed from the layers that own them.

``json`` and ``csv`` are :mod:`teachapp.recording.export`; ``urscript`` is
:func:`teachapp.program.urscript.export_urscript`; ``viser`` is
:func:`teachapp.webapp.scene_export.export_viser_scene` (imported only when asked for: it
needs the web app's dependencies). The recording layer imports neither program nor webapp.
"""

from __future__ import annotations

from pathlib import Path

from teachapp.errors import InvalidInputError

FORMATS: tuple[str, ...] = ("json", "csv", "urscript", "viser")
VISER_SUFFIX = ".viser"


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
    """Write the standing waypoints of ``recording`` in ``fmt``; returns the output path.
    Never overwrites ``out`` unless ``force``; the URScript options apply to ``urscript`` only."""
    if fmt not in FORMATS:
        raise InvalidInputError(f"unknown export format {fmt!r}; valid: {', '.join(FORMATS)}")
    if fmt == "urscript":
        from teachapp.program.urscript import export_urscript

        return export_urscript(
            recording,
            out,
            force=force,
            acceleration_rad_s2=acceleration_rad_s2,
            speed_rad_s=speed_rad_s,
            blend_m=blend_m,
        )
    from teachapp.recording.export import export_recording as export_table
    from teachapp.recording.export import output_path

    if fmt != "viser":
        return export_table(recording, fmt, out, force=force)
    target = output_path(Path(recording), VISER_SUFFIX, out, force=force)
    try:
        from teachapp.webapp.scene_export import export_viser_scene
    except ImportError as exc:
        raise InvalidInputError(
            f"the viser scene export is not available in this installation ({exc})"
        ) from None
    return Path(export_viser_scene(Path(recording), target))
