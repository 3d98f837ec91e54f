"""Independent readers open our recordings: rosbags (a ROS 2 bag implementation, with its own
CDR deserialiser and msg parser), mcap's reader and mcap_ros2's decoder."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.interfaces import QosDurability
from rosbags.rosbag2 import Reader as BagReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.msgdefs import full_definition
from teachapp.recording.records import EventLevel, EventRecord
from teachapp.recording.rosbag2 import write_rosbag2_metadata
from teachapp.recording.synthetic import synthetic_tick, synthetic_waypoint
from teachapp.recording.topics import TOPICS
from teachapp.recording.writer import DemoRecorder

N_TICKS = 300


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("interop") / "demo.mcap"
    with DemoRecorder.create(
        path, description=RobotDescription.named(), params=ControllerParams(), fsync=False
    ) as rec:
        for i in range(N_TICKS):
            rec.log_tick(synthetic_tick(i))
        rec.log_event(EventRecord(5, EventLevel.WARN, "guard", "elbow guard engaged"))
        rec.log_waypoint(synthetic_waypoint(0, 100))
        rec.log_waypoint(synthetic_waypoint(1, 200))
    return rec.path


@pytest.mark.parametrize(
    "topic", [t for t in TOPICS if not t.type_name.startswith("teachapp_msgs")]
)
def test_standard_definitions_match_rosbags_jazzy(topic) -> None:  # type: ignore[no-untyped-def]
    """The embedded definition of each standard type equals the one rosbags generates for Jazzy."""
    store = get_typestore(Stores.ROS2_JAZZY)
    expected, _ = store.generate_msgdef(topic.type_name, ros_version=2)
    assert full_definition(topic.type_name) == expected


def test_rosbags_reads_the_bag_directory(recording: Path, tmp_path: Path) -> None:
    """With our metadata.yaml, rosbags' rosbag2 reader (mcap storage) lists every topic with its
    count, type and QoS (latched topics transient_local) and deserialises every message with
    the definitions embedded in the file; the values equal what was recorded."""
    bag = tmp_path / "bag"
    bag.mkdir()
    shutil.copy(recording, bag / recording.name)
    write_rosbag2_metadata(bag / recording.name)
    store = get_typestore(Stores.EMPTY)
    with BagReader(bag) as reader:
        by_topic = {c.topic: c for c in reader.connections}
        assert set(by_topic) == {t.name for t in TOPICS}
        types: dict[str, object] = {}
        for t in TOPICS:
            conn = by_topic[t.name]
            assert conn.msgtype == t.type_name
            durability = conn.ext.offered_qos_profiles[0].durability  # type: ignore[union-attr]
            want = QosDurability.TRANSIENT_LOCAL if t.latched else QosDurability.VOLATILE
            assert durability == want
            types.update(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        assert by_topic["/joint_states"].msgcount == N_TICKS
        store.register(types)  # type: ignore[arg-type]
        decoded: dict[str, list[object]] = {}
        for conn, _, raw in reader.messages():
            decoded.setdefault(conn.topic, []).append(store.deserialize_cdr(raw, conn.msgtype))
    for i, (js, odom, state, wrench) in enumerate(
        zip(
            decoded["/joint_states"],
            decoded["/odom"],
            decoded["/teach/state"],
            decoded["/wrench"],
            strict=True,
        )
    ):
        tick = synthetic_tick(i)
        assert js.name[0] == "shoulder_pan_joint"  # type: ignore[attr-defined]
        assert np.array_equal(js.position, tick.q_rad)  # type: ignore[attr-defined]
        assert np.array_equal(js.velocity, tick.qd_rad_s)  # type: ignore[attr-defined]
        assert odom.pose.pose.position.x == tick.base_pose_world[0]  # type: ignore[attr-defined]
        q = odom.pose.pose.orientation  # type: ignore[attr-defined]
        assert math.isclose(2 * math.atan2(q.z, q.w), tick.base_pose_world[2], abs_tol=1e-12)
        assert odom.twist.twist.angular.z == tick.base_twist_base[1]  # type: ignore[attr-defined]
        assert wrench.wrench.force.x == tick.wrench_ext_base[0]  # type: ignore[attr-defined]
        assert wrench.wrench.torque.z == tick.wrench_ext_base[5]  # type: ignore[attr-defined]
        assert state.mode == tick.mode and state.r == tick.r_m  # type: ignore[attr-defined]
        assert state.det_j == tick.det_j and state.fault == tick.fault  # type: ignore[attr-defined]
        assert state.protective_stop == tick.protective_stop  # type: ignore[attr-defined]
        assert state.wrist_guard_active == tick.wrist_guard_active  # type: ignore[attr-defined]
        assert np.array_equal(state.qd_cmd, tick.qd_cmd_rad_s)  # type: ignore[attr-defined]
        assert state.shoulder_wrench.torque.z == tick.wrench_shoulder_base[5]  # type: ignore[attr-defined]
        assert state.tcp_pose.orientation.w == tick.tcp_quat_world_xyzw[3]  # type: ignore[attr-defined]
    logs = decoded["/teach/events"]
    guard = [m for m in logs if m.name == "teachapp.guard"]  # type: ignore[attr-defined]
    assert len(guard) == 1 and guard[0].level == 30 and guard[0].msg == "elbow guard engaged"  # type: ignore[attr-defined]
    wps = decoded["/teach/waypoints"]
    assert [w.index for w in wps] == [0, 1]  # type: ignore[attr-defined]
    assert np.array_equal(wps[1].q, synthetic_waypoint(1, 200).q_rad)  # type: ignore[attr-defined]
    markers = decoded["/teach/markers"][0].markers  # type: ignore[attr-defined]
    assert {m.ns for m in markers} >= {"zones", "forces"}
    zone = next(m for m in markers if m.ns == "zones" and m.id == 1)
    anchor = RobotDescription.named().mount.anchor_base_m
    radius = math.hypot(zone.points[0].x - anchor[0], zone.points[0].y - anchor[1])
    assert math.isclose(radius, ControllerParams().r_outer_m, rel_tol=1e-9)
    static = decoded["/tf_static"][0].transforms  # type: ignore[attr-defined]
    edges = {(t.header.frame_id, t.child_frame_id) for t in static}
    assert {("base", "arm_base"), ("flange", "tcp"), ("flange", "ft_sensor")} <= edges
    tf = decoded["/tf"][0].transforms  # type: ignore[attr-defined]
    assert tf[0].header.frame_id == "world" and tf[0].child_frame_id == "base"
    assert len(tf) == 7  # world → base and the six arm joints


def test_rosbags_reads_the_bare_file(recording: Path) -> None:
    """rosbags also opens the bare .mcap (no metadata.yaml), using the QoS in channel metadata."""
    with BagReader(recording) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts["/teach/state"] == N_TICKS and counts["/robot_description"] == 1


def test_mcap_ros2_decodes_every_message(recording: Path) -> None:
    """mcap's reader with mcap_ros2's decoder decodes every message; profile ros2, encoding cdr,
    schema ros2msg, offered_qos_profiles on every channel; summary counts match."""
    with open(recording, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert summary.schemas[channel.schema_id].encoding == "ros2msg"
            assert "offered_qos_profiles" in channel.metadata
        n = 0
        for _, channel, _, decoded in reader.iter_decoded_messages():
            n += 1
            if channel.topic == "/teach/state":
                assert decoded.mode in ("ur", "pull", "push")
        assert n == summary.statistics.message_count
        chunks = summary.chunk_indexes
        assert chunks and all(c.message_index_offsets for c in chunks)
