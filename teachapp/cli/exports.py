"""``teachapp export``'s formats, composed from the layers that own them.

``json`` and ``csv`` are :mod:`teachapp.recording.export`; ``urscript`` is
:func:`teachapp.program.urscript.export_urscript`; ``viser`` is
:func:`teachapp.webapp.scene_export.export_viser_scene` (imported only when asked for: it
needs the web app's dependencies); ``trajectory`` is
:func:`teachapp.datasets.trajectory.export_trajectory` and ``lerobot`` (several recordings,
one dataset) :func:`teachapp.datasets.lerobot.export_lerobot`. The recording layer imports
none of them.
"""

from __future__ import annotations

from pathlib import Path

from teachapp.errors import InvalidInputError

FORMATS: tuple[str, ...] = ("json", "csv", "urscript", "viser", "trajectory", "lerobot")
MULTI_FILE_FORMATS: tuple[str, ...] = ("lerobot",)
"""The formats that take several recordings (a dataset); the others take one."""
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
    rate_hz: float | None = None,
) -> Path:
    """Write the standing waypoints of ``recording`` in ``fmt`` (``trajectory``: its dense
    trajectory); returns the output path. Never overwrites ``out`` unless ``force``; the
    URScript options apply to ``urscript`` only, ``rate_hz`` to ``trajectory`` only. A dataset
    (``lerobot``) is :func:`teachapp.datasets.lerobot.export_lerobot`."""
    if fmt not in FORMATS or fmt in MULTI_FILE_FORMATS:
        raise InvalidInputError(f"unknown export format {fmt!r}; valid: {', '.join(FORMATS)}")
    if fmt == "trajectory":
        from teachapp.datasets.trajectory import export_trajectory

        return export_trajectory(recording, out, rate_hz=rate_hz, force=force)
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
