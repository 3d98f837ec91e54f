"""``teachapp bench web`` (its silent-loss part): how fast a silently lost operator connection
releases the hand (:mod:`teachapp.webapp.liveness`).

Example::

    teachapp bench web            # includes 20 simulated network losses
    python -c "from teachapp.bench.silent_loss import measure_silent_loss; measure_silent_loss(5)"

A silent loss on one machine: :class:`FreezableProxy` stops forwarding in both directions
without closing either socket, between the server and :class:`ViserPeer`, a websocket client
that speaks viser's protocol and answers pings as a browser's network stack does. Printed:
freeze → hand released (median, max) and, as the baseline measured in the same run, the healthy
ping round trip through the same proxy. Numbers only, never asserted.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import statistics
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

from teachapp.webapp.liveness import PING_PERIOD_S, PONG_DEADLINE_S


class FreezableProxy:
    """A TCP proxy on 127.0.0.1 that can stop forwarding in both directions without closing
    either socket (a silent network loss), and resume (the network is back).

    Runs its own asyncio loop in a thread; :attr:`loop` also serves :class:`ViserPeer`."""

    CHUNK = 65536  # [bytes] one read

    def __init__(self, target_port: int, target_host: str = "127.0.0.1") -> None:
        self.target_host = target_host
        self.target_port = int(target_port)
        self.loop = asyncio.new_event_loop()
        self.port = 0
        self._frozen = threading.Event()
        self._server: asyncio.Server | None = None
        self._writers: list[asyncio.StreamWriter] = []
        self._thread = threading.Thread(target=self.loop.run_forever, name="proxy", daemon=True)

    def start(self) -> int:
        """Listen; returns the port to connect to instead of the target's."""
        self._thread.start()
        self._server = self.run(asyncio.start_server(self._accept, "127.0.0.1", 0))
        self.port = int(self._server.sockets[0].getsockname()[1])
        return self.port

    def run(self, coro: Any, timeout_s: float = 10.0) -> Any:
        """Run a coroutine on the proxy's loop from another thread; its result."""
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(timeout=timeout_s)

    def freeze(self) -> float:
        """Stop forwarding now; returns the time (``time.monotonic()`` [s])."""
        self._frozen.set()
        return time.monotonic()

    def thaw(self) -> None:
        """Forward again (what was held back is delivered, as TCP would after a stall)."""
        self._frozen.clear()

    def close(self) -> None:
        async def shut() -> None:
            for w in self._writers:
                w.close()
            if self._server is not None:
                self._server.close()
            others = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
            for task in others:  # the pumps, a peer's reader: end them before the loop stops
                task.cancel()
            await asyncio.gather(*others, return_exceptions=True)

        try:
            self.run(shut(), timeout_s=2.0)
        finally:
            self.loop.call_soon_threadsafe(self.loop.stop)
            self._thread.join(timeout=2.0)

    async def _accept(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        up_reader, up_writer = await asyncio.open_connection(self.target_host, self.target_port)
        self._writers += [writer, up_writer]
        await asyncio.gather(
            self._pump(reader, up_writer), self._pump(up_reader, writer), return_exceptions=True
        )

    async def _pump(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            while True:
                while self._frozen.is_set():  # neither read nor write: the peers see silence
                    await asyncio.sleep(0.001)
                data = await reader.read(self.CHUNK)
                if not data:
                    break
                while self._frozen.is_set():  # frozen while reading: hold this chunk back
                    await asyncio.sleep(0.001)
                writer.write(data)
                await writer.drain()
        finally:
            writer.close()


class ViserPeer:
    """A websocket client speaking viser's protocol (its version subprotocol, msgpack messages)
    that reads and drops every message from the server; its websockets library answers pings
    as a browser's network stack does."""

    def __init__(
        self, loop: asyncio.AbstractEventLoop, port: int, keep: frozenset[str] = frozenset()
    ) -> None:
        """``keep``: names of server → client message types to decode and keep in
        :attr:`kept` (e.g. ``{"NotificationShowMessage"}``); all others are dropped unread."""
        self.loop = loop
        self.port = int(port)
        self.keep = keep
        self.kept: list[dict[str, Any]] = []
        self.connection: Any = None
        self._reader: concurrent.futures.Future[None] | None = None

    def connect(self, timeout_s: float = 10.0) -> None:
        import viser
        import websockets.asyncio.client
        from websockets.typing import Subprotocol

        async def open_() -> Any:
            return await websockets.asyncio.client.connect(
                f"ws://127.0.0.1:{self.port}",
                subprotocols=[Subprotocol(f"viser-v{viser.__version__}")],
                max_size=None,
                ping_interval=None,  # only the server pings
            )

        self.connection = asyncio.run_coroutine_threadsafe(open_(), self.loop).result(timeout_s)
        self._reader = asyncio.run_coroutine_threadsafe(self._drain(), self.loop)
        self.send_camera()

    def send(self, message: Any, timeout_s: float = 5.0) -> None:
        """Send one of viser's client → server messages (``viser._messages``), as its browser
        client encodes them (msgpack of the message's dict)."""
        import msgspec

        raw = msgspec.msgpack.encode(message.as_serializable_dict())
        asyncio.run_coroutine_threadsafe(self.connection.send(raw), self.loop).result(timeout_s)

    def send_camera(self) -> None:
        """The camera report with which viser counts a client as connected (it then appears in
        ``get_clients()`` and the connect callbacks run)."""
        self.send(camera_message())

    async def _drain(self) -> None:
        try:
            async for raw in self.connection:
                if self.keep and isinstance(raw, bytes):
                    self.kept += [m for m in decode_viser_batch(raw) if m["type"] in self.keep]
        except Exception:
            pass

    def close(self) -> None:
        if self.connection is None:
            return
        try:
            asyncio.run_coroutine_threadsafe(self.connection.close(), self.loop).result(2.0)
        except Exception:
            pass
        self.connection = None


def camera_message() -> Any:
    """A browser's first camera report: viser registers a client when it arrives."""
    from viser import _messages

    return _messages.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0),
        position=(2.0, -2.0, 2.0),
        fov=1.0,
        near=0.01,
        far=100.0,
        image_height=480,
        image_width=640,
        look_at=(0.0, 0.0, 0.5),
        up_direction=(0.0, 0.0, 1.0),
    )


def decode_viser_batch(raw: bytes) -> list[dict[str, Any]]:
    """The messages (dicts with a ``"type"``) of one server → client websocket message of
    viser 1.1.1: two little-endian uint64 sizes, zstd-compressed msgpack, binary buffers."""
    import msgspec
    import zstandard

    size = int.from_bytes(raw[:8], "little")
    n_compressed = int.from_bytes(raw[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[16 : 16 + n_compressed], size)
    messages = msgspec.msgpack.decode(inner).get("messages", ())
    return [m for m in messages if isinstance(m, dict) and "type" in m]


def _released(app: Any, n_lost: int) -> bool:
    """The watchdog saw loss ``n_lost + 1`` and the app has let go of the hand."""
    done = len(app.liveness.losses) > n_lost and app.gate.holder is None
    return bool(done and not app.session.hand.holding)


def wait_for(cond: Callable[[], bool], timeout_s: float, what: str) -> None:
    """Poll ``cond`` every 0.5 ms; raise :class:`TimeoutError` naming ``what`` after
    ``timeout_s`` [s]."""
    t_end = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > t_end:
            raise TimeoutError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(0.0005)


@dataclass(frozen=True)
class SilentLossFigures:
    """Freeze → hand released [ms] over the freezes, and the healthy round trip [ms]."""

    delays_ms: list[float]
    rtt_ms: list[float]
    period_s: float
    deadline_s: float


def measure_silent_loss(
    n_freezes: int = 20,
    *,
    period_s: float = PING_PERIOD_S,
    deadline_s: float = PONG_DEADLINE_S,
    verbose: bool = True,
) -> SilentLossFigures:
    """``teachapp serve`` in-process (simulated robot, no token), one websocket client through
    a :class:`FreezableProxy`, holding the hand; ``n_freezes`` times: freeze the proxy, time
    until the watchdog released the hand, thaw, take control again. Prints median and max of
    freeze → released [ms] and the healthy ping round trip through the proxy (the baseline)."""
    import tempfile
    from pathlib import Path

    import numpy as np

    from teachapp.webapp.serve import start_teach_server

    delays_ms: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        ts = start_teach_server(port=0, recordings_dir=Path(tmp), token=None)
        ts.app.liveness.set_timing(period_s, deadline_s)
        proxy = FreezableProxy(ts.server.get_port())
        peer = ViserPeer(proxy.loop, proxy.start())
        try:
            before = set(ts.server.get_clients())
            peer.connect()
            wait_for(lambda: set(ts.server.get_clients()) - before != set(), 10.0, "the client")
            (client_id,) = set(ts.server.get_clients()) - before
            time.sleep(1.0)  # the first scene has gone through
            watchdog = ts.app.liveness
            for i in range(n_freezes):
                tick = ts.session.view.latest
                position = np.zeros(3) if tick is None else tick.tcp_position_world_m
                ts.app.take_control(client_id)
                ts.app.drag_hand(client_id, position, None, "start")
                time.sleep(0.2 + 0.013 * i)  # healthy pings; freezes fall at varied phases
                n_lost = len(watchdog.losses)
                t_freeze = proxy.freeze()
                wait_for(partial(_released, ts.app, n_lost), 5.0, "the hand to be released")
                delays_ms.append((time.monotonic() - t_freeze) * 1e3)
                proxy.thaw()
                if verbose:
                    print(f"  freeze {i + 1}/{n_freezes}: released after {delays_ms[-1]:.1f} ms")
            rtt_ms = [r * 1e3 for r in watchdog.stats.rtt_s]
        finally:
            peer.close()
            proxy.close()
            ts.close()
    figures = SilentLossFigures(delays_ms, rtt_ms, period_s, deadline_s)
    if verbose:
        print_silent_loss(figures)
    return figures


def print_silent_loss(f: SilentLossFigures) -> None:
    """The figures of :func:`measure_silent_loss`, one line each."""
    bound_ms = (f.period_s + f.deadline_s) * 1e3
    print(
        f"silent loss → hand released over {len(f.delays_ms)} freezes: "
        f"median {statistics.median(f.delays_ms):.1f} ms, max {max(f.delays_ms):.1f} ms "
        f"(ping every {f.period_s * 1e3:.0f} ms, pong deadline {f.deadline_s * 1e3:.0f} ms, "
        f"bound period + deadline = {bound_ms:.0f} ms; websockets' own keepalive: up to 40 s)"
    )
    if f.rtt_ms:
        rtt = sorted(f.rtt_ms)
        p99 = rtt[min(len(rtt) - 1, int(0.99 * len(rtt)))]
        print(
            f"healthy ping round trip through the proxy: median {statistics.median(rtt):.2f} ms, "
            f"p99 {p99:.2f} ms, max {rtt[-1]:.2f} ms over {len(rtt)} pings "
            f"(ratio deadline / p99 = {f.deadline_s * 1e3 / max(p99, 1e-6):.0f})"
        )
