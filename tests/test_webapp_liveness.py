"""A silently lost operator connection releases the hand (issue #5).

One ``teachapp serve`` per module (port 0, loopback, simulated robot in its control process,
a known token). Each test connects a real websocket client speaking viser's protocol THROUGH a
TCP proxy that can freeze: stop forwarding in both directions without closing either socket,
which is what a pulled cable or a dead Wi-Fi looks like to the server. The client takes control
and drags the hand with viser's own messages (token text, button click, gizmo drag), as the
browser does. Headless Chromium does the same in test_browser_app.py (its network stack
answers pings while its page is busy).

Latencies are counted in pings, never in wall-clock time; the measured delay is printed
(``-s``) and benchmarked by :func:`teachapp.bench.silent_loss.measure_silent_loss`.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterator

import numpy as np
import pytest
from viser import _messages
from webapp_helpers import WAIT_S, module_server, wait_until

from teachapp.bench.silent_loss import FreezableProxy, ViserPeer
from teachapp.errors import InvalidInputError
from teachapp.webapp import liveness
from teachapp.webapp.liveness import (
    LivenessWatchdog,
    ViserConnections,
    find_viser_connections,
)
from teachapp.webapp.serve import TeachServer

TOKEN = "liveness-token-7"
BUSY_PAGE_JS = "ms => { const t = performance.now(); while (performance.now() - t < ms) {} }"
ts = module_server(TOKEN)


class Operator:
    """A real websocket client through a freezable proxy, and its client id on the server."""

    def __init__(
        self, ts: TeachServer, *, proxied: bool = True, keep: frozenset[str] = frozenset()
    ):
        self.ts = ts
        self.proxy = FreezableProxy(ts.server.get_port())
        port = self.proxy.start() if proxied else ts.server.get_port()
        if not proxied:
            self.proxy.start()  # only its loop serves the client
        before = set(ts.server.get_clients())
        self.peer = ViserPeer(self.proxy.loop, port, keep=keep)
        self.peer.connect()
        wait_until(lambda: set(ts.server.get_clients()) - before, "the client to connect")
        (self.client_id,) = set(ts.server.get_clients()) - before
        wait_until(lambda: self.client_id in ts.app._panels, "the client's control panel")

    def take_control(self) -> None:
        """Type the token and press *Take control*, as the page sends them."""
        panel = self.ts.app._panels[self.client_id]
        assert panel.token is not None
        self.peer.send(_messages.GuiUpdateMessage(panel.token._impl.uuid, {"value": TOKEN}))
        self.peer.send(_messages.GuiUpdateMessage(panel.take._impl.uuid, {"value": True}))
        wait_until(lambda: self.ts.app.gate.holds(self.client_id), "control to be taken")

    def drag(self, offset_m: np.ndarray, start: bool = False) -> None:
        """Drag the gizmo to the tool's position + ``offset_m`` (viser's gizmo messages)."""
        tick = self.ts.session.view.latest
        p = np.zeros(3) if tick is None else np.asarray(tick.tcp_position_world_m)
        position = tuple(float(v) for v in p + offset_m)
        if start:
            self.peer.send(_messages.TransformControlsDragStartMessage("/hand"))
        self.peer.send(
            _messages.TransformControlsUpdateMessage("/hand", (1.0, 0.0, 0.0, 0.0), position)
        )

    def close(self) -> None:
        self.proxy.thaw()
        self.peer.close()
        self.proxy.close()


@pytest.fixture()
def operator(ts: TeachServer) -> Iterator[Operator]:
    ts.session.reset_protective_stop()  # also resumes after an operator stop
    op = Operator(ts)
    yield op
    op.close()
    ts.app.release_control(op.client_id)
    ts.session.release_hand()


def hold_hand(op: Operator) -> None:
    op.take_control()
    op.drag(np.array([0.05, 0.0, 0.0]), start=True)
    wait_until(lambda: op.ts.session.hand.holding, "the hand to hold")


def test_viser_keeps_connections_where_the_watchdog_looks(ts: TeachServer) -> None:
    """viser 1.1.1 keeps each live websocket (a websockets ServerConnection with an async
    ping) by client id, with its serving loop, where :func:`find_viser_connections` looks: a
    viser upgrade that moves them fails here, not silently in the field."""
    import websockets.asyncio.server

    op = Operator(ts, proxied=False)
    try:
        found = find_viser_connections(ts.server)
        assert isinstance(found, ViserConnections), found
        connection = found.by_client_id[op.client_id]
        assert isinstance(connection, websockets.asyncio.server.ServerConnection)
        assert found.loop.is_running()
        assert ts.app.liveness.active and ts.app.liveness.inactive_reason is None
    finally:
        op.close()


def test_frozen_connection_releases_hand_and_halts(ts: TeachServer) -> None:
    """Freezing the holder's network (no close, no data) releases the gate and the hand and
    halts the robot, decided at most two pings after the freeze, and the control loop records
    an ``operator_lost`` event; every other client gets a
    notification, the lost one's role text says why, and after the network is back its drags
    move nothing until it takes control again."""
    ts.session.reset_protective_stop()
    watcher = Operator(ts, proxied=False, keep=frozenset({"NotificationShowMessage"}))
    op = Operator(ts)
    try:
        hold_hand(op)
        wait_until(lambda: ts.app.liveness.stats.pongs > 3, "pongs through the proxy")
        assert not ts.session.halted
        n_lost, pings_at_freeze = len(ts.app.liveness.losses), ts.app.liveness.stats.pings
        t_freeze = op.proxy.freeze()
        wait_until(lambda: not ts.session.hand.holding, "the hand to be released")
        delay_ms = (time.monotonic() - t_freeze) * 1e3
        assert ts.app.gate.holder is None
        wait_until(lambda: ts.session.halted, "the robot to halt")
        wait_until(
            lambda: any(
                e.kind == "operator_lost" and "browser lost" in e.text
                for e in ts.session.recent_events
            ),
            "an operator_lost event from the control loop",
        )
        report = ts.app.liveness.losses[n_lost]
        assert report.client_id == op.client_id
        assert report.pings - pings_at_freeze <= 2
        print(f"\nfreeze → hand released: {delay_ms:.1f} ms ({report.why})")
        assert "released" in ts.app._panels[op.client_id].role.content
        assert report.why in ts.app._panels[op.client_id].role.content
        wait_until(
            lambda: any(
                m["props"]["title"] == "Operator connection lost" for m in watcher.peer.kept
            ),
            "the watcher's notification",
        )
        op.proxy.thaw()  # the network is back; the connection never closed
        op.drag(np.array([0.1, 0.0, 0.0]), start=True)
        op.drag(np.array([0.1, 0.0, 0.0]))
        time.sleep(0.2)
        assert not ts.session.hand.holding and ts.app.gate.holder is None
        hold_hand(op)  # taking control again gives the hand back
        assert "You hold control" in ts.app._panels[op.client_id].role.content
    finally:
        op.close()
        watcher.close()
        ts.app.release_control(op.client_id)


def test_healthy_connection_through_the_proxy_keeps_the_hand(
    ts: TeachServer, operator: Operator
) -> None:
    """A live connection through the same proxy, the hand dragged at ~30 Hz for 80 answered
    pings (2 s at the default period): no loss, the hand still held, the gate still taken."""
    hold_hand(operator)
    watchdog = ts.app.liveness
    n_lost, pongs = len(watchdog.losses), watchdog.stats.pongs
    t_end, k = time.monotonic() + WAIT_S, 0
    while watchdog.stats.pongs < pongs + 80 and len(watchdog.losses) == n_lost:
        k += 1
        operator.drag(np.array([0.05 + 0.02 * math.sin(0.1 * k), 0.0, 0.0]))
        time.sleep(0.033)
        assert time.monotonic() < t_end, "the watchdog stopped pinging"
    assert len(watchdog.losses) == n_lost, watchdog.losses[n_lost:]
    assert ts.session.hand.holding and ts.app.gate.holds(operator.client_id)


def test_fallback_without_viser_private_state(
    ts: TeachServer, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    """When viser's private state is not where expected, the watchdog does not start, says so
    once in the log, nothing raises, and a closed page still releases the hand and halts."""
    ts.app.liveness.stop()
    monkeypatch.setattr(liveness, "VISER_CONNECTIONS_ATTR", "_moved_by_an_upgrade")
    try:
        with caplog.at_level(logging.WARNING, logger=liveness.__name__):
            assert not ts.app.liveness.start()
            assert not ts.app.liveness.start()
        warnings = [r for r in caplog.records if "watchdog off" in r.getMessage()]
        assert len(warnings) == 1
        assert not ts.app.liveness.active
        assert "_moved_by_an_upgrade" in (ts.app.liveness.inactive_reason or "")
        ts.session.reset_protective_stop()
        op = Operator(ts)
        hold_hand(op)
        op.close()  # the page closes: viser's disconnect callback
        wait_until(lambda: not ts.session.hand.holding, "the hand to be released")
        wait_until(lambda: ts.session.halted, "the robot to halt")
        assert ts.app.gate.holder is None
    finally:
        monkeypatch.undo()
        assert ts.app.liveness.start()


def test_watchdog_timing_is_validated(ts: TeachServer) -> None:
    """Non-finite, zero or absurd ping periods and deadlines are refused with a message."""
    for period_s, deadline_s in ((math.nan, 0.06), (0.025, 0.0), (0.025, math.inf), (-1.0, 1.0)):
        with pytest.raises(InvalidInputError, match="liveness"):
            LivenessWatchdog(
                ts.server,
                holder=lambda: None,
                on_lost=lambda c, w: None,
                period_s=period_s,
                deadline_s=deadline_s,
            )
