"""Records → live samples, with the recording's own encoders (one encoder for file and wire).

:class:`LiveEncoder` is what :class:`~teachapp.recording.mcap_sink.McapSink` does per record,
minus the file: the six per-tick messages from one
:class:`~teachapp.recording.tick_encoding.TickEncoder` pack, the markers at their rate
(:class:`~teachapp.recording.markers.MarkerBuilder`), events as ``rcl_interfaces/msg/Log``, a
withdrawn waypoint's index on ``/teach/waypoint_removals``, waypoints, and the latched topics
(``/robot_description``, ``/tf_static``) before the first record, stamped with its time. So a
sample's bytes equal what a recording holds for the same record (a test compares them).

It encodes what reaches the ``serve`` process: every ``forward_every``-th control tick (50 Hz at
500 Hz by default, :class:`~teachapp.runtime.control_protocol.ControlSpec`), every event and
every waypoint. Not thread safe: one thread (the tap's) calls it.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel

from teachapp.control.params import zone_radii_m
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.live.tap import CHANNEL_BY_TOPIC, LiveChannel, LiveSample
from teachapp.recording import messages as msg
from teachapp.recording.frames import FrameTree, robot_urdf_for
from teachapp.recording.markers import MarkerBuilder
from teachapp.recording.mcap_sink import check_time
from teachapp.recording.records import EventRecord, TickRecord, WaypointRecord
from teachapp.recording.tick_encoding import TickEncoder, pack_tick
from teachapp.recording.topics import (
    TICK_TOPICS,
    TOPIC_EVENTS,
    TOPIC_MARKERS,
    TOPIC_ROBOT_DESCRIPTION,
    TOPIC_TF_STATIC,
    TOPIC_WAYPOINT_REMOVALS,
    TOPIC_WAYPOINTS,
)
from teachapp.recording.writer import DEFAULT_MARKER_RATE_HZ

_TICK_CHANNELS: tuple[LiveChannel, ...] = tuple(CHANNEL_BY_TOPIC[t] for t in TICK_TOPICS)
_WAYPOINT_SHAPES = (
    ("q_rad", 6),
    ("tcp_position_arm_m", 3),
    ("tcp_rotvec_arm_rad", 3),
    ("base_pose_world", 3),
)


class LiveEncoder:
    """The samples of each tick, event and waypoint of a session (module docstring).

    ``urdf``: the description's URDF (default: the one a recording of ``desc`` embeds,
    :func:`~teachapp.recording.frames.robot_urdf_for`); ``params``: for the zone radii of the
    markers; ``marker_rate_hz``: the rate of ``/teach/markers`` [Hz] (0: none), a recording's
    by default.
    """

    def __init__(
        self,
        desc: RobotDescription,
        params: BaseModel | None = None,
        *,
        urdf: str | None = None,
        marker_rate_hz: float = DEFAULT_MARKER_RATE_HZ,
    ) -> None:
        self.urdf = urdf if urdf is not None else robot_urdf_for(desc)[0]
        joint_names = list(desc.arm.joint_names)
        self._frames = FrameTree(self.urdf, joint_names)
        self._ticks = TickEncoder(joint_names, self._frames.arm_edges)
        self._markers = MarkerBuilder(desc, *zone_radii_m(params))
        self._marker_period_ns = 0 if marker_rate_hz <= 0 else round(1e9 / marker_rate_hz)
        self._last_marker_ns: int | None = None
        self._started = False

    def _sample(self, topic: str, t_ns: int, cdr: bytes) -> LiveSample:
        return LiveSample(CHANNEL_BY_TOPIC[topic], t_ns, cdr)

    def _start(self, t_ns: int) -> list[LiveSample]:
        """The latched topics, once, stamped with the first record's time (as a recording)."""
        if self._started:
            return []
        self._started = True
        return [
            self._sample(TOPIC_ROBOT_DESCRIPTION, t_ns, msg.encode_string(self.urdf)),
            self._sample(TOPIC_TF_STATIC, t_ns, msg.encode_tf(t_ns, self._frames.static)),
        ]

    def tick(self, tick: TickRecord) -> list[LiveSample]:
        """/tf, /joint_states, /odom, /wrench, /teach/feedback_wrench, /teach/state; and
        /teach/markers when due. ValueError for a tick that cannot be encoded."""
        packed = pack_tick(tick)
        if packed is None:
            raise ValueError("a tick array has an unexpected shape")
        flat, scalars = packed
        t = check_time(scalars[0])
        payloads = self._ticks.encode(t, flat.tolist(), scalars)
        out = self._start(t)
        out += [LiveSample(c, t, p) for c, p in zip(_TICK_CHANNELS, payloads, strict=True)]
        if self._marker_period_ns and (
            self._last_marker_ns is None or t - self._last_marker_ns >= self._marker_period_ns
        ):
            self._last_marker_ns = t
            markers = self._markers.build(tick)
            out.append(self._sample(TOPIC_MARKERS, t, msg.encode_marker_array(t, markers)))
        return out

    def event(self, event: EventRecord) -> list[LiveSample]:
        """/teach/events (and /teach/waypoint_removals for a withdrawn waypoint)."""
        t = check_time(event.t_ns)
        out = self._start(t)
        out.append(self._sample(TOPIC_EVENTS, t, msg.encode_log(event)))
        if event.removed_waypoint_index is not None:
            removal = msg.encode_waypoint_removal(t, event.removed_waypoint_index)
            out.append(self._sample(TOPIC_WAYPOINT_REMOVALS, t, removal))
            self._markers.remove_waypoint(event.removed_waypoint_index)  # as the recorder does
        return out

    def waypoint(self, waypoint: WaypointRecord) -> list[LiveSample]:
        """/teach/waypoints; the waypoint joins the markers."""
        t = check_time(waypoint.t_ns)
        for name, n in _WAYPOINT_SHAPES:
            shape = np.shape(getattr(waypoint, name))
            if shape != (n,):
                raise ValueError(f"waypoint {name} has shape {shape}, expected ({n},)")
        out = self._start(t)
        out.append(self._sample(TOPIC_WAYPOINTS, t, msg.encode_waypoint(waypoint)))
        self._markers.add_waypoint(waypoint)
        return out
