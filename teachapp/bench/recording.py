"""``teachapp bench recording``: what recording costs, how fast the writer is, how big files get.

1. Control-thread cost of ``log_tick`` while a recorder runs and ticks come at 500 Hz in real
   time (the writer thread competes for the interpreter as it would in the app). Baseline in
   the same run: an empty sink's ``log_tick``, and the tick copy alone.
2. Sustained writer rate: ticks fed as fast as the writer takes them (blocking queue), ticks/s
   and messages/s against the 500 Hz × 6 per-tick topics = 3000 messages/s of a live demo.
3. File size per minute of demonstration, from the real-time runs (chunks closed every 0.5 s
   as in the app): every tick (500 Hz) and at lower recording rates.
4. A full decode (``load_recording``) of the 500 Hz file of item 1.
5. ``teachapp info`` on a long file (30 min at 500 Hz; 5 min with --quick), generated with the
   recorder's own layout: same topics, schemas, metadata, chunks of 0.5 s, real encoded ticks
   (a pool cycled with fresh time stamps).

Numbers only; nothing is asserted.
"""

from __future__ import annotations

import shutil
import statistics
import struct
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from teachapp import __version__
from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription
from teachapp.recording import messages as msg
from teachapp.recording.frames import FrameTree, robot_urdf_for
from teachapp.recording.info import recording_info
from teachapp.recording.markers import MarkerBuilder
from teachapp.recording.reader import load_recording
from teachapp.recording.records import EventLevel, EventRecord, TickRecord
from teachapp.recording.synthetic import synthetic_tick, synthetic_waypoint
from teachapp.recording.topics import (
    FRAME_BASE,
    PROFILE,
    TICK_TOPICS,
    TOPIC_EVENTS,
    TOPIC_MARKERS,
    TOPIC_ROBOT_DESCRIPTION,
    TOPIC_TF_STATIC,
    TOPIC_WAYPOINTS,
)
from teachapp.recording.writer import (
    META_SUMMARY,
    DemoRecorder,
    pack_tick,
    register_topics,
    session_metadata,
)

TICK_HZ = 500.0  # [Hz]
PER_TICK_TOPICS = 6


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def _fmt_us(values_ns: list[float]) -> str:
    us = [v / 1e3 for v in values_ns]
    return (
        f"median {statistics.median(us):6.2f} µs  p99 {_pct(us, 99):6.2f} µs  max {max(us):8.1f} µs"
    )


class _NullSink:
    def log_tick(self, tick: TickRecord) -> None:
        pass


def _realtime_run(
    directory: Path, seconds: float, rate_hz: float | None
) -> tuple[dict[str, list[float]], Path]:
    """Tick at 500 Hz in real time into a recorder. Each period: sleep, the arm kinematics (as
    the control step does before the sinks run), then the timed calls [ns]: the recorder's
    log_tick, an empty sink's log_tick, the tick copy alone. Returns the timings and the file."""
    desc = RobotDescription.named()
    kin = ArmKinematics(desc)
    pool = [synthetic_tick(i) for i in range(1000)]
    null = _NullSink()
    rec = DemoRecorder.create(
        directory / f"rt-{rate_hz or 'all'}.mcap",
        description=desc,
        params=ControllerParams(),
        rate_hz=rate_hz,
    )
    times: dict[str, list[float]] = {"kinematics": [], "log_tick": [], "empty": [], "copy": []}
    n = int(seconds * TICK_HZ)
    clock = time.perf_counter_ns
    start = time.monotonic()
    for i in range(n):
        tick = pool[i % len(pool)]
        tick.t_ns = i * 2_000_000
        t0 = clock()
        kin.update(tick.q_rad)
        t1 = clock()
        rec.log_tick(tick)
        t2 = clock()
        null.log_tick(tick)
        t3 = clock()
        pack_tick(tick)
        t4 = clock()
        times["kinematics"].append(t1 - t0)
        times["log_tick"].append(t2 - t1)
        times["empty"].append(t3 - t2)
        times["copy"].append(t4 - t3)
        delay = start + (i + 1) / TICK_HZ - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    path = rec.close()
    return times, path


def _sustained(directory: Path, n_ticks: int) -> tuple[float, int]:
    """Ticks per second the writer sustains (blocking queue), and ticks dropped (0)."""
    desc = RobotDescription.named()
    pool = [synthetic_tick(i) for i in range(1000)]
    rec = DemoRecorder.create(
        directory / "sustained.mcap",
        description=desc,
        params=ControllerParams(),
        blocking=True,
        fsync=True,
    )
    start = time.perf_counter()
    for i in range(n_ticks):
        tick = pool[i % len(pool)]
        tick.t_ns = i * 2_000_000
        rec.log_tick(tick)
    rec.close()
    elapsed = time.perf_counter() - start
    return n_ticks / elapsed, rec.dropped_ticks


def _stamped(template: bytes, offset: int) -> Callable[[int], bytes]:
    """A payload whose builtin_interfaces/Time at ``offset`` is rewritten per message."""
    buf = bytearray(template)
    pack = struct.Struct("<iI").pack_into

    def make(t_ns: int) -> bytes:
        pack(buf, offset, *divmod(t_ns, 1_000_000_000))
        return bytes(buf)

    return make


def write_long_recording(path: Path, minutes: float, progress: Callable[[str], None]) -> int:
    """A recording of ``minutes`` at 500 Hz with the recorder's layout (module docstring)."""
    desc = RobotDescription.named()
    params = ControllerParams()
    urdf, source = robot_urdf_for(desc)
    frames = FrameTree(urdf, list(desc.arm.joint_names))
    markers = MarkerBuilder(desc, params.r_inner_m, params.r_outer_m)
    names = list(desc.arm.joint_names)
    pool: list[list[Callable[[int], bytes]]] = []
    for i in range(500):
        tick = synthetic_tick(i)
        pool.append(
            [
                _stamped(
                    msg.encode_tf(0, frames.tick_transforms(tick.base_pose_world, tick.q_rad)), 8
                ),
                _stamped(msg.encode_joint_state(0, names, tick), 4),
                _stamped(msg.encode_odometry(0, tick), 4),
                _stamped(msg.encode_wrench_stamped(0, FRAME_BASE, tick.wrench_ext_base), 4),
                _stamped(msg.encode_wrench_stamped(0, FRAME_BASE, tick.wrench_feedback_base), 4),
                _stamped(msg.encode_controller_state(0, tick), 4),
            ]
        )
    marker_bytes = msg.encode_marker_array(0, markers.build(synthetic_tick(0)))
    topics_per_tick = TICK_TOPICS
    with open(path, "xb") as stream:
        writer = McapWriter(stream, chunk_size=1 << 30, compression=CompressionType.ZSTD)
        writer.start(profile=PROFILE, library=f"teachapp/{__version__} bench")
        channels = register_topics(writer)
        meta = session_metadata(
            description=desc, params=params, task="bench", note="", rate_hz=None, urdf_source=source
        )
        for name, data in meta.items():
            writer.add_metadata(name, data)
        writer.add_message(channels[TOPIC_ROBOT_DESCRIPTION], 0, msg.encode_string(urdf), 0)
        writer.add_message(channels[TOPIC_TF_STATIC], 0, msg.encode_tf(0, frames.static), 0)
        ids = [channels[t] for t in topics_per_tick]
        n = int(minutes * 60 * TICK_HZ)
        add = writer.add_message
        for i in range(n):
            t = i * 2_000_000
            payloads = pool[i % len(pool)]
            for cid, make in zip(ids, payloads, strict=True):
                add(cid, t, make(t), t, i + 1)
            if i % 50 == 0:  # 10 Hz markers
                add(channels[TOPIC_MARKERS], t, marker_bytes, t)
            if i % 2500 == 0:  # an event every 5 s
                event = EventRecord(t, EventLevel.INFO, "mode", f"event {i}")
                add(channels[TOPIC_EVENTS], t, msg.encode_log(event), t)
            if i % 15000 == 0:  # a waypoint every 30 s
                add(
                    channels[TOPIC_WAYPOINTS],
                    t,
                    msg.encode_waypoint(synthetic_waypoint(i // 15000, t)),
                    t,
                )
            if i % 250 == 249:  # a chunk per 0.5 s, as the real-time writer closes them
                writer.flush()
            if i % 60000 == 0 and i:
                progress(f"  generating: {i / TICK_HZ / 60:.0f} of {minutes:.0f} min")
        writer.add_metadata(META_SUMMARY, {"clean_close": "true", "modes_visited": '["ur"]'})
        writer.finish()
    return n


def run(quick: bool) -> None:
    """Print the figures (module docstring)."""
    rt_seconds = 2.0 if quick else 10.0
    sustained_ticks = 2000 if quick else 10000
    minutes = 5.0 if quick else 30.0
    tmp = Path(tempfile.mkdtemp(prefix="teachapp-bench-rec-"))
    try:
        print(
            f"1. control-thread cost, {rt_seconds:.0f} s at 500 Hz in real time, recorder running"
        )
        times, path_all = _realtime_run(tmp, rt_seconds, None)
        print(f"   log_tick (recording)      {_fmt_us(times['log_tick'])}")
        print(f"   tick copy alone           {_fmt_us(times['copy'])}")
        print(f"   empty sink (baseline)     {_fmt_us(times['empty'])}")
        print(
            f"   arm kinematics (context)  {_fmt_us(times['kinematics'])}  (first after the sleep)"
        )
        ratio = statistics.median(times["log_tick"]) / max(statistics.median(times["empty"]), 1.0)
        print(f"   ratio recording/baseline  {ratio:.1f}×  (target: median ≤ 20 µs)")
        times100, path_100 = _realtime_run(tmp, rt_seconds, 100.0)
        print(
            f"   log_tick at rate_hz=100   {_fmt_us(times100['log_tick'])}  (4 of 5 ticks skipped)"
        )
        _, path_50 = _realtime_run(tmp, rt_seconds, 50.0)

        print(f"2. sustained writer rate ({sustained_ticks} ticks, blocking queue, fsync on)")
        rates = []
        for _ in range(3):
            ticks_s, dropped = _sustained(tmp, sustained_ticks)
            (tmp / "sustained.mcap").unlink()
            rates.append(ticks_s)
        ticks_s = statistics.median(rates)
        print(
            f"   median of 3: {ticks_s:8.0f} ticks/s = "
            f"{ticks_s * PER_TICK_TOPICS:8.0f} messages/s; "
            f"{ticks_s / TICK_HZ:.1f}× the 500 Hz tick rate (target ≥ 5×); slowest run "
            f"{min(rates) / TICK_HZ:.1f}×; dropped {dropped}"
        )

        print("3. file size per minute of demonstration (real-time runs, 0.5 s chunks, zstd)")
        for label, path in (
            ("500 Hz (every tick)", path_all),
            ("100 Hz", path_100),
            ("50 Hz", path_50),
        ):
            size = path.stat().st_size
            print(
                f"   {label:<20} {size / rt_seconds * 60 / 1e6:6.2f} MB/min  "
                f"({size} B in {rt_seconds:.0f} s)"
            )

        print("4. full decode (load_recording) of the 500 Hz real-time file")
        decode_s: list[float] = []
        for _ in range(3):
            t0 = time.perf_counter()
            loaded = load_recording(path_all)
            decode_s.append(time.perf_counter() - t0)
        per_tick_us = statistics.median(decode_s) / max(len(loaded.ticks), 1) * 1e6
        print(
            f"   {len(loaded.ticks)} ticks in {statistics.median(decode_s) * 1e3:.0f} ms "
            "(median of 3)"
            f" = {per_tick_us:.0f} µs/tick, i.e. {per_tick_us * 500 * 60 / 1e6:.1f} s per minute "
            "of demonstration"
        )

        print(f"5. teachapp info on a {minutes:.0f}-minute file at 500 Hz")
        long_path = tmp / "long.mcap"
        t0 = time.perf_counter()
        n = write_long_recording(long_path, minutes, print)
        gen_s = time.perf_counter() - t0
        size = long_path.stat().st_size
        print(f"   generated {n} ticks, {size / 1e6:.1f} MB in {gen_s:.1f} s")
        info_s: list[float] = []
        for _ in range(3):
            t0 = time.perf_counter()
            info = recording_info(long_path)
            info_s.append(time.perf_counter() - t0)
        print(
            f"   info: median {statistics.median(info_s) * 1e3:.0f} ms, "
            f"max {max(info_s) * 1e3:.0f} ms "
            f"(target < 1 s); {info.message_count} messages, {len(info.events)} events, "
            f"{len(info.waypoints)} waypoints"
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
