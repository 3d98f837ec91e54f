"""The cost of ``serve --foxglove`` to the control loop: the same session with the Foxglove
server off and on, in one run (part of ``teachapp bench web``).

Set-up, twice (off, then on): a session (control process at 500 Hz, simulated robot) with the
hand driven along a slow circle so every topic changes; with the server on, one websocket client
(``foxglove.sdk.v1.1``, as the app) subscribed to every topic reads everything. Printed: the
control loop's lateness both ways (median, p99, max, missed deadlines) with the platform floor
over the same seconds, the ratio of the p99s, and, with the server on, the messages and bytes
the client got per second, the time of one ``Channel.log`` (median, p99: what the tap's thread
spends per message) and the records the tap dropped. The publishing runs in the serve process,
the ticks in the control process: what it can cost a tick is CPU taken from the machine.

Numbers only, never asserted.
"""

from __future__ import annotations

import json
import math
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from teachapp.bench.platform_probe import PlatformProbe, ProbeStats

_SUBPROTOCOL = "foxglove.sdk.v1.1"


@dataclass
class _Run:
    stats: Any
    floor: ProbeStats | None
    messages: int = 0
    bytes: int = 0
    log_s: tuple[float, ...] = ()
    dropped: int = 0
    elapsed_s: float = 0.0


class _Reader(threading.Thread):
    """A websocket client subscribed to every advertised channel, counting what arrives."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        from websockets.sync.client import connect

        self.ws = connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=[_SUBPROTOCOL],  # type: ignore[list-item]
            max_size=None,
            open_timeout=5,
        )
        self.messages = 0
        self.bytes = 0

    def run(self) -> None:
        try:
            for frame in self.ws:
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg.get("op") == "advertise":
                        subs = [{"id": c["id"], "channelId": c["id"]} for c in msg["channels"]]
                        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif frame[:1] == b"\x01":
                    self.messages += 1
                    self.bytes += len(frame)
        except Exception:
            return

    def close(self) -> None:
        self.ws.close()
        self.join(timeout=5)


def _circle(session: Any, stop: threading.Event, radius_m: float = 0.05) -> None:
    """Drive the hand along a slow horizontal circle about the TCP (50 Hz target updates)."""
    tick = session.last_tick()
    if tick is None:
        return
    centre = np.asarray(tick.tcp_position_world_m, dtype=float)
    t0 = time.monotonic()
    while not stop.wait(0.02):
        phase = 2 * math.pi * 0.2 * (time.monotonic() - t0)  # [rad] 0.2 Hz
        session.hand.set_target(
            centre + radius_m * np.array([math.cos(phase) - 1, math.sin(phase), 0])
        )
    session.hand.release()


def _measure(duration_s: float, foxglove: bool) -> _Run:
    from teachapp.kinematics.mobile_manipulator import RobotDescription
    from teachapp.live.foxglove_transport import FoxgloveOptions, FoxgloveTransport
    from teachapp.webapp.session import TeachSession, serve_default_params

    with tempfile.TemporaryDirectory() as tmp:
        session = TeachSession(RobotDescription(), serve_default_params(), recordings_dir=Path(tmp))
        transport = reader = None
        stop = threading.Event()
        walker = threading.Thread(target=_circle, args=(session, stop), daemon=True)
        try:
            if foxglove:
                transport = FoxgloveTransport(FoxgloveOptions(port=0), measure=True)
                session.add_live_transport(transport)
            session.start()
            time.sleep(0.5)
            if transport is not None:
                reader = _Reader(transport.port)
                reader.start()
            walker.start()
            time.sleep(1.0)  # warm-up: the client subscribed, the hand moving
            m0 = (reader.messages, reader.bytes) if reader else (0, 0)
            if transport is not None:
                transport.stats.log_s.clear()
            probe = PlatformProbe(duration_s).start()
            session.reset_stats()
            t0 = time.perf_counter()
            time.sleep(duration_s)
            stats = session.stats()
            elapsed = time.perf_counter() - t0
            run = _Run(stats, probe.result(), elapsed_s=elapsed)
            if reader is not None and transport is not None:
                run.messages = reader.messages - m0[0]
                run.bytes = reader.bytes - m0[1]
                run.log_s = tuple(transport.stats.log_s)
                run.dropped = session.live.dropped if session.live is not None else 0
            return run
        finally:
            stop.set()
            if walker.is_alive():
                walker.join(timeout=2)
            if reader is not None:
                reader.close()
            session.close()


def measure_foxglove_cost(duration_s: float) -> tuple[_Run, _Run]:
    """(off, on): the control loop without and with the Foxglove server, ``duration_s`` each."""
    return _measure(duration_s, foxglove=False), _measure(duration_s, foxglove=True)


def print_foxglove_cost(off: _Run, on: _Run, jitter_line: Any) -> None:
    """The lines of the module docstring (``jitter_line(name, stats)``: bench web's format)."""
    for name, run in (("foxglove off (hand moving)", off), ("foxglove on, 1 client", on)):
        print(jitter_line(name, run.stats))
        if run.floor is not None:
            print(run.floor.line("  platform floor, same time"))
    if off.stats.lateness_p99_s > 0:
        ratio = on.stats.lateness_p99_s / off.stats.lateness_p99_s
        print(f"{'  ratio p99 lateness':<28} {ratio:.2f}× with the Foxglove server on")
    if on.elapsed_s > 0:
        print(
            f"{'  the client received':<28} {on.messages / on.elapsed_s:.0f} messages/s, "
            f"{on.bytes / on.elapsed_s / 1e3:.0f} kB/s (every topic subscribed)"
        )
    if on.log_s:
        us = sorted(v * 1e6 for v in on.log_s)
        print(
            f"{'  Channel.log':<28} median {float(np.median(us)):.1f} µs  p99 "
            f"{float(np.percentile(us, 99)):.1f} µs  max {us[-1]:.0f} µs per message "
            f"(the tap's thread, serve process); tap records dropped: {on.dropped}"
        )
