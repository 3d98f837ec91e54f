"""Live in Foxglove: what the Foxglove app would see of a running session (``serve --foxglove``).

No Foxglove app here: plain websocket clients (``websockets``) speak the two subprotocols the
SDK negotiates (``foxglove.sdk.v1``: schemas inside each channel; ``foxglove.sdk.v1.1``: a
schemas table and a ``schemaId`` per channel), subscribe by hand-written JSON, split the binary
message frames by hand (0x01, subscription id, timestamp, payload) and decode the payloads with
``rosbags`` (an independent CDR reader) from the schema text the server advertised.
"""

from __future__ import annotations

import json
import struct
import threading
import time
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from webapp_helpers import run_serve_until_ready
from websockets.sync.client import ClientConnection, connect

from teachapp.errors import InvalidInputError, LiveError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.kinematics.visual import resolve_mesh_filename
from teachapp.live.foxglove_transport import FoxgloveOptions, FoxgloveTransport, mesh_assets
from teachapp.live.tap import LIVE_CHANNELS
from teachapp.recording.frames import robot_urdf_for
from teachapp.recording.topics import TOPICS
from teachapp.webapp.session import TeachSession, serve_default_params

SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.sdk.v1.1")
SUBSCRIBED = ("/joint_states", "/teach/state")
LATCHED = ("/robot_description", "/tf_static")
_FRAME_HEAD = struct.Struct("<BIQ")  # opcode 0x01, subscription id, timestamp [ns]
_ASSET_HEAD = struct.Struct("<BIBI")  # opcode 0x04, request id, status, error length
ASSET_REQUEST_OP = "fetchAsset"  # the protocol's name of the asset request


@dataclass
class Received:
    t_ns: int
    payload: bytes


@dataclass
class FoxClient:
    """One websocket client: the channels it was advertised, the messages of its subscriptions."""

    subprotocol: str
    ws: ClientConnection
    server_info: dict[str, Any]
    channels: dict[str, dict[str, Any]]
    """topic → the channel as advertised, with its schema resolved (v1.1: through the table)."""
    messages: dict[str, list[Received]] = field(default_factory=lambda: defaultdict(list))
    texts: list[dict[str, Any]] = field(default_factory=list)
    assets: dict[int, tuple[int, bytes, str]] = field(default_factory=dict)
    _topic_of_sub: dict[int, str] = field(default_factory=dict)
    _thread: threading.Thread | None = None

    @staticmethod
    def open(port: int, subprotocol: str) -> FoxClient:
        ws = connect(
            f"ws://127.0.0.1:{port}", subprotocols=[subprotocol], open_timeout=5, max_size=None
        )  # type: ignore[list-item]
        assert ws.subprotocol == subprotocol
        info = json.loads(ws.recv(timeout=5))
        assert info["op"] == "serverInfo"
        advertise = json.loads(ws.recv(timeout=5))
        assert advertise["op"] == "advertise"
        schemas = {s["id"]: s for s in advertise.get("schemas", [])}
        channels = {}
        for c in advertise["channels"]:
            if "schemaId" in c:  # v1.1: the schema comes from the table
                s = schemas[c["schemaId"]]
                c = {**c, "schemaName": s["name"], "schemaEncoding": s["encoding"],
                     "schema": s["data"]}  # fmt: skip
            channels[c["topic"]] = c
        client = FoxClient(subprotocol, ws, info, channels)
        client._thread = threading.Thread(target=client._read, daemon=True)
        client._thread.start()
        return client

    def subscribe(self, topics: tuple[str, ...]) -> None:
        subs = []
        for topic in topics:
            sub_id = len(self._topic_of_sub) + 100
            self._topic_of_sub[sub_id] = topic
            subs.append({"id": sub_id, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def request_asset(self, uri: str, request_id: int) -> None:
        op = ASSET_REQUEST_OP
        self.ws.send(json.dumps({"op": op, "uri": uri, "requestId": request_id}))

    def _read(self) -> None:
        try:
            for frame in self.ws:
                if isinstance(frame, str):
                    self.texts.append(json.loads(frame))
                elif frame[0] == 0x01:
                    _, sub_id, t_ns = _FRAME_HEAD.unpack_from(frame)
                    topic = self._topic_of_sub[sub_id]
                    self.messages[topic].append(Received(t_ns, bytes(frame[_FRAME_HEAD.size :])))
                elif frame[0] == 0x04:
                    _, request_id, status, n = _ASSET_HEAD.unpack_from(frame)
                    error = bytes(frame[_ASSET_HEAD.size : _ASSET_HEAD.size + n]).decode()
                    data = bytes(frame[_ASSET_HEAD.size + n :])
                    self.assets[request_id] = (status, data, error)
        except Exception:
            return

    def close(self) -> None:
        self.ws.close()
        if self._thread is not None:
            self._thread.join(timeout=5)


def _wait(predicate: Any, timeout_s: float = 30.0, what: Any = None) -> None:
    end = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f"timed out: {what() if what else ''}")
        time.sleep(0.01)


def _store(client: FoxClient) -> Any:
    """A rosbags typestore of every type, parsed from the schema text the client was sent."""
    store = get_typestore(Stores.EMPTY)
    for c in client.channels.values():
        assert c["schemaEncoding"] == "ros2msg" and c["encoding"] == "cdr"
        store.register(get_types_from_msg(c["schema"], c["schemaName"]))
    return store


@dataclass
class Live:
    session: TeachSession
    transport: FoxgloveTransport
    clients: dict[str, FoxClient]
    recording: Path


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    """A session publishing to a Foxglove server on a free loopback port; one client per
    subprotocol subscribed to /joint_states and /teach/state (the v1 one to the latched topics
    too) before a one-second recording in which the hand pulls the TCP (the robot moves)."""
    tmp = tmp_path_factory.mktemp("fox")
    session = TeachSession(RobotDescription(), serve_default_params(), recordings_dir=tmp)
    transport = FoxgloveTransport(FoxgloveOptions(port=0))
    clients: dict[str, FoxClient] = {}
    try:
        session.add_live_transport(transport)
        for subprotocol in SUBPROTOCOLS:
            clients[subprotocol] = FoxClient.open(transport.port, subprotocol)
            clients[subprotocol].subscribe(SUBSCRIBED)
        clients["foxglove.sdk.v1"].subscribe(LATCHED)  # before they are published
        session.start()
        time.sleep(0.2)
        tick = session.last_tick()
        assert tick is not None
        session.start_recording("foxglove")
        session.hand.set_target(np.asarray(tick.tcp_position_world_m) + np.array([0.05, 0.0, 0.0]))
        time.sleep(1.0)
        session.hand.release()
        recording = session.stop_recording()
        assert recording is not None
        time.sleep(0.3)  # the tap's last samples
        yield Live(session, transport, clients, recording)
    finally:
        for c in clients.values():
            c.close()
        session.close()


def _recorded(path: Path, topic: str) -> dict[int, bytes]:
    """log time [ns] → the message the recording holds on ``topic``."""
    with path.open("rb") as f:
        return {m.log_time: bytes(m.data) for _, _, m in make_reader(f).iter_messages([topic])}


def test_channels_carry_the_recordings_schemas(live: Live) -> None:
    """Both subprotocols advertise every topic of a recording with its ROS 2 type, ``cdr`` and
    the ros2msg text a recording's schema record holds (v1.1 through its schemas table)."""
    expected = {c.topic: (c.schema_name, c.schema_text) for c in LIVE_CHANNELS}
    for client in live.clients.values():
        got = {t: (c["schemaName"], c["schema"]) for t, c in client.channels.items()}
        assert got == expected
        assert all(c["encoding"] == "cdr" for c in client.channels.values())
    assert "schemas" not in live.clients["foxglove.sdk.v1"].channels["/tf"]
    assert set(live.clients["foxglove.sdk.v1.1"].channels["/tf"]) >= {"schemaId"}
    assert {t.name for t in TOPICS} == set(expected)


@pytest.mark.parametrize("subprotocol", SUBPROTOCOLS)
@pytest.mark.parametrize(
    ("topic", "schema"),
    [
        ("/joint_states", "sensor_msgs/msg/JointState"),
        ("/teach/state", "teachapp_msgs/msg/ControllerState"),
    ],
)
def test_messages_decode_and_are_the_recordings_bytes(
    live: Live, subprotocol: str, topic: str, schema: str
) -> None:
    """Every message a client received decodes with rosbags from the advertised schema; its
    frame timestamp is its header stamp; each one inside the recording equals byte for byte
    the recorded message of that stamp; the rate is the forwarded one (every 10th tick)."""
    client = live.clients[subprotocol]
    store = _store(client)
    received = client.messages[topic]
    recorded = _recorded(live.recording, topic)
    assert len(received) > 30
    matched = 0
    for r in received:
        msg = store.deserialize_cdr(r.payload, schema)
        assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == r.t_ns
        if min(recorded) <= r.t_ns <= max(recorded):
            assert r.payload == recorded[r.t_ns], f"{topic} at {r.t_ns}: not the recorded bytes"
            matched += 1
    forwarded = [t for t in sorted(recorded) if t % 20_000_000 == 0]  # every 10th 2 ms tick
    assert matched >= len(forwarded) - 1 > 30


def test_the_robot_moves_in_the_live_joint_states(live: Live) -> None:
    """The pull shows: the joint positions decoded from the live stream change, in step with
    the controller state's mode on the same ticks, and the names are the arm's."""
    client = live.clients["foxglove.sdk.v1.1"]
    store = _store(client)
    states = [store.deserialize_cdr(r.payload, "sensor_msgs/msg/JointState")
              for r in client.messages["/joint_states"]]  # fmt: skip
    q = np.array([s.position for s in states])
    assert list(states[0].name) == list(RobotDescription().arm.joint_names)
    assert np.ptp(q, axis=0).max() > 1e-3  # [rad] the arm moved
    t_js = [r.t_ns for r in client.messages["/joint_states"]]
    t_state = [r.t_ns for r in client.messages["/teach/state"]]
    n = min(len(t_js), len(t_state))  # (the latest ticks' other message may be in flight)
    assert n > 30
    assert t_js[:n] == t_state[:n]


def test_a_late_client_gets_the_latched_topics_once(live: Live) -> None:
    """A client that subscribes to /robot_description and /tf_static after they were published
    gets each once, the recording's URDF and fixed frames; a client subscribed before they were
    published got each once then and gets nothing again."""
    late = FoxClient.open(live.transport.port, "foxglove.sdk.v1.1")
    try:
        early = live.clients["foxglove.sdk.v1"]
        assert [len(early.messages[t]) for t in LATCHED] == [1, 1]
        late.subscribe(LATCHED)
        _wait(lambda: all(late.messages[t] for t in LATCHED))
        time.sleep(0.3)  # a second copy would arrive now
        store = _store(late)
        urdf = store.deserialize_cdr(late.messages["/robot_description"][0].payload,
                                     "std_msgs/msg/String").data  # fmt: skip
        assert urdf.lstrip().startswith("<") and "<robot" in urdf
        tf = store.deserialize_cdr(late.messages["/tf_static"][0].payload,
                                   "tf2_msgs/msg/TFMessage")  # fmt: skip
        assert len(tf.transforms) > 3
        assert [len(late.messages[t]) for t in LATCHED] == [1, 1]
        assert [len(early.messages[t]) for t in LATCHED] == [1, 1]
        recorded_urdf = next(iter(_recorded(live.recording, "/robot_description").values()))
        assert late.messages["/robot_description"][0].payload == recorded_urdf
        recorded_tf = store.deserialize_cdr(
            next(iter(_recorded(live.recording, "/tf_static").values())), "tf2_msgs/msg/TFMessage"
        )
        assert [(t.child_frame_id, t.transform.translation.x) for t in tf.transforms] == [
            (t.child_frame_id, t.transform.translation.x) for t in recorded_tf.transforms
        ]
    finally:
        late.close()


def test_meshes_of_the_description_are_served_and_nothing_else(live: Live) -> None:
    """The server offers assets; a request for each mesh the robot description names returns the
    file's bytes; any other URI (a file outside, a path escaping the package) is refused."""
    client = live.clients["foxglove.sdk.v1"]
    assert "assets" in client.server_info["capabilities"]
    meshes = mesh_assets(robot_urdf_for(RobotDescription())[0])  # the encoder's URDF
    assert len(meshes) >= 6
    uris = sorted(meshes)
    for k, uri in enumerate(uris):
        client.request_asset(uri, k)
    bad = ["file:///etc/passwd", uris[0].rsplit("/", 1)[0] + "/../../../../package.xml", ""]
    for k, uri in enumerate(bad, start=100):
        client.request_asset(uri, k)
    _wait(
        lambda: len(client.assets) == len(uris) + len(bad),
        what=lambda: {k: (s, e) for k, (s, _, e) in client.assets.items()},
    )
    for k, uri in enumerate(uris):
        status, data, _ = client.assets[k]
        assert status == 0 and data == Path(resolve_mesh_filename(uri)).read_bytes()
    for k in range(100, 100 + len(bad)):
        assert client.assets[k][0] == 1  # error


def test_clients_are_read_only(live: Live) -> None:
    """The server offers no capability to write (publish, parameters, services); a client that
    advertises a channel and sends on it anyway reaches nothing."""
    client = live.clients["foxglove.sdk.v1.1"]
    capabilities = set(client.server_info["capabilities"])
    assert not capabilities & {"clientPublish", "parameters", "parametersSubscribe", "services"}
    channel = {"id": 1, "topic": "/cmd", "encoding": "json", "schemaName": "x"}
    client.ws.send(json.dumps({"op": "advertise", "channels": [channel]}))
    client.ws.send(b"\x01" + struct.pack("<I", 1) + b'{"q": [9, 9, 9, 9, 9, 9]}')
    time.sleep(0.3)
    assert live.transport.stats.client_writes_refused == 0


def test_a_taken_port_is_a_live_error() -> None:
    """A second server on the port of a running one: LiveError naming the port (serve turns it
    into exit code 2 and one line), not the SDK's RuntimeError."""
    first = FoxgloveTransport(FoxgloveOptions(port=0))
    try:
        with pytest.raises(LiveError, match=str(first.port)):
            FoxgloveTransport(FoxgloveOptions(port=first.port))
    finally:
        first.close()


def test_options_listen_on_loopback_unless_remote_is_allowed() -> None:
    """--foxglove binds 127.0.0.1; with --allow-remote every interface; a port outside
    0..65535 is bad input."""
    assert FoxgloveOptions.for_serve(8765, allow_remote=False).host == "127.0.0.1"
    assert FoxgloveOptions.for_serve(8765, allow_remote=False).loopback
    assert not FoxgloveOptions.for_serve(8765, allow_remote=True).loopback
    with pytest.raises(InvalidInputError):
        FoxgloveOptions(port=65536)


def test_mesh_assets_are_the_meshes_the_description_names() -> None:
    """Only <mesh filename> URIs of the URDF that resolve to files; none for a URDF without
    meshes or text that is no XML."""
    urdf = robot_urdf_for(RobotDescription())[0]
    assets = mesh_assets(urdf)
    assert assets and all(uri.startswith("package://") and uri in urdf for uri in assets)
    assert all(p.is_file() and p.suffix == ".dae" for p in assets.values())
    assert mesh_assets('<robot name="r"><link name="a"/></robot>') == {}
    assert mesh_assets("not xml <") == {}


def test_cli_foxglove_serves_on_the_port_given(tmp_path: Path) -> None:
    """`serve --foxglove --foxglove-port 0` prints the server's ws:// address, and a Foxglove
    client connected to it sees the session's channels."""

    def connect_to_the_printed_address(text: str) -> None:
        (line,) = [ln for ln in text.splitlines() if "Foxglove WebSocket connection" in ln]
        url = next(w for w in line.split() if w.startswith("ws://127.0.0.1:"))
        client = FoxClient.open(int(url.rsplit(":", 1)[1]), SUBPROTOCOLS[1])
        try:
            _wait(lambda: "/joint_states" in client.channels, what="the channels")
        finally:
            client.close()

    args = ["--port", "0", "--recordings", str(tmp_path), "--foxglove", "--foxglove-port", "0"]
    run_serve_until_ready(args, check_url=False, while_running=connect_to_the_printed_address)


def test_cli_foxglove_alone_takes_the_foxglove_apps_port(tmp_path: Path) -> None:
    """`serve --foxglove` with no port listens on 8765, the Foxglove app's default: with 8765
    taken, it stops before serving, in one line naming that port (exit code 2)."""
    import socket
    import subprocess
    import sys

    taken = socket.socket()
    try:
        try:
            taken.bind(("127.0.0.1", 8765))
            taken.listen()
        except OSError:
            pass  # another program holds 8765: taken either way
        serve = ["serve", "--port", "0", "--recordings", str(tmp_path), "--foxglove"]
        proc = subprocess.run(
            [sys.executable, "-m", "teachapp", *serve],
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        taken.close()
    assert proc.returncode == 2, proc.stdout + proc.stderr
    (line,) = proc.stderr.splitlines()
    assert line.startswith("teachapp: error: cannot start the Foxglove server on 127.0.0.1:8765")
