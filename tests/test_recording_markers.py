"""``/teach/markers`` as a ROS 2 viewer reads it: a withdrawn waypoint leaves the overlay."""

from __future__ import annotations

from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.records import EventLevel, EventRecord
from teachapp.recording.synthetic import synthetic_tick, synthetic_waypoint
from teachapp.recording.writer import DemoRecorder

ADD, DELETE = 0, 2  # visualization_msgs/msg/Marker: ADD (= MODIFY), DELETE
WITHDRAWN_AT_NS = 500_000_000


def _marker_arrays(path: Path) -> list[tuple[int, list[object]]]:
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [
            (message.log_time, decoded.markers)
            for _, _, message, decoded in reader.iter_decoded_messages(topics=["/teach/markers"])
        ]


def test_a_withdrawn_waypoint_is_deleted_from_the_overlay(tmp_path: Path) -> None:
    """Waypoints 0, 1, 2 marked, then 1 withdrawn: before the withdrawal every array draws all
    three frames and labels; after it, every array draws 0 and 2 and DELETEs 1's frame and
    label (same ns and id as drawn), so a viewer that kept them drops them."""
    with DemoRecorder.create(
        tmp_path / "d.mcap",
        description=RobotDescription.named(),
        params=ControllerParams(),
        fsync=False,
    ) as rec:
        for i in range(500):  # 1 s at 500 Hz
            tick = synthetic_tick(i)
            rec.log_tick(tick)
            if i in (10, 20, 30):
                rec.log_waypoint(synthetic_waypoint((i // 10) - 1, tick.t_ns))
            if tick.t_ns == WITHDRAWN_AT_NS // 2:
                rec.log_event(
                    EventRecord(
                        tick.t_ns,
                        EventLevel.INFO,
                        "waypoint_removed",
                        "waypoint 1 withdrawn",
                        removed_waypoint_index=1,
                    )
                )
    arrays = _marker_arrays(rec.path)
    drawn_ids = {}
    for t_ns, markers in arrays:
        waypoint = [m for m in markers if m.ns in ("waypoints", "waypoint_labels")]  # type: ignore[attr-defined]
        added = {(m.ns, m.id) for m in waypoint if m.action == ADD}  # type: ignore[attr-defined]
        deleted = {(m.ns, m.id) for m in waypoint if m.action == DELETE}  # type: ignore[attr-defined]
        if t_ns < 60_000_000 or t_ns == WITHDRAWN_AT_NS // 2:
            continue  # the waypoints are still being marked / the instant of the withdrawal
        labels = {m.id: m.text for m in waypoint if m.ns == "waypoint_labels" and m.action == ADD}  # type: ignore[attr-defined]
        if t_ns < WITHDRAWN_AT_NS // 2:
            assert len(added) == 6 and not deleted, (t_ns, added, deleted)
            drawn_ids = {text.split(":")[0]: i for i, text in labels.items()}
        else:
            assert sorted(text.split(":")[0] for text in labels.values()) == ["0", "2"]
            gone = drawn_ids["1"]
            assert deleted == {("waypoints", gone), ("waypoint_labels", gone)}, t_ns
            assert len(added) == 4
    assert drawn_ids, "no marker array before the withdrawal"
    assert arrays[-1][0] > WITHDRAWN_AT_NS // 2, "no marker array after the withdrawal"
