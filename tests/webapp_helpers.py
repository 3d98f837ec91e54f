"""Helpers shared by the viser-level web app tests (no browser)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
import urllib.request
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from teachapp.safety.access import AccessToken
from teachapp.webapp.serve import TeachServer, start_teach_server

WAIT_S = 30.0  # [s] longest wait for anything (websockets' own keepalive would take 20-40 s)


def wait_until(cond: Callable[[], Any], what: str, timeout_s: float = WAIT_S) -> None:
    """Poll ``cond`` every 2 ms until it is true; fail naming ``what`` after ``timeout_s``."""
    t_end = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > t_end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.002)


def module_server(
    token: str, liveness_deadline_s: float | None = None
) -> Callable[..., Iterator[TeachServer]]:
    """A module-scoped ``ts`` fixture: one ``teachapp serve`` for the module (port 0,
    loopback, simulated robot in its control process) with the access token ``token``;
    ``liveness_deadline_s`` as :func:`start_teach_server`'s (None: the production deadline).

    Use as ``ts = module_server(TOKEN)`` at a test module's top level."""

    @pytest.fixture(scope="module")
    def ts(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TeachServer]:
        extra = {} if liveness_deadline_s is None else {"liveness_deadline_s": liveness_deadline_s}
        server = start_teach_server(
            port=0,
            recordings_dir=tmp_path_factory.mktemp("recordings"),
            token=AccessToken(token),
            **extra,
        )
        yield server
        server.close()

    return ts


class FakeClient:
    """Stands in for viser's ClientHandle: collects toasts (titles and bodies) and downloads."""

    def __init__(self, client_id: int) -> None:
        self.client_id = client_id
        self.toasts: list[str] = []
        self.toast_bodies: list[str] = []
        self.downloads: list[tuple[str, bytes]] = []

    def add_notification(self, title: str, body: str, **_: Any) -> None:
        self.toasts.append(title)
        self.toast_bodies.append(body)

    def send_file_download(self, name: str, content: bytes) -> None:
        self.downloads.append((name, content))


def wait_ticks(ts: TeachServer, n: int = 50, timeout_s: float = WAIT_S) -> None:
    """Wait until the control loop ran ``n`` more ticks."""
    start = ts.session.n_ticks
    t_end = time.monotonic() + timeout_s
    while ts.session.n_ticks < start + n:
        if time.monotonic() > t_end:
            raise AssertionError("the control loop is not ticking")
        time.sleep(0.005)


def tick_after(ts: TeachServer, n: int = 3, timeout_s: float = WAIT_S) -> Any:
    """A tick computed at least ``n`` control periods after every request sent so far was
    applied in the control process (the simulated sensor reads the previous period's force, so
    a release shows one tick later).

    Requests (a hand release, a halt) travel on one ordered pipe to one command thread: once a
    call returns, the earlier ones are applied, so the ticks after that call's answer saw them."""
    first = ts.session.last_tick()
    t_after_ns = (0 if first is None else first.t_ns) + round(n * 1e9 / ts.session.rate_hz)
    t_end = time.monotonic() + timeout_s
    while True:
        tick = ts.session.last_tick()
        if tick is not None and tick.t_ns >= t_after_ns:
            return tick
        if time.monotonic() > t_end:
            raise AssertionError("the control loop is not ticking")
        time.sleep(0.002)


def gui_input(handle: Any, value: Any, client: FakeClient) -> None:
    """A browser's input into a viser GUI handle: the new value, then every callback with the
    client (as viser delivers it; a button group's value is the button pressed)."""
    handle._impl.value = value
    event = type("E", (), {"client_id": client.client_id, "client": client, "target": handle})()
    for cb in handle._impl.update_cb:
        cb(event)


def run_serve_until_ready(
    args: list[str], *, check_url: bool, while_running: Callable[[str], None] | None = None
) -> str:
    """Start `teachapp serve ARGS`, read its output up to the Ctrl-C line, optionally GET the
    URL and call ``while_running(output)``, stop it with SIGINT; returns the output (exit code
    0 checked)."""
    cmd = [sys.executable, "-m", "teachapp", "serve", *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line)
            if "Ctrl-C" in line:
                break
        text = "".join(lines)
        url = next(w for w in text.split() if w.startswith("http://127.0.0.1:"))
        assert "control token: " in text
        if check_url:
            with urllib.request.urlopen(url, timeout=10) as response:
                assert response.status == 200
        if while_running is not None:
            while_running(text)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            code = proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()  # a failed test leaves no server running
            proc.wait(10)
            raise
    assert code == 0, "".join(lines)
    return text
