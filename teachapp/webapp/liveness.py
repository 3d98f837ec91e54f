"""Liveness of the operator's connection: a silently lost browser releases the hand fast.

A closed page is seen at once (viser's disconnect callback). A connection that dies without
closing (cable pulled, Wi-Fi gone, laptop lid shut) sends nothing: the websockets library
notices it only at its keepalive timeout (viser 1.1.1 serves with the defaults, a ping every
20 s and 20 s to answer). Meanwhile the operator's spring hand would keep pulling the robot.

Data flow::

    viser's event loop (the thread that serves the websockets)
      └─ LivenessWatchdog._watch(), one task:
           every period_s:   holder = ControlGate.holder ──▶ its ServerConnection (viser's
                             private WebsockServer._live_connections)
                             ── websocket PING ──▶ browser (answered by its network stack)
           pong within deadline_s of the ping  ─▶ alive, next ping at t_ping + period_s
           no pong by then (or the ping could not even be written)
                             ─▶ on_lost(client_id, why) (TeachApp.operator_lost: gate
                                released, hand released, robot halted, everybody told)

Bound: the last sign of life is the last pong, at the latest just before the next ping is
sent, so the hand is released at most ``period_s + deadline_s`` (defaults 25 + 60 = 85 ms)
after it, plus the event loop's lag. The deadline runs from the moment the ping is written to
the socket, and verdicts are taken after the loop has read its sockets, so a busy loop delays
a verdict but does not invent one: a pong that arrived while the loop was busy is seen before
the deadline's timer runs.

The connection is not closed on a loss: when the network comes back the page keeps running as
a watcher and its role text says why control was lost; the hand comes back only with
*Take control* again (the gate was released). A false alarm (a network stall longer than
``deadline_s``, or a ping queued behind a large message to the holder) therefore costs one
click, never motion.

Fail-soft: the connections live in viser's private state. If their shape is not what
:func:`find_viser_connections` expects, the watchdog logs once, does nothing, and the app keeps
today's behaviour (a closed page still releases the hand; a silent loss only after websockets'
own timeout).

The measuring tools (a TCP proxy that can stop forwarding without closing either socket, the only
way to produce a silent loss on one machine, and a bare viser client) are in
:mod:`teachapp.bench.silent_loss`.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import logging
import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from teachapp.errors import InvalidInputError

PING_PERIOD_S = 0.025  # [s] one ping to the holder's browser every 25 ms
PONG_DEADLINE_S = 0.060  # [s] its pong must arrive within 60 ms of the ping
STOP_TIMEOUT_S = 1.0  # [s] longest wait for the watchdog task to end

# Where viser 1.1.1 keeps the live websocket connections: ViserServer._websock_server
# (a viser.infra.WebsockServer) ._live_connections (dict[int, ServerConnection]) and its
# ._background_event_loop (the asyncio loop serving them).
VISER_WEBSOCK_ATTR = "_websock_server"
VISER_CONNECTIONS_ATTR = "_live_connections"
VISER_LOOP_ATTR = "_background_event_loop"

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ViserConnections:
    """viser's live websocket connections, by client id, and the loop that serves them."""

    by_client_id: Mapping[int, Any]
    loop: asyncio.AbstractEventLoop


def find_viser_connections(server: Any) -> ViserConnections | str:
    """The live connections of a running ``viser.ViserServer``, or a text saying what in viser's
    private state is not as expected (an upgrade changed it)."""
    websock = getattr(server, VISER_WEBSOCK_ATTR, None)
    if websock is None:
        return f"viser server has no {VISER_WEBSOCK_ATTR}"
    connections = getattr(websock, VISER_CONNECTIONS_ATTR, None)
    if not isinstance(connections, Mapping):
        return f"viser's {VISER_WEBSOCK_ATTR} has no {VISER_CONNECTIONS_ATTR} mapping"
    loop = getattr(websock, VISER_LOOP_ATTR, None)
    if not isinstance(loop, asyncio.AbstractEventLoop):
        return f"viser's {VISER_WEBSOCK_ATTR} has no running {VISER_LOOP_ATTR}"
    return ViserConnections(connections, loop)


@dataclass(frozen=True)
class LossReport:
    """One lost holder: when the watchdog decided (``time.monotonic()`` [s]) and why."""

    client_id: int
    why: str
    t_lost_s: float
    t_ping_sent_s: float
    t_last_pong_s: float | None
    pings: int
    """Pings sent so far (:attr:`LivenessStats.pings`) when the loss was decided."""


@dataclass
class LivenessStats:
    """Counters of the watchdog (benchmark, tests)."""

    pings: int = 0
    pongs: int = 0
    rtt_max_s: float = 0.0
    rtt_s: list[float] = field(default_factory=list)
    """The last round-trip times [s] (at most :data:`RTT_KEEP`)."""


RTT_KEEP = 2000


class _ShapeError(Exception):
    """viser's connection object is not what the watchdog expects (stops the watchdog)."""


class LivenessWatchdog:
    """Pings the control holder's websocket; calls ``on_lost(client_id, why)`` on a missed pong.

    ``holder()`` returns the client id holding control (or None); it is called on viser's
    event loop and must return at once. ``on_lost`` runs in a thread of its own (it may block:
    stopping the robot waits for the control process), once per loss.
    """

    def __init__(
        self,
        server: Any,
        *,
        holder: Callable[[], int | None],
        on_lost: Callable[[int, str], Any],
        period_s: float = PING_PERIOD_S,
        deadline_s: float = PONG_DEADLINE_S,
    ) -> None:
        self.server = server
        self.set_timing(period_s, deadline_s)
        self._holder = holder
        self._on_lost = on_lost
        self.stats = LivenessStats()
        self.losses: list[LossReport] = []
        self.inactive_reason: str | None = None
        """Why the watchdog does not run (viser's private state not as expected), or None."""
        self._future: concurrent.futures.Future[None] | None = None
        self._last_pong_s: float | None = None

    def set_timing(self, period_s: float, deadline_s: float) -> None:
        """Ping every ``period_s`` [s], pong due within ``deadline_s`` [s] (from the next ping
        on). Both finite, in 0.001..60 s."""
        for name, value in (("period_s", period_s), ("deadline_s", deadline_s)):
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise InvalidInputError(f"liveness {name} must be a finite time [s], got {value!r}")
            if not 0.001 <= value <= 60.0:
                raise InvalidInputError(f"liveness {name} must be in 0.001..60 s, got {value!r}")
        self.period_s = float(period_s)
        self.deadline_s = float(deadline_s)

    @property
    def active(self) -> bool:
        return self._future is not None and not self._future.done()

    def start(self) -> bool:
        """Start the watchdog task on viser's event loop; False (logged once) when viser's
        private state is not as expected: then nothing runs and nothing breaks."""
        if self.active:
            return True
        found = find_viser_connections(self.server)
        if isinstance(found, str):
            self._inactive(found)
            return False
        self.inactive_reason = None
        self._connections = found.by_client_id
        self._future = asyncio.run_coroutine_threadsafe(self._watch(), found.loop)
        self._loop = found.loop
        return True

    def stop(self) -> None:
        """End the task (idempotent; also fine after the server stopped)."""
        future, self._future = self._future, None
        if future is None or future.done():
            return
        try:
            self._loop.call_soon_threadsafe(future.cancel)
            future.result(timeout=STOP_TIMEOUT_S)
        except (RuntimeError, concurrent.futures.CancelledError, TimeoutError):
            pass  # the loop is closed or the task ended: nothing left to stop

    def _inactive(self, reason: str) -> None:
        if self.inactive_reason is None:
            log.warning(
                "teachapp: operator liveness watchdog off (%s); a silently lost browser is "
                "noticed only at the websocket keepalive timeout",
                reason,
            )
        self.inactive_reason = reason

    # --- the task on viser's event loop ---------------------------------------------------
    async def _watch(self) -> None:
        loop = asyncio.get_running_loop()
        watched: int | None = None
        while True:
            try:
                watched = await self._check(loop, watched)
            except asyncio.CancelledError:
                raise
            except _ShapeError:
                return
            except Exception as exc:  # never let the watchdog die silently
                log.exception("teachapp: liveness watchdog step failed: %r", exc)
                await asyncio.sleep(self.period_s)

    async def _check(self, loop: asyncio.AbstractEventLoop, watched: int | None) -> int | None:
        """One ping of the holder (or one idle period); returns the client id watched."""
        client_id = self._holder()
        connection = None if client_id is None else self._connections.get(client_id)
        if client_id is None or connection is None:  # nobody holds, or viser is closing it
            await asyncio.sleep(self.period_s)
            return None
        if client_id != watched:  # a new holder: its life starts now
            self._last_pong_s = None
        why, t_sent = await self._ping(connection)
        if why and self._holder() == client_id:
            report = LossReport(
                client_id, why, time.monotonic(), t_sent, self._last_pong_s, self.stats.pings
            )
            self.losses.append(report)
            # Its own thread: stopping the robot may wait for the control process, and
            # viser's event loop must go on serving every browser meanwhile.
            threading.Thread(
                target=self._report, args=(client_id, why), name="operator-lost", daemon=True
            ).start()
        await asyncio.sleep(max(0.0, t_sent + self.period_s - loop.time()))
        return client_id

    def _report(self, client_id: int, why: str) -> None:
        try:
            self._on_lost(client_id, why)
        except Exception as exc:
            log.exception("teachapp: handling the lost operator failed: %r", exc)

    async def _ping(self, connection: Any) -> tuple[str, float]:
        """One ping: ("", t_written) when its pong came within ``deadline_s`` of the moment the
        ping was written to the socket (loop time [s]), else (why not, t_written)."""
        loop = asyncio.get_running_loop()
        ping = getattr(connection, "ping", None)
        if ping is None:
            self._inactive("viser's connection object has no ping()")
            raise _ShapeError
        self.stats.pings += 1
        written: list[float] = []

        async def send() -> Any:
            written.append(loop.time())  # the same step as the write: no await in between
            return await ping()  # writes the ping, then waits if the send buffer is full

        sending = loop.create_task(send())
        # The deadline runs from the write, not from here: a busy loop that starts the task
        # late must not eat into it.
        while not sending.done():
            t_ref = written[0] if written else loop.time()
            remaining = t_ref + self.deadline_s - loop.time()
            if remaining <= 0.0:
                sending.cancel()
                return f"the network took no data for {self.deadline_s * 1e3:.0f} ms", t_ref
            await asyncio.wait({sending}, timeout=remaining)
        t_written = written[0]
        if sending.cancelled() or sending.exception() is not None:
            return "", t_written  # closed meanwhile: viser's disconnect callback handles it
        pong = sending.result()
        await asyncio.wait({pong}, timeout=max(t_written + self.deadline_s - loop.time(), 0.0))
        # Decide on the future's state, not on which timer fired first: the loop reads its
        # sockets before it runs due timers, so a pong that came in time is seen here even
        # when the loop was busy at the deadline.
        if not pong.done():
            return f"no answer from the browser within {self.deadline_s * 1e3:.0f} ms", t_written
        if pong.cancelled() or pong.exception() is not None:
            return "", t_written  # the connection closed: viser's disconnect callback
        rtt = float(pong.result())
        self._last_pong_s = time.monotonic()
        self.stats.pongs += 1
        self.stats.rtt_max_s = max(self.stats.rtt_max_s, rtt)
        if len(self.stats.rtt_s) >= RTT_KEEP:
            del self.stats.rtt_s[: RTT_KEEP // 2]
        self.stats.rtt_s.append(rtt)
        return "", t_written


__all__ = [
    "PING_PERIOD_S",
    "PONG_DEADLINE_S",
    "LivenessWatchdog",
    "LossReport",
    "ViserConnections",
    "find_viser_connections",
]
