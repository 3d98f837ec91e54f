"""The "Label the last recording" panel: success or failure, the task text and a note.

Hidden until a recording stops; :meth:`LabelPanel.show_for` then names the recording and fills
the task with the one it was recorded with. *Save label* writes the sidecar
``NAME.label.json`` beside the recording (:func:`teachapp.recording.label.write_label`; the
recording itself is never rewritten) and says so in a toast; saving again replaces the label.
Only the browser in control may save (``may_act``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import viser

from teachapp.errors import TeachappError
from teachapp.recording.label import read_label, write_label

OUTCOMES = ("Success", "Failure")


def _notify(client: Any, title: str, body: str, color: Any = None) -> None:
    if client is not None:
        try:
            client.add_notification(title, body, auto_close_seconds=4.0, color=color)
        except Exception:
            pass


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
            self.status = gui.add_markdown("")

        def on_save(event: Any) -> None:
            self.save(event.client_id, event.client)

        self.save_button.on_click(on_save)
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
