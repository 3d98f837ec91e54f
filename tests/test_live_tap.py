"""The live tap: its samples are, byte for byte, what a recording holds for the same records."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.live.encoder import LiveEncoder
from teachapp.live.tap import LIVE_CHANNELS, LiveChannel, LiveSample, LiveTap
from teachapp.recording.records import EventLevel, EventRecord, TickRecord, WaypointRecord
from teachapp.recording.synthetic import synthetic_tick, synthetic_waypoint
from teachapp.recording.topics import TOPICS
from teachapp.recording.writer import DemoRecorder

DESC = RobotDescription.named("chimera-ur10")
PARAMS = ControllerParams()
FORWARD_EVERY = 10  # the serve process sees every 10th tick (ControlSpec.forward_every)


class Probe:
    """A transport that keeps what it is given."""

    def __init__(self) -> None:
        self.channels: list[LiveChannel] = []
        self.samples: list[LiveSample] = []
        self.closed = False

    def advertise(self, channels: Sequence[LiveChannel]) -> None:
        self.channels = list(channels)

    def publish(self, sample: LiveSample) -> None:
        self.samples.append(sample)

    def close(self) -> None:
        self.closed = True


def _session_records() -> list[TickRecord | EventRecord | WaypointRecord]:
    """1.2 s at 500 Hz with events (one withdrawing a waypoint) and waypoints in between."""
    out: list[TickRecord | EventRecord | WaypointRecord] = []
    for i in range(600):
        tick = synthetic_tick(i)
        out.append(tick)
        if i == 100:
            out.append(synthetic_waypoint(0, tick.t_ns))
        if i == 250:
            out.append(synthetic_waypoint(1, tick.t_ns))
            out.append(EventRecord(tick.t_ns, EventLevel.WARN, "guard", "elbow guard ü"))
        if i == 400:
            out.append(
                EventRecord(
                    tick.t_ns, EventLevel.INFO, "waypoint", "removed 1", removed_waypoint_index=1
                )
            )
    return out


def _recorded(path: Path, records) -> tuple[dict[tuple[str, int], list[bytes]], dict[str, str]]:
    """(topic, log time) → the messages the file holds; topic → its schema text."""
    with DemoRecorder.create(
        path, description=DESC, params=PARAMS, fsync=False, blocking=True
    ) as rec:
        for r in records:
            if isinstance(r, TickRecord):
                rec.log_tick(r)
            elif isinstance(r, EventRecord):
                rec.log_event(r)
            else:
                rec.log_waypoint(r)
    messages: dict[tuple[str, int], list[bytes]] = defaultdict(list)
    schemas: dict[str, str] = {}
    with rec.path.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            messages[(channel.topic, message.log_time)].append(bytes(message.data))
            schemas[channel.topic] = schema.data.decode()
    return messages, schemas


def _tapped(records) -> list[LiveSample]:
    """What a transport receives when the tap sees every FORWARD_EVERY-th tick, all else."""
    tap = LiveTap(LiveEncoder(DESC, PARAMS))
    probe = Probe()
    tap.add_transport(probe)
    n_tick = 0
    for r in records:
        if isinstance(r, TickRecord):
            if n_tick % FORWARD_EVERY == 0:
                tap.log_tick(r)
            n_tick += 1
        elif isinstance(r, EventRecord):
            tap.log_event(r)
        else:
            tap.log_waypoint(r)
        tap.drain()
    tap.close()
    assert probe.closed
    assert probe.channels == list(LIVE_CHANNELS)
    return probe.samples


def test_every_sample_is_what_the_recording_holds(tmp_path: Path) -> None:
    """Each sample (ticks, markers, events, removals, waypoints, latched topics) equals byte for
    byte a message of the recording with the same topic and time, and every topic shows up."""
    records = _session_records()
    recorded, schemas = _recorded(tmp_path / "demo.mcap", records)
    samples = _tapped(records)
    topics_seen = set()
    for s in samples:
        key = (s.channel.topic, s.t_ns)
        assert s.cdr in recorded[key], f"{key}: no recorded message with these bytes"
        assert s.cdr[:4] == b"\x00\x01\x00\x00"  # CDR_LE encapsulation header
        topics_seen.add(s.channel.topic)
    assert topics_seen == {t.name for t in TOPICS}
    for channel in LIVE_CHANNELS:  # the schema text a transport declares is the file's
        assert channel.schema_text == schemas[channel.topic]
        assert channel.latched == (channel.topic in ("/robot_description", "/tf_static"))
    per_topic = defaultdict(int)
    for s in samples:
        per_topic[s.channel.topic] += 1
    assert per_topic["/joint_states"] == 600 // FORWARD_EVERY
    assert per_topic["/teach/markers"] == 12  # 10 Hz over 1.2 s, as the recording
    assert per_topic["/robot_description"] == per_topic["/tf_static"] == 1


def test_a_late_transport_gets_the_latched_samples_first() -> None:
    """A transport added after the start is advertised, then given /robot_description and
    /tf_static before the next sample."""
    tap = LiveTap(LiveEncoder(DESC, PARAMS))
    early = Probe()
    tap.add_transport(early)
    tap.log_tick(synthetic_tick(0))
    tap.drain()
    late = Probe()
    tap.add_transport(late)
    assert [s.channel.topic for s in late.samples] == ["/robot_description", "/tf_static"]
    assert [s.cdr for s in late.samples] == [s.cdr for s in early.samples[:2]]
    tap.log_tick(synthetic_tick(1))
    tap.drain()
    assert late.samples[2:] == early.samples[-6:]
    tap.close()


def test_a_full_queue_drops_and_counts_and_a_bad_record_is_skipped() -> None:
    """The receiver thread never waits: past the queue's length the oldest records go (counted);
    a tick the encoder refuses is counted and the rest goes on."""
    tap = LiveTap(LiveEncoder(DESC, PARAMS), queue_records=4)
    probe = Probe()
    tap.add_transport(probe)
    for i in range(10):
        tap.log_tick(synthetic_tick(i))
    assert tap.dropped == 6
    bad = synthetic_tick(10)
    bad.q_rad = np.zeros(5)
    tap.log_tick(bad)
    tap.drain()
    assert tap.bad_records == 1
    stamps = sorted({s.t_ns for s in probe.samples if s.channel.topic == "/joint_states"})
    assert stamps == [synthetic_tick(i).t_ns for i in range(7, 10)]
    tap.close()
