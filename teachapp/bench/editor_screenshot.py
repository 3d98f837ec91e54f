"""The screenshot of the program editor for the README and ``docs/webapp.md``.

Example::

    python -m teachapp.bench.editor_screenshot docs/img/program_editor.png

The live page in headless Chromium (the browser tests' flags), opened with the token link; a
five-step pick program (three moves, a gripper close, a wait) in the recordings folder is opened
in the *Program* panel, its second move selected and blended, so that the ghost robot stands at
that move and the step list shows a finding; the toasts are hidden.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.program.editing import taught_pose
from teachapp.program.model import GripperStep, MoveStep, Program, WaitStep, save_program
from teachapp.robot.sim import start_pose_behind
from teachapp.safety.access import AccessToken
from teachapp.webapp.headless import CHROMIUM_FLAGS, find_chromium

TOKEN = "screenshot-token"
SETTLE_S = 45.0  # [s] a page drawing in software needs this long for the scene's backlog


def demo_program(desc: RobotDescription) -> Program:
    """Approach, grasp, carry, place: moves a little off the simulator's start pose."""
    q0 = np.asarray(start_pose_behind(desc), dtype=float)

    def move(dq: list[float], label: str, blend_m: float = 0.0) -> MoveStep:
        q = q0 + np.array(dq)
        tcp, base = taught_pose(desc, q, (0.0, 0.0, 0.0))
        return MoveStep(
            label=label,
            q_rad=tuple(float(v) for v in q),
            tcp_pose=tcp,
            base_pose_world=base,
            blend_m=blend_m,
        )

    return Program(
        name="pick_part",
        robot=desc,
        steps=[
            move([0.5, 0.2, -0.3, 0.1, 0.0, 0.0], "above part"),
            move([0.7, 0.35, -0.45, 0.1, 0.0, 0.0], "at part", blend_m=0.02),
            GripperStep(action="close", label="grasp"),
            move([0.6, 0.1, -0.2, 0.1, 0.0, 0.3], "above bin"),
            WaitStep(seconds=0.5),
        ],
    )


def editor_screenshot(path: str | Path, *, width: int = 1400, height: int = 1000) -> Path:
    """Write the screenshot to ``path`` (PNG); RuntimeError without Chromium."""
    from playwright.sync_api import sync_playwright

    from teachapp.webapp.serve import start_teach_server

    executable = find_chromium()
    if executable is None:
        raise RuntimeError("chromium is missing")
    out = Path(path)
    with tempfile.TemporaryDirectory() as tmp:
        desc = RobotDescription()
        save_program(demo_program(desc), Path(tmp) / "pick_part.program.json")
        ts = start_teach_server(port=0, recordings_dir=Path(tmp), token=AccessToken(TOKEN))
        pw = sync_playwright().start()
        try:
            browser = pw.chromium.launch(executable_path=executable, args=list(CHROMIUM_FLAGS))
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(ts.control_url)
            t_end = time.monotonic() + 180.0
            while ts.app.gate.holder is None and time.monotonic() < t_end:
                time.sleep(0.1)
            cid = ts.app.gate.holder
            if cid is None:
                raise RuntimeError("the page did not take control with the link")
            ts.app.liveness.stop()  # a picture, not a safety check (see bench/web.py)
            panel = ts.app.program
            # Fold the panels above the editor, unfold the editor (clicks on their titles).
            folded = ("Control", "Teach", "Task actions", "Singularities", "Live plot")
            for title in (*folded, "Arrows and colours", "Program"):
                page.get_by_text(title, exact=True).first.dispatch_event("click", timeout=180_000)
            panel.open("pick_part", cid, None)
            panel.select(1)
            time.sleep(SETTLE_S)
            page.add_style_tag(content="[class*=Notification-root] { display: none !important; }")
            time.sleep(1.0)
            out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(out), timeout=180_000)
            browser.close()
        finally:
            pw.stop()
            ts.close()
    return out


if __name__ == "__main__":
    print(editor_screenshot(sys.argv[1] if len(sys.argv) > 1 else "program_editor.png"))
