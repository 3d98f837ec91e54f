"""The live topics in the Foxglove app: a :class:`~teachapp.live.tap.LiveTransport` on the
``foxglove-sdk`` websocket server (``teachapp serve --foxglove [--foxglove-port PORT]``).

::

    LiveTap thread ─▶ FoxgloveTransport.publish(sample) ─▶ Channel.log(CDR, log_time)
                                                              │ (per-client queue; a slow
    Foxglove app ◀── ws://HOST:PORT (foxglove.sdk.v1, v1.1) ◀─┘  client loses the oldest)

- **Channels**: one per live channel, with the recording's schema (``ros2msg``, the same text
  as the MCAP schema record) and ``cdr`` encoding, so the app decodes the live topics with the
  same code, panels and layouts as a recording. The SDK negotiates both subprotocols
  (``foxglove.sdk.v1``; ``foxglove.sdk.v1.1`` advertises the schemas apart, by id).
- **Latched topics** (``/robot_description``, ``/tf_static``): the last sample of each is kept
  and sent to every client that subscribes later, to that client only (``sink_id``: the
  SDK delivers a message logged with a client's id to that client alone).
- **Meshes**: the ``package://`` mesh URIs the robot description names are served to the
  app (the protocol's asset request); any other URI is refused.
- **Read only**: the server advertises no capability that lets a client write (no client
  publishing, parameters or services): a client can subscribe and ask for meshes, nothing else.
- **Never blocks**: ``Channel.log`` hands the bytes to the SDK's per-client queues
  (``message_backlog_size``); a client that cannot keep up loses its oldest messages.
"""

from __future__ import annotations

import collections
import ipaddress
import threading
import time
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import foxglove
from foxglove import Channel, Context, Schema
from foxglove.websocket import ChannelView, Client, ClientChannel, ServerListener

from teachapp.errors import InvalidInputError, LiveError
from teachapp.kinematics.visual import resolve_mesh_filename
from teachapp.live.tap import LiveChannel, LiveSample
from teachapp.recording.messages import decode_string
from teachapp.recording.topics import MESSAGE_ENCODING, SCHEMA_ENCODING, TOPIC_ROBOT_DESCRIPTION

DEFAULT_PORT = 8765  # the Foxglove app's default for a "Foxglove WebSocket" connection
LOOPBACK_HOST = "127.0.0.1"
REMOTE_HOST = "0.0.0.0"  # every interface: --allow-remote
DEFAULT_BACKLOG_MESSAGES = 1024
"""Messages queued per client before the oldest is dropped (≈ 3 s of the 50 Hz ticks)."""
SERVER_NAME = "teachapp"


@dataclass(frozen=True, slots=True)
class FoxgloveOptions:
    """Where the Foxglove server listens (``teachapp serve --foxglove [--foxglove-port PORT]``)."""

    port: int = DEFAULT_PORT
    """TCP port [-]; 0 picks a free one (the tests)."""
    host: str = LOOPBACK_HOST
    """Bind address: loopback, or every interface with ``--allow-remote``."""
    backlog_messages: int = DEFAULT_BACKLOG_MESSAGES

    def __post_init__(self) -> None:
        if not 0 <= self.port <= 65535:
            raise InvalidInputError(f"--foxglove-port must be in 0..65535, got {self.port}")
        try:
            ipaddress.ip_address(self.host)
        except ValueError:
            raise InvalidInputError(f"Foxglove host {self.host!r} must be an IP address") from None
        if self.backlog_messages < 1:
            raise InvalidInputError("the Foxglove backlog must hold at least one message")

    @staticmethod
    def for_serve(port: int | None, *, allow_remote: bool) -> FoxgloveOptions:
        """The options of ``--foxglove [--foxglove-port PORT]`` (None: :data:`DEFAULT_PORT`),
        with or without ``--allow-remote``."""
        host = REMOTE_HOST if allow_remote else LOOPBACK_HOST
        return FoxgloveOptions(port=DEFAULT_PORT if port is None else port, host=host)

    @property
    def loopback(self) -> bool:
        return ipaddress.ip_address(self.host).is_loopback


def mesh_assets(urdf: str) -> dict[str, Path]:
    """URI → local file of every mesh the URDF names that exists on this machine
    (``package://example-robot-data/…`` through
    :func:`~teachapp.kinematics.visual.resolve_mesh_filename`); the only files served."""
    try:
        root = ET.fromstring(urdf)
    except ET.ParseError:
        return {}
    assets: dict[str, Path] = {}
    for mesh in root.iter("mesh"):
        uri = mesh.get("filename")
        if not uri:
            continue
        path = Path(resolve_mesh_filename(uri))
        if path.is_file():
            assets[uri] = path
    return assets


@dataclass(slots=True)
class FoxgloveStats:
    published: int = 0
    """Samples logged to the SDK (each goes to every subscribed client)."""
    latched_sent: int = 0
    """Latched samples sent to a client that subscribed after they were published."""
    assets_served: int = 0
    assets_refused: int = 0
    client_writes_refused: int = 0
    """Client advertisements or messages that reached the listener (none should: read only)."""
    log_s: collections.deque[float] = field(
        default_factory=lambda: collections.deque(maxlen=100_000)
    )
    """Duration of the last ``Channel.log`` calls [s] (kept only with ``measure=True``: the
    benchmark)."""


class FoxgloveTransport:
    """Publishes the live channels to the Foxglove app over its websocket protocol (module
    docstring). Starts the server at construction (:class:`LiveError` if the port is taken).

    ``assets``: URI → file to serve (default: the meshes of the robot description, learnt
    from its latched sample). ``measure=True`` keeps the duration of each log in :attr:`stats`.
    """

    def __init__(
        self,
        options: FoxgloveOptions,
        *,
        assets: Mapping[str, Path] | None = None,
        measure: bool = False,
    ) -> None:
        self.options = options
        self._measure = measure
        self._assets: dict[str, Path] = dict(assets or {})
        self._assets_from_description = assets is None
        self._lock = threading.Lock()  # channels, latched samples, assets
        self._context = Context()
        self._channels: dict[str, Channel] = {}
        self._channel_topics: dict[int, str] = {}
        self._latched: dict[str, LiveSample] = {}
        self._closed = False
        self.stats = FoxgloveStats()
        try:
            self.server = foxglove.start_server(
                name=SERVER_NAME,
                host=options.host,
                port=options.port,
                capabilities=[],  # read only: no client publishing, parameters or services
                server_listener=_Listener(self),
                asset_handler=self._asset,
                context=self._context,
                message_backlog_size=options.backlog_messages,
            )
        except RuntimeError as exc:  # FoxgloveError: the port is taken, the host is not ours
            raise LiveError(
                f"cannot start the Foxglove server on {options.host}:{options.port}: {exc}"
            ) from None

    @property
    def port(self) -> int:
        """The port the server listens on (the one picked for port 0)."""
        return int(self.server.port)

    @property
    def url(self) -> str:
        host = LOOPBACK_HOST if self.options.host == REMOTE_HOST else self.options.host
        return f"ws://{host}:{self.port}"

    # --- LiveTransport -------------------------------------------------------------------
    def advertise(self, channels: Sequence[LiveChannel]) -> None:
        """One SDK channel per live channel: its ROS 2 schema and ``cdr`` encoding."""
        with self._lock:
            if self._closed:
                return
            for channel in channels:
                schema = Schema(
                    name=channel.schema_name,
                    encoding=SCHEMA_ENCODING,
                    data=channel.schema_text.encode(),
                )
                sdk_channel = Channel(
                    channel.topic,
                    schema=schema,
                    message_encoding=MESSAGE_ENCODING,
                    context=self._context,
                )
                self._channels[channel.topic] = sdk_channel
                self._channel_topics[sdk_channel.id()] = channel.topic

    def publish(self, sample: LiveSample) -> None:
        """Log the sample's CDR to the subscribed clients; a latched one is also kept for
        later subscribers. Never waits for a client."""
        topic = sample.channel.topic
        sdk_channel = self._channels.get(topic)
        if sdk_channel is None or self._closed:
            return
        if sample.channel.latched:
            with self._lock:
                self._latched[topic] = sample
                if topic == TOPIC_ROBOT_DESCRIPTION and self._assets_from_description:
                    self._assets = mesh_assets(decode_string(sample.cdr))
        t0 = time.perf_counter() if self._measure else 0.0
        sdk_channel.log(sample.cdr, log_time=max(sample.t_ns, 0))
        if self._measure:
            self.stats.log_s.append(time.perf_counter() - t0)
        self.stats.published += 1

    def close(self) -> None:
        """Stop the server (clients are disconnected); idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            channels = list(self._channels.values())
        self.server.stop()
        for sdk_channel in channels:
            sdk_channel.close()

    # --- the server's callbacks (the SDK's threads) ----------------------------------------
    def _on_subscribe(self, client_id: int, channel_id: int) -> None:
        """A late subscriber of a latched topic gets its last sample, alone."""
        topic = self._channel_topics.get(channel_id)
        if topic is None:
            return
        with self._lock:
            sample = self._latched.get(topic)
            sdk_channel = self._channels.get(topic)
            if sample is None or sdk_channel is None or self._closed:
                return
            sdk_channel.log(sample.cdr, log_time=max(sample.t_ns, 0), sink_id=client_id)
            self.stats.latched_sent += 1

    def _asset(self, uri: str) -> bytes | None:
        """The bytes of a mesh the robot description names; None (refused) for anything else."""
        with self._lock:
            path = self._assets.get(uri)
        if path is None:
            self.stats.assets_refused += 1
            return None
        try:
            data = path.read_bytes()
        except OSError:
            self.stats.assets_refused += 1
            return None
        self.stats.assets_served += 1
        return data


class _Listener(ServerListener):
    """The SDK's ``ServerListener``: subscriptions go to the transport; any client write is
    counted and ignored (the server advertises no capability for it). The other callbacks keep
    the protocol's defaults (nothing)."""

    def __init__(self, transport: FoxgloveTransport) -> None:
        self._transport = transport

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self._transport._on_subscribe(int(client.id), int(channel.id))

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        return None

    def on_client_advertise(self, client: Client, channel: ClientChannel) -> None:
        self._transport.stats.client_writes_refused += 1

    def on_message_data(self, client: Client, client_channel_id: int, data: bytes) -> None:
        self._transport.stats.client_writes_refused += 1


def foxglove_text(transport: FoxgloveTransport, tick_rate_hz: float) -> str:
    """The line ``serve --foxglove`` prints: how to open the live view in the app."""
    reach = (
        "this machine only"
        if transport.options.loopback
        else "every interface (--allow-remote; clients are read only)"
    )
    return (
        f"Foxglove: open a Foxglove WebSocket connection to {transport.url} ({reach}); "
        f"the per-tick topics at {tick_rate_hz:g} Hz, the recording's schemas (docs/foxglove.md)"
    )
