"""The "Label the last recording" panel: success or failure, the task text and a note; and
the trimmed copy of the take.

Hidden until a recording stops; :meth:`LabelPanel.show_for` then names the recording and fills
the task with the one it was recorded with. *Save label* writes the sidecar
``NAME.label.json`` beside the recording (:func:`teachapp.recording.label.write_label`; the
recording itself is never rewritten) and says so in a toast; saving again replaces the label.
*Trim idle start and end* writes ``NAME-trimmed.mcap`` (``-1``, ``-2`` … if taken) beside it
without the idle time at the start and the end
(:func:`teachapp.recording.trim.trim_recording`, its thresholds; waypoints and events kept); the
recording itself is never rewritten, and the panel then labels the new file. Only the browser
in control may save or trim (``may_act``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import viser

from teachapp.errors import TeachappError
from teachapp.recording.label import read_label, write_label
from teachapp.recording.paths import safe_recording_path
from teachapp.recording.trim import trim_recording
from teachapp.webapp.gui import notify

OUTCOMES = ("Success", "Failure")
TRIMMED_SUFFIX = "-trimmed"
"""The trimmed copy of ``NAME.mcap`` is ``NAME-trimmed.mcap`` (made unique)."""


def _notify(client: Any, title: str, body: str, color: Any = None) -> None:
    notify(client, title, body, color, auto_close_s=4.0)


class LabelPanel:
    """The panel's handles (see the module docstring)."""

    def __init__(
        self,
        gui: viser.GuiApi,
        *,
        may_act: Callable[[int | None, Any], bool],
        order: float | None = None,
    ) -> None:
        self.may_act = may_act
        self.recording: Path | None = None
        self.folder = gui.add_folder("Label the last recording", order=order)
        with self.folder:
            self.name = gui.add_markdown("")
            # Any: viser's typing has the value setter read-only (it is not)
            self.outcome: Any = gui.add_dropdown("Outcome", OUTCOMES, initial_value=OUTCOMES[0])
            self.task: Any = gui.add_text("Task", initial_value="")
            self.note: Any = gui.add_text("Note", initial_value="")
            self.save_button = gui.add_button("Save label", icon=viser.Icon.TAG)
            self.trim_button = gui.add_button("Trim idle start and end", icon=viser.Icon.CUT)
            self.status = gui.add_markdown("")

        def on_save(event: Any) -> None:
            self.save(event.client_id, event.client)

        def on_trim(event: Any) -> None:
            self.trim(event.client_id, event.client)

        self.save_button.on_click(on_save)
        self.trim_button.on_click(on_trim)
        self.folder.visible = False

    def show_for(self, recording: Path, task: str = "") -> None:
        """Show the panel for ``recording`` (just stopped), with its label if it has one."""
        self.recording = Path(recording)
        self.name.content = f"`{self.recording.name}`"
        try:
            label = read_label(self.recording)
        except TeachappError:
            label = None
        self.outcome.value = OUTCOMES[0] if label is None or label.success else OUTCOMES[1]
        self.task.value = label.task if label is not None and label.task else task
        self.note.value = label.note if label is not None else ""
        self.status.content = "" if label is None else f"Labelled: {label.outcome}."
        self.folder.visible = True

    def save(self, client_id: int | None, client: Any) -> Path | None:
        """Write the label from the fields; the sidecar's path, or None (nothing shown, not in
        control, or the write failed: a toast says which)."""
        if self.recording is None or not self.may_act(client_id, client):
            return None
        success = self.outcome.value == OUTCOMES[0]
        try:
            path = write_label(
                self.recording, success=success, task=self.task.value, note=self.note.value
            )
        except TeachappError as exc:
            self.status.content = f"Not saved: {exc}"
            _notify(client, "Label not saved", str(exc), "red")
            return None
        outcome = "success" if success else "failure"
        self.status.content = f"Labelled: {outcome} (`{path.name}`)."
        _notify(client, f"Labelled {outcome}", path.name, "green" if success else "yellow")
        return path

    def trim(self, client_id: int | None, client: Any) -> Path | None:
        """Write the trimmed copy of the shown recording and show it in the panel; its path, or
        None (nothing shown, not in control, or the trim failed: a toast says which)."""
        if self.recording is None or not self.may_act(client_id, client):
            return None
        source = self.recording
        stem = source.name.removesuffix(".mcap")
        try:
            out = safe_recording_path(source.parent, stem + TRIMMED_SUFFIX)
            report = trim_recording(source, out)
        except TeachappError as exc:
            self.status.content = f"Not trimmed: {exc}"
            _notify(client, "Not trimmed", str(exc), "red")
            return None
        task = self.task.value
        self.show_for(report.out, task)
        kept = report.kept_to_s - report.kept_from_s
        self.status.content = (
            f"Trimmed to {kept:.1f} s ({report.ticks_dropped} idle ticks dropped); "
            f"`{source.name}` is kept as it was."
        )
        _notify(client, "Trimmed copy written", report.out.name, "green")
        return report.out
