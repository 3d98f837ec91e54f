"""The "Label the last recording" panel, at viser level: a real ``viser.ViserServer`` (no
browser); the panel's handles are set and its button's callbacks run as viser runs them on a
click; the effect is the sidecar beside the recording. (That stopping a recording on the
teaching page shows the panel for that file is in test_webapp_app.py, on its server.)"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import viser
from viser._gui_handles import GuiEvent
from webapp_helpers import FakeClient

from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.label import label_path_of, read_label
from teachapp.recording.synthetic import synthetic_tick
from teachapp.recording.writer import DemoRecorder
from teachapp.webapp.label_panel import LabelPanel

HOLDER = 7


@pytest.fixture()
def server() -> Iterator[viser.ViserServer]:
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield s
    s.stop()


def click(handle: Any, client: Any = None, client_id: int | None = None) -> None:
    """What viser does when a page clicks ``handle``: its callbacks with the event."""
    for cb in list(handle._impl.update_cb):
        cb(GuiEvent(client=client, client_id=client_id, target=handle))


def _recording(path: Path) -> Path:
    with DemoRecorder.create(
        path,
        description=RobotDescription.named(),
        params=ControllerParams(),
        fsync=False,
        blocking=True,
        task="weld",
    ) as rec:
        for i in range(50):
            rec.log_tick(synthetic_tick(i))
    return rec.path


def test_panel_is_hidden_until_a_recording_stops_then_saves_the_label(
    server: viser.ViserServer, tmp_path: Path
) -> None:
    rec = _recording(tmp_path / "take.mcap")
    sha = hashlib.sha256(rec.read_bytes()).hexdigest()
    allowed = {"yes": False}
    panel = LabelPanel(server.gui, may_act=lambda _id, _client: allowed["yes"])
    assert panel.folder.visible is False
    panel.show_for(rec, "weld")
    assert panel.folder.visible is True
    assert "take.mcap" in panel.name.content and panel.task.value == "weld"
    panel.outcome.value = "Failure"
    panel.note.value = "burnt through"
    client = FakeClient(HOLDER)
    click(panel.save_button, client, HOLDER)  # not in control: nothing written
    assert not label_path_of(rec).exists()
    allowed["yes"] = True
    click(panel.save_button, client, HOLDER)
    label = read_label(rec)
    assert label is not None and not label.success
    assert (label.task, label.note) == ("weld", "burnt through")
    assert "failure" in panel.status.content
    assert hashlib.sha256(rec.read_bytes()).hexdigest() == sha  # the recording is untouched
    # shown again for the same file, the panel shows the saved label
    panel.show_for(rec, "other task")
    assert (panel.outcome.value, panel.task.value, panel.note.value) == (
        "Failure",
        "weld",
        "burnt through",
    )
