"""A port scan of `teachapp serve` prints no traceback into the operator's terminal, and a
page closed while it loads prints no warning.

A real `teachapp serve --port 0` in a subprocess; raw TCP connections that close without a
request (a port scan, a health check), one that sends bytes that are not HTTP, and viser
websocket clients that open the page and close it at once (while the server still builds its
panel). The oracle is the server's stderr: no traceback, at most one line per failed
handshake, no warning about messages to the closed pages, and the server still answers HTTP
afterwards. The filter is also checked directly on log records.
"""

from __future__ import annotations

import logging
import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import msgspec
import viser
from websockets.sync.client import connect

from teachapp.bench.silent_loss import camera_message
from teachapp.cli.handshake_noise import HANDSHAKE_LOGGER, HandshakeNoiseFilter

VISER = f"viser-v{viser.__version__}"  # the websocket subprotocol of viser's client


def _record(exc: BaseException | None, msg: str = "opening handshake failed") -> logging.LogRecord:
    info = (type(exc), exc, exc.__traceback__) if exc is not None else None
    return logging.LogRecord(HANDSHAKE_LOGGER, logging.ERROR, __file__, 1, msg, (), info)


def _chained(outer: Exception, inner: BaseException) -> Exception:
    try:
        try:
            raise inner
        except BaseException as exc:
            raise outer from exc
    except Exception as exc:
        return exc


def test_filter_drops_closed_connections_and_folds_other_failures_into_one_line() -> None:
    """A handshake that failed because the peer closed (EOFError, reset) is dropped; one
    that failed on garbage becomes one line without exc_info; other records pass as they are."""
    f = HandshakeNoiseFilter()
    assert not f.filter(_record(_chained(ValueError("did not receive"), EOFError("closed"))))
    assert not f.filter(_record(_chained(ValueError("x"), ConnectionResetError(104, "reset"))))
    garbage = _record(_chained(ValueError("did not receive a valid HTTP request"), ValueError()))
    assert f.filter(garbage)
    assert garbage.exc_info is None and "\n" not in garbage.getMessage()
    assert "did not receive a valid HTTP request" in garbage.getMessage()
    other = _record(RuntimeError("boom"), msg="connection handler failed")
    assert f.filter(other) and other.exc_info is not None


def test_serve_prints_no_traceback_for_a_port_scan(tmp_path: Path) -> None:
    """Connect-and-close five times, send one non-HTTP line and close five pages as they load
    on a running `teachapp serve`: stderr holds no traceback, at most one line about the
    handshake and no warning; the page still loads."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "teachapp", "serve", "--port", "0", "--recordings", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=tmp_path,
    )
    try:
        port = None
        deadline = time.monotonic() + 180
        assert proc.stdout is not None
        while port is None and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            found = re.search(r"open http://[^:/\s]+:(\d+)", line)
            if found:
                port = int(found.group(1))
        assert port is not None, "serve did not print its URL"
        for _ in range(5):
            socket.create_connection(("127.0.0.1", port), timeout=5).close()
        with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
            s.sendall(b"\x16\x03\x01 not http at all\r\n\r\n")
            time.sleep(0.5)
        for i in range(5):  # a page that closes while the server builds its panel
            ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[VISER], max_size=None)
            ws.send(msgspec.msgpack.encode(camera_message().as_serializable_dict()))
            time.sleep(0.002 * i)
            ws.close()
        time.sleep(1.5)  # let the server log what it logs
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=30) as page:
            assert page.status == 200
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
    assert "Traceback" not in err, err
    handshake_lines = [line for line in err.splitlines() if "handshake" in line]
    assert len(handshake_lines) <= 1, err
    assert "Warning" not in err, err
