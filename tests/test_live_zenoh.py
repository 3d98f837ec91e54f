"""ROS 2 over Zenoh: what a ROS 2 machine on rmw_zenoh_cpp would see of a running session.

No ROS here: an independent Zenoh session on loopback stands in for the ROS 2 side. It
subscribes to the data keys written out by hand from rmw_zenoh's layout, with the type hash
computed by ``rosbags`` from the schema text; it decodes the attachments with Zenoh's own
deserialiser and the payloads with ``rosbags``, and compares them with the recording.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
import time
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import xxhash
import zenoh
import zenoh.ext as zext
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.live.tap import LIVE_CHANNELS, LiveSample
from teachapp.live.zenoh_transport import ZenohOptions, ZenohTransport
from teachapp.recording.topics import TOPICS
from teachapp.webapp.session import TeachSession, serve_default_params

DOMAIN = 17  # not 0: nothing else on this machine speaks it
LATCHED = {"/robot_description", "/tf_static"}


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _open(mode: str, *, listen: str | None = None, connect: str | None = None) -> zenoh.Session:
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", "false")
    if listen:
        config.insert_json5("listen/endpoints", json.dumps([listen]))
    if connect:
        config.insert_json5("connect/endpoints", json.dumps([connect]))
    return zenoh.open(config)


def _rosbags_store():
    """A typestore of every channel's type, parsed by rosbags from the schema text."""
    store = get_typestore(Stores.EMPTY)
    for channel in LIVE_CHANNELS:
        store.register(get_types_from_msg(channel.schema_text, channel.schema_name))
    return store


STORE = _rosbags_store()


def _key(topic: str) -> str:
    """rmw_zenoh's data key, written out: <domain>/<topic>/<pkg>::msg::dds_::<Type>_/<hash>."""
    schema = next(c.schema_name for c in LIVE_CHANNELS if c.topic == topic)
    pkg, _, short = schema.split("/")
    return f"{DOMAIN}{topic}/{pkg}::msg::dds_::{short}_/{STORE.hash_rihs01(schema)}"


@dataclass
class Received:
    key: str
    payload: bytes
    attachment: bytes | None
    received_ns: int


class Collector:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.by_key: dict[str, list[Received]] = defaultdict(list)

    def __call__(self, sample: zenoh.Sample) -> None:
        att = sample.attachment
        r = Received(
            str(sample.key_expr),
            bytes(sample.payload.to_bytes()),
            None if att is None else bytes(att.to_bytes()),
            time.time_ns(),
        )
        with self.lock:
            self.by_key[r.key].append(r)

    def get(self, key: str) -> list[Received]:
        with self.lock:
            return list(self.by_key[key])


@dataclass
class Live:
    router: zenoh.Session
    observer: zenoh.Session
    session: TeachSession
    transport: ZenohTransport
    collector: Collector
    started_ns: int
    recording: Path


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    """A router (rmw_zenohd's stand-in), the session publishing through it as a client, an
    observer subscribed before the first tick, and a recording of one second."""
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    router = _open("router", listen=endpoint)
    observer = _open("client", connect=endpoint)
    collector = Collector()
    subscribers = [observer.declare_subscriber(_key(t.name), collector) for t in TOPICS]
    tmp = tmp_path_factory.mktemp("live")
    session = TeachSession(RobotDescription(), serve_default_params(), recordings_dir=tmp)
    transport = ZenohTransport(ZenohOptions(domain_id=DOMAIN, connect=(endpoint,)))
    session.add_live_transport(transport)
    started_ns = time.time_ns()
    try:
        session.start()
        session.start_recording("zenoh")
        time.sleep(0.4)
        session.mark_waypoint("live")
        session.log_event("live_test", "an event of the web side")
        time.sleep(0.6)
        recording = session.stop_recording()
        assert recording is not None
        time.sleep(0.3)  # the tap's last samples
        yield Live(router, observer, session, transport, collector, started_ns, recording)
    finally:
        session.close()
        for s in subscribers:
            s.undeclare()
        observer.close()
        router.close()


def _recorded(path: Path, topic: str) -> dict[int, bytes]:
    """log time [ns] → the message the recording holds on ``topic``."""
    with path.open("rb") as f:
        return {
            m.log_time: bytes(m.data)
            for _, channel, m in make_reader(f).iter_messages(topics=[topic])
        }


@pytest.mark.parametrize(
    ("topic", "schema"),
    [
        ("/joint_states", "sensor_msgs/msg/JointState"),
        ("/teach/state", "teachapp_msgs/msg/ControllerState"),
    ],
)
def test_samples_are_the_recordings_bytes(live: Live, topic: str, schema: str) -> None:
    """Every sample on the rmw_zenoh data key decodes with rosbags, and each tick inside the
    recording equals byte for byte the recorded message with the same stamp; the live rate is
    the forwarded one (every 10th tick of 500 Hz)."""
    samples = live.collector.get(_key(topic))
    recorded = _recorded(live.recording, topic)
    assert len(samples) > 30
    matched = 0
    for s in samples:
        msg = STORE.deserialize_cdr(s.payload, schema)
        t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if min(recorded) <= t_ns <= max(recorded):
            assert s.payload == recorded[t_ns], f"tick {t_ns}: not the recorded bytes"
            matched += 1
    forwarded = [t for t in sorted(recorded) if t % 20_000_000 == 0]  # every 10th 2 ms tick
    assert matched >= len(forwarded) - 1 > 30


def test_every_topic_is_published(live: Live) -> None:
    """The per-tick topics, /teach/markers and the latched topics all reach their data keys."""
    for topic in ("/tf", "/odom", "/wrench", "/teach/feedback_wrench", "/teach/markers", *LATCHED):
        assert live.collector.get(_key(topic)), f"nothing on {topic}"


@pytest.mark.parametrize(
    ("topic", "schema"),
    [
        ("/teach/waypoints", "teachapp_msgs/msg/Waypoint"),
        ("/teach/events", "rcl_interfaces/msg/Log"),
    ],
)
def test_waypoints_and_events_are_the_recordings_bytes(live: Live, topic: str, schema: str) -> None:
    """The waypoint marked and the event logged while recording arrive once each, with the
    bytes the recording holds for them."""
    recorded = set(_recorded(live.recording, topic).values())
    samples = [s.payload for s in live.collector.get(_key(topic))]
    assert samples
    matched = [p for p in samples if p in recorded]
    if topic == "/teach/waypoints":
        assert len(samples) == len(matched) == 1
        assert STORE.deserialize_cdr(samples[0], schema).label == "live"
    else:
        texts = [STORE.deserialize_cdr(p, schema).msg for p in matched]
        assert texts.count("an event of the web side") == 1


def test_attachments(live: Live) -> None:
    """Each sample carries rmw_zenoh's attachment (Jazzy ≥ 0.2.4, Kilted, Rolling): int64
    sequence from 1 rising by 1, int64 source time between start and receipt, a 16-byte GID
    constant per publisher and different between publishers."""
    gids = {}
    for topic in ("/joint_states", "/teach/state", "/robot_description"):
        samples = live.collector.get(_key(topic))
        decoded = [
            zext.z_deserialize(
                tuple[zext.Int64, zext.Int64, list[zext.UInt8]], zenoh.ZBytes(s.attachment)
            )
            for s in samples
        ]
        assert [seq for seq, _, _ in decoded] == list(range(1, len(samples) + 1))
        for (_, stamp_ns, _), s in zip(decoded, samples, strict=True):
            assert live.started_ns <= stamp_ns <= s.received_ns
        topic_gids = {bytes(gid) for _, _, gid in decoded}
        assert len(topic_gids) == 1 and len(next(iter(topic_gids))) == 16
        gids[topic] = topic_gids.pop()
    assert len(set(gids.values())) == len(gids)


def _tokens(session: zenoh.Session) -> list[str]:
    return [str(r.ok.key_expr) for r in session.liveliness().get(f"@ros2_lv/{DOMAIN}/**") if r.ok]


def _parse_qos(text: str) -> dict[str, str]:
    """rmw_zenoh's QoS field: rel:dur:hist,depth:dl_s,dl_ns:ls_s,ls_ns:lv,lease_s,lease_ns."""
    rel, dur, hist, deadline, lifespan, liveliness = text.split(":")
    history, depth = hist.split(",")
    assert len(deadline.split(",")) == len(lifespan.split(",")) == 2
    assert len(liveliness.split(",")) == 3
    return {"reliability": rel, "durability": dur, "history": history, "depth": depth}


def test_liveliness_tokens(live: Live) -> None:
    """A liveliness query finds the node token and one publisher token per topic with the
    right type, hash and a parseable QoS; the attachment's GID is the XXH3-128 of the token."""
    tokens = [t.split("/") for t in _tokens(live.observer)]
    nodes = [t for t in tokens if t[5] == "NN"]
    publishers = {t[9].replace("%", "/"): t for t in tokens if t[5] == "MP"}
    assert len(nodes) == 1
    admin, domain, zid, nid, eid, _, enclave, ns, name = nodes[0]
    assert (admin, domain, nid, eid, enclave, ns, name) == (
        "@ros2_lv",
        str(DOMAIN),
        "0",
        "0",
        "%",
        "%",
        "teachapp",
    )
    assert set(publishers) == {t.name for t in TOPICS}
    for topic in TOPICS:
        parts = publishers[topic.name]
        assert len(parts) == 13 and parts[2] == zid and parts[6:9] == ["%", "%", "teachapp"]
        pkg, _, short = topic.type_name.split("/")
        assert parts[10] == f"{pkg}::msg::dds_::{short}_"
        assert parts[11] == STORE.hash_rihs01(topic.type_name)
        qos = _parse_qos(parts[12])
        assert qos["reliability"] == ""  # rmw_zenoh's default: reliable
        if topic.latched:
            assert (qos["durability"], qos["depth"]) == ("1", "1")  # transient local, 1
        else:
            assert (qos["durability"], qos["depth"]) == ("", "10")  # volatile, 10
    sample = live.collector.get(_key("/joint_states"))[0]
    gid = sample.attachment[-16:] if sample.attachment else b""
    token = "/".join(publishers["/joint_states"])
    assert gid == xxhash.xxh3_128_intdigest(token.encode()).to_bytes(16, "little")


def test_a_late_subscriber_gets_the_latched_topics(live: Live) -> None:
    """An advanced subscriber with late-publisher detection (what rmw_zenoh declares for a
    transient-local subscription), declared long after they were published, receives
    /robot_description and /tf_static, the same bytes as the first subscriber."""
    late = Collector()
    subs = [
        zext.declare_advanced_subscriber(
            live.observer,
            _key(topic),
            late,
            history=zext.HistoryConfig(detect_late_publishers=True),
        )
        for topic in sorted(LATCHED)
    ]
    try:
        t_end = time.monotonic() + 30.0
        while time.monotonic() < t_end and not all(late.get(_key(t)) for t in LATCHED):
            time.sleep(0.02)
        for topic in LATCHED:
            got = late.get(_key(topic))
            assert got, f"{topic}: nothing for the late subscriber"
            assert got[0].payload == live.collector.get(_key(topic))[0].payload
        description = late.get(_key("/robot_description"))[0].payload
        assert "<robot" in STORE.deserialize_cdr(description, "std_msgs/msg/String").data
        tf_static = late.get(_key("/tf_static"))[0].payload
        assert STORE.deserialize_cdr(tf_static, "tf2_msgs/msg/TFMessage").transforms
    finally:
        for s in subs:
            s.undeclare()


def test_tokens_disappear_when_the_session_closes(live: Live) -> None:
    """Closing the session (what `serve` does on Ctrl-C) withdraws every token of the node
    while the router stays up."""
    assert _tokens(live.observer)
    live.session.close()
    t_end = time.monotonic() + 30.0
    while _tokens(live.observer) and time.monotonic() < t_end:
        time.sleep(0.05)
    assert _tokens(live.observer) == []


def test_the_in_process_router_takes_ros_nodes(tmp_path: Path) -> None:
    """Without --zenoh-connect the transport is the router: a peer connecting to its port (as
    a ROS 2 node connects to rmw_zenohd) sees the node and gets a latched sample late."""
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    transport = ZenohTransport(ZenohOptions(domain_id=DOMAIN, listen=(endpoint,)))
    try:
        transport.advertise(LIVE_CHANNELS)
        channel = next(c for c in LIVE_CHANNELS if c.topic == "/robot_description")
        cdr = b"\x00\x01\x00\x00\x06\x00\x00\x00<urdf\x00"
        transport.publish(LiveSample(channel, 0, cdr))
        peer = _open("peer", connect=endpoint)
        try:
            assert any(t.split("/")[5] == "NN" for t in _tokens(peer))
            got = Collector()
            sub = zext.declare_advanced_subscriber(
                peer, _key("/robot_description"), got,
                history=zext.HistoryConfig(detect_late_publishers=True),
            )  # fmt: skip
            t_end = time.monotonic() + 30.0
            while not got.get(_key("/robot_description")) and time.monotonic() < t_end:
                time.sleep(0.02)
            assert [r.payload for r in got.get(_key("/robot_description"))] == [cdr]
            sub.undeclare()
        finally:
            peer.close()
    finally:
        transport.close()


def test_serve_with_an_unreachable_router_is_one_line_and_exit_2(tmp_path: Path) -> None:
    """`serve --ros2 --zenoh-connect` to a port nobody listens on: exit 2 and one readable
    line (no Zenoh source path, no traceback), before the page or the robot start."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    done = subprocess.run(
        [sys.executable, "-m", "teachapp", "serve", "--port", "0", "--ros2",
         "--zenoh-connect", endpoint, "--recordings", str(tmp_path)],
        capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    errors = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(errors) == 1 and errors[0].startswith("teachapp: error: cannot start"), errors
    assert endpoint in errors[0] and "Traceback" not in done.stderr and ".rs" not in errors[0]
    assert "starting" in done.stdout and "open http" not in done.stdout
