"""The program editor in a real browser: headless Chromium clicks the Program panel.

One server and one page for the module (``pick.program.json`` in its recordings folder); as
the other browser tests, these skip locally without Chromium and FAIL under ``CI=true``.
"""

from __future__ import annotations

import time
from typing import Any

import pytest
from program_helpers import pick_program
from test_browser_app import chromium_or_skip, wait_until

from teachapp.program.model import MoveStep, load_program, save_program
from teachapp.safety.access import AccessToken
from teachapp.webapp.headless import CHROMIUM_FLAGS
from teachapp.webapp.serve import TeachServer, start_teach_server

pytestmark = pytest.mark.browser

TOKEN = "program-token-7"
SLOW_MS = 180_000  # a busy machine without a GPU is slow


@pytest.fixture(scope="module")
def editor(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """(server, page): the page opened with the token link, the Program folder unfolded."""
    executable = chromium_or_skip()
    from playwright.sync_api import sync_playwright

    rec_dir = tmp_path_factory.mktemp("recordings")
    save_program(pick_program(), rec_dir / "pick.program.json")
    ts = start_teach_server(
        port=0, recordings_dir=rec_dir, token=AccessToken(TOKEN), liveness_deadline_s=2.0
    )
    pw = sync_playwright().start()
    browser = pw.chromium.launch(
        executable_path=executable, args=list(CHROMIUM_FLAGS), headless=True
    )
    try:
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        open_editor(ts, page)
        yield ts, page
    finally:
        browser.close()
        pw.stop()
        ts.close()


def open_editor(ts: TeachServer, page: Any) -> None:
    """Load the page with the token link and unfold the Program folder.

    Clicks are DOM click events (``dispatch_event``): a page drawing the robot in software on a
    busy machine takes minutes to pass playwright's checks that an element is stable, and the
    event is what a click delivers to the page's controls."""
    page.goto(ts.control_url)
    wait_until(lambda: ts.app.gate.holder is not None, 180.0, "the link's page to take control")
    page.get_by_text("Program", exact=True).first.dispatch_event("click", timeout=SLOW_MS)
    button(page, "Open").wait_for(timeout=SLOW_MS)


def button(page: Any, name: str) -> Any:
    return page.get_by_role("button", name=name, exact=True)


def press(page: Any, name: str) -> None:
    button(page, name).dispatch_event("click", timeout=SLOW_MS)


def choose(page: Any, handle: Any, option: str) -> None:
    """Pick ``option`` in a dropdown (Mantine's Select, whose input carries the handle's id):
    focus it, open it with the arrow key, click the option. The server's last edit may enable
    the dropdown (a move step selected after an action step) after the page took the focus and
    the key: a disabled input opens no list (a run at the lowest dependency versions waited
    180 s for it). So: focus and key again until the option is there."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    target = page.get_by_role("option", name=option, exact=True)
    t_end = time.monotonic() + SLOW_MS / 1000
    while True:
        page.locator(f'[id="{handle._impl.uuid}"]').focus(timeout=SLOW_MS)
        page.keyboard.press("ArrowDown")
        try:
            target.wait_for(state="attached", timeout=10_000)
            break
        except PlaywrightTimeout:
            if time.monotonic() > t_end:
                raise
    target.dispatch_event("click", timeout=SLOW_MS)


def step_kinds(ts: TeachServer) -> list[str]:
    program = ts.app.program.program
    return [] if program is None else [s.kind for s in program.steps]


def test_edit_save_and_open_again_in_the_browser(editor: tuple[TeachServer, Any]) -> None:
    """Open, Down, Undo, Delete, a refused linear move, a linear move, Save; after one more
    edit left unsaved, Open shows the saved program again."""
    ts, page = editor
    panel = ts.app.program
    panel.ghost = None  # its meshes would double the drawing (tested in test_webapp_program.py)
    press(page, "Open")
    wait_until(lambda: panel.program == pick_program(), 30.0, "the program to open")
    page.locator("#teachapp-program").get_by_text('move "home"').wait_for(timeout=SLOW_MS)

    press(page, "Down")  # step 1 (move "above") below the gripper step
    wait_until(lambda: step_kinds(ts)[:2] == ["gripper", "move"], 30.0, "the step to move down")
    press(page, "Undo")
    wait_until(lambda: panel.program == pick_program(), 30.0, "the undo")
    assert panel.selected == 1  # the gripper step
    press(page, "Delete")
    wait_until(lambda: step_kinds(ts) == ["move", "move", "wait", "move"], 30.0, "the delete")

    choose(page, panel.motion, "linear")  # step 2 "across" from step 1: towards the elbow
    page.get_by_text("step 2 cannot be linear").first.wait_for(timeout=SLOW_MS)
    assert panel.program.steps[1].motion == "joint"  # type: ignore[union-attr]

    choose(page, panel.step, "4 · move home")
    wait_until(lambda: panel.selected == 3, 30.0, "step 4 to be selected")
    choose(page, panel.motion, "linear")
    wait_until(
        lambda: getattr(panel.program.steps[3], "motion", "") == "linear",  # type: ignore
        30.0,
        "step 4 to become linear",
    )
    press(page, "Save")
    path = ts.session.recordings_dir / "pick.program.json"
    wait_until(lambda: len(load_program(path).steps) == 4, 30.0, "the file to be saved")
    saved = load_program(path)
    assert isinstance(saved.steps[3], MoveStep) and saved.steps[3].motion == "linear"

    press(page, "Delete")  # an edit not saved: Open reads the file again
    wait_until(lambda: len(step_kinds(ts)) == 3, 30.0, "the unsaved delete")
    listing = page.locator("#teachapp-program")
    # The page's listing follows the server's a moment later: until it shows three steps, a
    # listing of four is the one from before the delete, not the one Open brings back.
    wait_until(lambda: listing.locator("[data-step]").count() == 3, 30.0, "the page's delete")
    press(page, "Open")
    wait_until(lambda: panel.program == saved, 30.0, "the saved program to open again")
    listing.get_by_text("linear 0.25 m/s").wait_for(timeout=SLOW_MS)
    wait_until(lambda: listing.locator("[data-step]").count() == 4, 30.0, "the saved listing")
