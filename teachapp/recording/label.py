"""The label of a demonstration: success or failure, its task text and a note.

A recording is never rewritten in place, so the label lives beside it, in a sidecar file
``NAME.label.json`` next to ``NAME.mcap`` (:func:`label_path_of`): an :class:`EpisodeLabel`,
versioned JSON. Labelling again replaces the sidecar (written to a temporary name and renamed,
so a reader sees the old label or the new one, never half of one); the ``.mcap`` is untouched.
``teachapp info`` shows the label, and ``teachapp export --format lerobot`` leaves out the
episodes labelled failed (unless ``--include-failed``) and uses the label's task text.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import os
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from teachapp.errors import InvalidInputError, RecordingError
from teachapp.recording.paths import SUFFIX

LABEL_SUFFIX = ".label.json"
LABEL_VERSION: Literal[1] = 1
MAX_TEXT_CHARS = 10_000


class EpisodeLabel(BaseModel):
    """What a person said about one demonstration (the sidecar's content)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    version: Literal[1] = LABEL_VERSION
    """Format version of the sidecar."""
    recording: str
    """The file name of the recording labelled (``NAME.mcap``), for a reader of the sidecar
    alone."""
    success: bool
    """True: the demonstration did what the task asks; False: it failed (kept out of datasets)."""
    task: str = Field(default="", max_length=MAX_TEXT_CHARS)
    """The task text ('' keeps the recording's own task, ``teachapp.session.task``)."""
    note: str = Field(default="", max_length=MAX_TEXT_CHARS)
    labelled_at_utc: str = ""
    """When the label was written (ISO 8601, UTC)."""

    @property
    def outcome(self) -> str:
        return "success" if self.success else "failure"


def label_path_of(recording: Path) -> Path:
    """``NAME.label.json`` beside ``NAME.mcap``."""
    recording = Path(recording)
    name = recording.name
    stem = name[: -len(SUFFIX)] if name.endswith(SUFFIX) else name
    return recording.with_name(stem + LABEL_SUFFIX)


def read_label(recording: Path) -> EpisodeLabel | None:
    """The label of ``recording``, or None when it has none; RecordingError for a sidecar that
    is not a valid label."""
    path = label_path_of(recording)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordingError(f"cannot read the label {path}: {exc}") from None
    try:
        return EpisodeLabel.model_validate_json(text)
    except ValidationError as exc:
        first = exc.errors()[0]
        raise RecordingError(
            f"{path} is not a valid label ({first['msg']} at {first['loc']})"
        ) from None


def write_label(recording: Path, *, success: bool, task: str = "", note: str = "") -> Path:
    """Label ``recording`` (which must exist); returns the sidecar's path.

    The recording itself is not opened for writing. InvalidInputError for a missing recording
    or a text too long; RecordingError if the sidecar cannot be written."""
    recording = Path(recording)
    if not recording.is_file():
        raise InvalidInputError(f"{recording}: no such recording")
    try:
        label = EpisodeLabel(
            recording=recording.name,
            success=success,
            task=task,
            note=note,
            labelled_at_utc=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        )
    except ValidationError as exc:
        raise InvalidInputError(f"invalid label: {exc.errors()[0]['msg']}") from None
    target = label_path_of(recording)
    tmp = target.with_name(target.name + ".tmp")
    try:
        tmp.write_text(label.model_dump_json(indent=2) + "\n", encoding="utf-8")
        os.replace(tmp, target)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise RecordingError(f"cannot write the label {target}: {exc.strerror or exc}") from None
    return target
