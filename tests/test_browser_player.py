"""``web/player.html`` plays an exported ``.viser`` demonstration in a browser, from a plain
file (``file://``: no Python, no server), and is current with the installed viser."""

from __future__ import annotations

import io
import time
from pathlib import Path

import numpy as np
import pytest
from test_browser_app import chromium_or_skip

from teachapp.webapp.headless import CHROMIUM_FLAGS
from teachapp.webapp.web_player import build_player_html

PLAYER = Path(__file__).resolve().parents[1] / "web" / "player.html"


def test_player_page_is_built_from_the_installed_viser() -> None:
    """The committed page embeds exactly the installed viser client (a .viser file only plays
    in the client version that wrote it)."""
    assert PLAYER.read_text(encoding="utf-8") == build_player_html()


def _recording(tmp_path: Path) -> Path:
    from teachapp.control.params import ControllerParams
    from teachapp.kinematics.mobile_manipulator import RobotDescription
    from teachapp.recording.writer import DemoRecorder
    from teachapp.robot.operator import SpringHand
    from teachapp.robot.sim import SimulatedChimera
    from teachapp.runtime.loop import ControlLoop

    desc = RobotDescription()
    sim = SimulatedChimera(desc)
    hand = SpringHand()
    sim.set_operator(hand)
    loop = ControlLoop(desc, ControllerParams(), sim)
    loop.start()
    rec = DemoRecorder.create(tmp_path / "d.mcap", description=desc, params=ControllerParams())
    loop.add_sink(rec)
    tick = loop.tick()
    hand.set_target(np.asarray(tick.tcp_position_world_m) + np.array([-0.4, 0.1, 0.0]))
    for k in range(500):
        loop.tick()
        if k == 250:
            loop.mark_waypoint()
    loop.remove_sink(rec)
    path = rec.close()
    loop.close()
    return path


@pytest.mark.browser
def test_player_plays_an_exported_demo_from_file(tmp_path: Path) -> None:
    """Opening web/player.html from disk and picking an exported .viser file renders the scene:
    the viewer's canvas appears and its pixels vary."""
    executable = chromium_or_skip()
    from PIL import Image
    from playwright.sync_api import sync_playwright

    from teachapp.webapp.scene_export import export_viser_scene

    scene = export_viser_scene(_recording(tmp_path), tmp_path / "d.viser", fps=10.0)
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=executable, args=list(CHROMIUM_FLAGS))
        try:
            page = browser.new_page(viewport={"width": 1000, "height": 700})
            page.goto(PLAYER.as_uri())
            page.set_input_files("#file", str(scene))
            frame = page.frame_locator("#view")
            frame.locator("canvas").first.wait_for(timeout=60_000)
            spread = 0.0
            t_end = time.monotonic() + 60.0  # a page without a GPU on a busy machine is slow
            while spread <= 10.0 and time.monotonic() < t_end:
                img = Image.open(io.BytesIO(page.screenshot())).convert("RGB")
                spread = float(np.asarray(img, dtype=float)[60:, :].std())
                time.sleep(0.2)
            assert spread > 10.0, "the scene's pixels do not vary: nothing was drawn"
            assert "playing d.viser" in page.locator("#status").inner_text()
        finally:
            browser.close()
