"""``teachapp serve --record NAME``: recording from the start; SIGINT finishes it as Ctrl-C
does (a complete, readable MCAP under its final name, no ``.part`` left)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from teachapp.recording.reader import load_recording
from tests.ur_emulator_helpers import REPO


def test_sigint_finishes_the_recording_of_serve_record(tmp_path: Path) -> None:
    """serve --record demo on the simulator, SIGINT after about a second of recording: exit
    0, ``demo.mcap`` loads without allow_truncated, holds ticks spanning that second, and no
    unfinished part is left."""
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "teachapp",
            "serve",
            "--port",
            "0",
            "--record",
            "demo",
            "--recordings",
            str(tmp_path),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1"},
    )
    lines: list[str] = []
    recording = threading.Event()

    def read() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line.rstrip("\n"))
            if "Ctrl-C to stop" in line:
                recording.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert recording.wait(120.0), "\n".join(lines)
        assert any("recording → " in line for line in lines), lines
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(60.0) == 0, "\n".join(lines)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10.0)
    reader.join(5.0)
    saved = [line for line in lines if "recording saved:" in line]
    assert saved, "\n".join(lines)
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == ["demo.mcap"], files
    rec = load_recording(tmp_path / "demo.mcap")
    assert len(rec.ticks) > 100
    span_s = (rec.ticks[-1].t_ns - rec.ticks[0].t_ns) * 1e-9
    assert span_s >= 0.5
