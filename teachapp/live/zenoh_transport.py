"""The live topics on ROS 2 over Zenoh: a :class:`~teachapp.live.tap.LiveTransport` that
publishes each sample the way rmw_zenoh_cpp does (:mod:`teachapp.live.rmw_zenoh`).

::

    LiveTap thread ─▶ ZenohTransport.publish(sample) ─▶ put(key, CDR, attachment)   (drops when
                                                          │                          congested)
    ROS 2 machine (rmw_zenoh_cpp) ◀── Zenoh router ◀──────┘
      ros2 topic list / echo, rviz2, ros2 bag record

- **Session**: a Zenoh *client* of the router given in ``connect`` (rmw_zenoh's ``rmw_zenohd``
  on the robot PC, ``tcp/HOST:7447``); with none, this session *is* the router, listening on
  ``listen`` (loopback port 7447 by default, where ROS 2 nodes on this machine look for
  ``rmw_zenohd``). Timestamping is on, as in rmw_zenoh's configuration.
- **Graph**: a node token (``/teachapp``) and one publisher token per channel, declared by
  :meth:`advertise`, withdrawn by :meth:`close`: ``ros2 node list`` and ``ros2 topic list``
  show them while ``serve`` runs.
- **Publishers**: congestion control *drop* and reliable, as rmw_zenoh's for a keep-last
  topic; latched channels (transient local) are Zenoh advanced publishers with a cache of one
  sample, publisher detection and sporadic heartbeats (500 ms), so a late ROS 2 subscriber
  (rmw_zenoh's advanced subscriber with late-publisher detection) gets the last one.
- **Samples**: the channel's CDR bytes, unchanged, with the attachment (sequence from 1, the
  system clock at publishing, the publisher's GID).
"""

from __future__ import annotations

import json
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import zenoh
import zenoh.ext as zext

from teachapp.errors import InvalidInputError, LiveError
from teachapp.live.rmw_zenoh import (
    RmwNode,
    channel_qos,
    check_domain_id,
    data_keyexpr,
    encode_attachment,
    entity_gid,
)
from teachapp.live.tap import LiveChannel, LiveSample
from teachapp.live.type_hash import type_hash_rihs01

ROUTER_PORT = 7447  # rmw_zenohd's port
LOOPBACK_LISTEN: tuple[str, ...] = (f"tcp/127.0.0.1:{ROUTER_PORT}", f"tcp/[::1]:{ROUTER_PORT}")
"""Where the in-process router listens by default: this machine only, IPv4 and IPv6 (ROS 2
nodes look for ``tcp/localhost:7447``, which may resolve to either); IPv4 alone where the
machine has no IPv6 loopback."""
REMOTE_LISTEN: tuple[str, ...] = (f"tcp/[::]:{ROUTER_PORT}",)
"""Where it listens with ``--allow-remote``: every interface (rmw_zenohd's default)."""
LATCHED_HEARTBEAT_S = 0.5  # [s] sporadic heartbeat of a latched publisher (rmw_zenoh's)
CONNECT_TIMEOUT_MS = 3000  # [ms] how long a client looks for its router before giving up


@dataclass(frozen=True, slots=True)
class ZenohOptions:
    """How the transport reaches ROS 2 (``teachapp serve --ros2 …``)."""

    domain_id: int = 0
    """ROS domain id (``--ros-domain-id``, ``ROS_DOMAIN_ID``)."""
    connect: tuple[str, ...] = ()
    """Router endpoints to connect to as a client (``tcp/HOST:7447``); empty: run a router."""
    listen: tuple[str, ...] = LOOPBACK_LISTEN
    """Endpoints of the in-process router (used only when ``connect`` is empty)."""
    node_name: str = "teachapp"
    namespace: str = "/"

    def __post_init__(self) -> None:
        check_domain_id(self.domain_id)
        for endpoint in (*self.connect, *self.listen):
            if "/" not in endpoint:
                raise InvalidInputError(
                    f"Zenoh endpoint {endpoint!r} must look like tcp/HOST:PORT (e.g. "
                    "tcp/192.168.1.10:7447)"
                )

    def session_config(self) -> zenoh.Config:
        """The Zenoh configuration: client of ``connect``, or a router on ``listen``."""
        config = zenoh.Config()
        if self.connect:
            config.insert_json5("mode", json.dumps("client"))
            config.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
            config.insert_json5("scouting/timeout", json.dumps(CONNECT_TIMEOUT_MS))
        else:
            config.insert_json5("mode", json.dumps("router"))
            config.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        config.insert_json5("scouting/multicast/enabled", "false")  # as rmw_zenoh's
        config.insert_json5("timestamping/enabled", "true")
        return config


def _open(options: ZenohOptions) -> zenoh.Session:
    """The session of ``options``; the default loopback router falls back to IPv4 alone when
    the IPv6 loopback cannot be bound."""
    try:
        return zenoh.open(options.session_config())
    except zenoh.ZError:
        if options.connect or options.listen != LOOPBACK_LISTEN:
            raise
    return zenoh.open(replace(options, listen=LOOPBACK_LISTEN[:1]).session_config())


@dataclass(slots=True)
class _Publisher:
    """One declared channel: its Zenoh publisher, liveliness token, GID and sequence."""

    publisher: Any
    token: Any
    keyexpr: str
    liveliness_key: str
    gid: bytes
    sequence: int = 0


@dataclass(slots=True)
class ZenohStats:
    published: int = 0
    """Samples put (a put with congestion control *drop* may still be dropped downstream)."""
    errors: int = 0
    """Puts that raised (a closed session)."""
    put_s: deque[float] = field(default_factory=lambda: deque(maxlen=100_000))
    """Duration of the last puts [s] (kept only with ``measure=True``: the benchmark)."""


class ZenohTransport:
    """Publishes the live channels on ROS 2 through Zenoh (module docstring).

    Opens the session at construction (:class:`LiveError` if the router cannot be reached or
    the port is taken). ``measure=True`` keeps the duration of each put in :attr:`stats`.
    """

    def __init__(self, options: ZenohOptions, *, measure: bool = False) -> None:
        self.options = options
        self._measure = measure
        try:
            self.session = _open(options)
        except zenoh.ZError as exc:
            where = (
                f"the Zenoh router at {', '.join(options.connect)}"
                if options.connect
                else f"a Zenoh router on {', '.join(options.listen)}"
            )
            reason = str(exc).split(" at /", 1)[0].rstrip(" .!")  # without Zenoh's source path
            raise LiveError(f"cannot start {where}: {reason}") from None
        self.node = RmwNode(
            options.domain_id,
            str(self.session.info.zid()),
            name=options.node_name,
            namespace=options.namespace,
        )
        self._lock = threading.Lock()
        self._node_token: Any = None
        self._publishers: dict[str, _Publisher] = {}
        self._closed = False
        self.stats = ZenohStats()

    @property
    def router_mode(self) -> bool:
        """This session is the router (no ``connect`` given)."""
        return not self.options.connect

    def publisher_keys(self) -> dict[str, str]:
        """Topic → data key expression of each advertised channel."""
        return {topic: p.keyexpr for topic, p in self._publishers.items()}

    # --- LiveTransport -------------------------------------------------------------------
    def advertise(self, channels: Sequence[LiveChannel]) -> None:
        """The node token, then per channel a publisher and its token (entity ids 1, 2, …)."""
        with self._lock:
            if self._closed:
                return
            session = self.session
            self._node_token = session.liveliness().declare_token(self.node.node_token())
            for entity_id, channel in enumerate(channels, start=self.node.node_id + 1):
                type_hash = type_hash_rihs01(channel.schema_name)
                qos = channel_qos(channel)
                key = data_keyexpr(self.options.domain_id, channel, type_hash)
                publisher: zext.AdvancedPublisher | zenoh.Publisher
                if channel.latched:
                    publisher = zext.declare_advanced_publisher(
                        session, key,
                        congestion_control=zenoh.CongestionControl.DROP,
                        reliability=zenoh.Reliability.RELIABLE,
                        cache=zext.CacheConfig(qos.depth),
                        publisher_detection=True,
                        sample_miss_detection=zext.MissDetectionConfig(
                            heartbeat=None, sporadic_heartbeat=LATCHED_HEARTBEAT_S
                        ),
                    )  # fmt: skip
                else:
                    publisher = session.declare_publisher(
                        key,
                        congestion_control=zenoh.CongestionControl.DROP,
                        reliability=zenoh.Reliability.RELIABLE,
                    )
                lv_key = self.node.publisher_token(entity_id, channel, type_hash, qos)
                token = session.liveliness().declare_token(lv_key)
                self._publishers[channel.topic] = _Publisher(
                    publisher, token, key, lv_key, entity_gid(lv_key)
                )

    def publish(self, sample: LiveSample) -> None:
        """Put the sample's CDR with its attachment; never waits for the network (drop)."""
        pub = self._publishers.get(sample.channel.topic)
        if pub is None or self._closed:
            return
        with self._lock:
            if self._closed:
                return
            pub.sequence += 1
            attachment = encode_attachment(pub.sequence, time.time_ns(), pub.gid)
            t0 = time.perf_counter() if self._measure else 0.0
            try:
                pub.publisher.put(sample.cdr, attachment=attachment)
            except zenoh.ZError:
                self.stats.errors += 1
                return
            if self._measure:
                self.stats.put_s.append(time.perf_counter() - t0)
            self.stats.published += 1

    def close(self) -> None:
        """Withdraw the tokens (the graph forgets the node), undeclare, close; idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            for pub in self._publishers.values():
                for entity in (pub.token, pub.publisher):
                    try:
                        entity.undeclare()
                    except zenoh.ZError:
                        pass
            if self._node_token is not None:
                try:
                    self._node_token.undeclare()
                except zenoh.ZError:
                    pass
            self.session.close()


def ros2_text(options: ZenohOptions, tick_rate_hz: float) -> str:
    """The line ``serve --ros2`` prints: where ROS 2 finds the topics."""
    where = (
        f"a client of the Zenoh router at {', '.join(options.connect)}"
        if options.connect
        else f"a Zenoh router on {', '.join(options.listen)} (ROS 2 nodes using rmw_zenoh_cpp "
        "connect to it as to rmw_zenohd)"
    )
    return (
        f"ROS 2 topics (rmw_zenoh conventions, domain {options.domain_id}) as node "
        f"/{options.node_name}: {where}; the per-tick topics at {tick_rate_hz:g} Hz"
    )
