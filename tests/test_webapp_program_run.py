"""Running a program from the page: the Program panel's Run and Step on a real teaching server
(the control process runs it at 500 Hz in place of the controller); grabbing the hand ends a
run, as STOP does."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from program_helpers import Q_A, Q_B, move
from webapp_helpers import FakeClient

from teachapp.program.model import GripperStep, Program, save_program
from teachapp.safety.access import AccessToken
from teachapp.webapp.serve import TeachServer, start_teach_server

TOKEN = "run-token"
HOLDER = 5


@pytest.fixture(scope="module")
def ts(tmp_path_factory: pytest.TempPathFactory) -> Any:
    server = start_teach_server(
        port=0, recordings_dir=tmp_path_factory.mktemp("recordings"), token=AccessToken(TOKEN)
    )
    yield server
    server.close()


def a_program(ts: TeachServer, directory: Path) -> np.ndarray:
    """``p.program.json``: a move 0.2 rad along q1 from the robot's pose, a gripper close, the
    move back; opened by the holder. The robot's start joints."""
    tick = ts.session.last_tick()
    assert tick is not None
    q0 = np.asarray(tick.q_rad, dtype=float)
    there = move(q0 + np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0]), "there")
    steps = [there, GripperStep(action="close"), move(q0, "back")]
    save_program(
        Program(name="p", robot=ts.session.desc, steps=steps), directory / "p.program.json"
    )
    ts.app.program.refresh_sources()
    return q0


def wait_finished(ts: TeachServer, timeout_s: float = 30.0) -> Any:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        state = ts.session.drive_state()
        if state is not None and state.finished:
            return state
        time.sleep(0.05)
    raise AssertionError("the run did not end")


def test_run_from_the_page_then_step_and_grab(ts: TeachServer) -> None:
    holder = FakeClient(HOLDER)
    assert ts.app.take_control(HOLDER, TOKEN, holder)
    q0 = a_program(ts, ts.session.recordings_dir)
    panel = ts.app.program
    assert panel.open("p", HOLDER, holder)
    panel.run_speed.value = 100
    assert panel.run(FakeClient(6), FakeClient(6)) is None  # a watcher cannot run it
    state = panel.run(HOLDER, holder)
    assert state is not None and state.status == "running", holder.toast_bodies[-1]
    done = wait_finished(ts)
    assert done.status == "finished", done.text
    tick = ts.session.last_tick()
    assert tick is not None and tick.gripper_closed
    assert float(np.max(np.abs(np.asarray(tick.q_rad) - q0))) < 0.01  # back where it began
    t_end = time.monotonic() + 30.0  # the panel polls the run four times a second
    while "finished" not in panel.run_status.content and time.monotonic() < t_end:
        time.sleep(0.05)
    assert "finished" in panel.run_status.content

    state = panel.step_run(HOLDER, holder)  # single-step: the run waits after each step
    assert state is not None and not state.finished
    ts.app.drag_hand(HOLDER, np.asarray(tick.tcp_position_world_m), None, "start")  # grab
    stopped = wait_finished(ts)
    assert stopped.status == "stopped" and "operator" in stopped.text
    ts.app.drag_hand(HOLDER, np.asarray(tick.tcp_position_world_m), None, "end")


def test_an_invalid_program_is_not_run(ts: TeachServer) -> None:
    """A linear move towards the elbow singularity (Q_A → Q_B): Run refuses it with the
    finding, and nothing runs."""
    holder = FakeClient(HOLDER)
    assert ts.app.take_control(HOLDER, TOKEN, holder)
    bad = move(Q_B, "far").model_copy(update={"motion": "linear", "speed": 0.25})
    steps = [move(Q_A, "near"), bad]
    d = ts.session.recordings_dir
    save_program(Program(name="bad", robot=ts.session.desc, steps=steps), d / "bad.program.json")
    ts.app.program.refresh_sources()
    before = ts.session.drive_state()
    assert ts.app.program.open("bad", HOLDER, holder)
    assert ts.app.program.run(HOLDER, holder) is None
    assert holder.toasts[-1] == "Not run" and "is not valid" in holder.toast_bodies[-1]
    assert ts.session.drive_state() == before
