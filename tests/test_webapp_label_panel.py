"""The "Label the last recording" panel, at viser level: a real ``viser.ViserServer`` (no
browser); the panel's handles are set and its button's callbacks run as viser runs them on a
click; the effect is the sidecar beside the recording. (That stopping a recording on the
teaching page shows the panel for that file is in test_webapp_app.py, on its server.)"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import viser
from viser._gui_handles import GuiEvent
from webapp_helpers import FakeClient

from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.label import label_path_of, read_label
from teachapp.recording.reader import load_recording
from teachapp.recording.records import TickRecord
from teachapp.recording.synthetic import synthetic_tick
from teachapp.recording.trim import MARGIN_S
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


def _recording(path: Path, ticks: Iterable[TickRecord] | None = None) -> Path:
    """A "weld" recording of ``ticks`` (default: 50 synthetic ones)."""
    with DemoRecorder.create(
        path,
        description=RobotDescription.named(),
        params=ControllerParams(),
        fsync=False,
        blocking=True,
        task="weld",
    ) as rec:
        for tick in ticks if ticks is not None else map(synthetic_tick, range(50)):
            rec.log_tick(tick)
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


def _idle(tick: Any) -> Any:
    """``tick`` with no force on the hand and nothing moving."""
    return dataclasses.replace(
        tick,
        qd_rad_s=np.zeros(6),
        wrench_ext_base=np.zeros(6),
        base_twist_base=np.zeros(2),
    )


def test_trim_writes_a_new_file_without_the_idle_ends_and_keeps_the_take(
    server: viser.ViserServer, tmp_path: Path
) -> None:
    """1 s idle, 0.5 s of guiding, 1 s idle: *Trim* writes NAME-trimmed.mcap holding the active
    half second plus the documented margin, the panel now names the new file, and the take is
    untouched; a second trim of the take picks a new name."""
    ticks = (synthetic_tick(i) for i in range(1250))  # 2.5 s at 500 Hz
    take = _recording(
        tmp_path / "take.mcap",
        (tick if 500 <= tick_index < 750 else _idle(tick) for tick_index, tick in enumerate(ticks)),
    )
    sha = hashlib.sha256(take.read_bytes()).hexdigest()
    allowed = {"yes": False}
    panel = LabelPanel(server.gui, may_act=lambda _id, _client: allowed["yes"])
    panel.show_for(take, "weld")
    client = FakeClient(HOLDER)
    click(panel.trim_button, client, HOLDER)  # not in control: nothing written
    assert sorted(p.name for p in tmp_path.iterdir()) == ["take.mcap"]
    allowed["yes"] = True
    click(panel.trim_button, client, HOLDER)
    out = tmp_path / "take-trimmed.mcap"
    trimmed = load_recording(out)
    duration_s = (trimmed.ticks[-1].t_ns - trimmed.ticks[0].t_ns) * 1e-9
    active_s = 249 * 0.002
    assert active_s <= duration_s <= active_s + 2 * MARGIN_S + 0.01
    assert trimmed.ticks[0].t_ns >= int((1.0 - MARGIN_S - 0.01) * 1e9)
    assert panel.recording == out and "take-trimmed.mcap" in panel.name.content
    assert hashlib.sha256(take.read_bytes()).hexdigest() == sha
    panel.show_for(take, "weld")
    click(panel.trim_button, client, HOLDER)
    assert (tmp_path / "take-trimmed-1.mcap").exists()
