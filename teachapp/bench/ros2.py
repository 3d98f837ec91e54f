"""``teachapp bench web`` (its ROS 2 part): what publishing on ROS 2 over Zenoh costs the
control loop, and how late the samples leave.

Example::

    teachapp bench web --quick    # includes this part, 5 s with and 5 s without --ros2
    python -c "from teachapp.bench.ros2 import run; run(True)"

In one run, the control process at 500 Hz with a recording on, twice: without ROS 2, then
with the Zenoh transport of ``serve --ros2`` (a router in this process on a free loopback
port) and a second Zenoh session subscribed to every topic of the domain (the ROS 2 side's
stand-in, so that the samples really travel). Printed: the control loop's lateness both ways;
the cost of one put (median, p99, max); the tap's lag (tick in this process → every sample of
it handed to Zenoh); the delivery time to the subscriber (its clock − the attachment's source
time stamp); samples per second and records the tap dropped. Numbers only, never asserted.
"""

from __future__ import annotations

import json
import socket
import statistics
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

DOMAIN = 42  # a domain of its own, so that no ROS 2 machine around receives the benchmark


@dataclass(frozen=True, slots=True)
class Ros2Figures:
    """What :func:`measure` found (times in seconds)."""

    off: Any
    """JitterStats of the control loop without ROS 2."""
    on: Any
    """JitterStats with ROS 2 publishing."""
    put_s: list[float]
    lag_s: list[float]
    delivery_s: list[float]
    samples_per_s: float
    joint_states_hz: float
    dropped: int
    duration_s: float


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _session(tmp: Path) -> Any:
    from teachapp.kinematics.mobile_manipulator import RobotDescription
    from teachapp.webapp.session import TeachSession, serve_default_params

    return TeachSession(RobotDescription(), serve_default_params(), recordings_dir=tmp)


def _loop_stats(session: Any, duration_s: float, at_start: Any = None) -> Any:
    """The control loop's timing over ``duration_s`` [s] with a recording on, after 0.5 s of
    warm-up; ``at_start()`` is called when the window opens."""
    session.start()
    session.start_recording("bench-ros2")
    time.sleep(0.5)
    session.reset_stats()
    if at_start is not None:
        at_start()
    time.sleep(duration_s)
    return session.stats()


def measure(duration_s: float) -> Ros2Figures:
    """The control loop ``duration_s`` [s] without, then with ROS 2 (module docstring)."""
    import zenoh

    from teachapp.live.zenoh_transport import ZenohOptions, ZenohTransport

    with tempfile.TemporaryDirectory() as tmp:
        session = _session(Path(tmp))
        try:
            off = _loop_stats(session, duration_s)
        finally:
            session.close()

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    transport = ZenohTransport(ZenohOptions(domain_id=DOMAIN, listen=(endpoint,)), measure=True)
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("client"))
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    observer = zenoh.open(config)
    lock = threading.Lock()
    delivery: list[float] = []
    counts: dict[str, int] = {}
    at_window: dict[str, int] = {}

    def window_opens() -> None:
        with lock:
            at_window.update(counts)
            delivery.clear()

    def received(sample: zenoh.Sample) -> None:
        now_ns = time.time_ns()
        att = sample.attachment
        with lock:
            key = str(sample.key_expr)
            counts[key] = counts.get(key, 0) + 1
            if att is not None:
                stamp_ns = int.from_bytes(att.to_bytes()[8:16], "little", signed=True)
                delivery.append((now_ns - stamp_ns) * 1e-9)

    subscriber = observer.declare_subscriber(f"{DOMAIN}/**", received)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            session = _session(Path(tmp))
            session.add_live_transport(transport)
            try:
                on = _loop_stats(session, duration_s, window_opens)
                tap = session.live
                assert tap is not None
                lag, dropped = list(tap.lag_s), tap.dropped
                with lock:
                    new = {k: v - at_window.get(k, 0) for k, v in counts.items()}
                    n_samples = sum(new.values())
                    n_joint = sum(v for k, v in new.items() if "/joint_states/" in k)
                    got = list(delivery)
            finally:
                session.close()  # closes the transport
    finally:
        subscriber.undeclare()
        observer.close()
    return Ros2Figures(
        off, on, list(transport.stats.put_s), lag, got,
        n_samples / duration_s, n_joint / duration_s, dropped, duration_s,
    )  # fmt: skip


def _us(values: list[float]) -> str:
    if not values:
        return "none"
    v = sorted(x * 1e6 for x in values)
    return (
        f"median {statistics.median(v):6.0f} µs  p99 {float(np.percentile(v, 99)):6.0f} µs  "
        f"max {v[-1]:7.0f} µs over {len(v)}"
    )


def print_ros2(fig: Ros2Figures, jitter_line: Any) -> None:
    """Print the figures; ``jitter_line(name, stats)`` formats a control-loop row."""
    print(jitter_line("recording, no ROS 2", fig.off))
    print(jitter_line("recording + ROS 2 (Zenoh)", fig.on))
    if fig.off.lateness_p99_s > 0:
        ratio = fig.on.lateness_p99_s / fig.off.lateness_p99_s
        print(f"{'  ratio p99 lateness':<28} {ratio:.2f}× without ROS 2")
    print(f"{'ROS 2 put (one sample)':<28} {_us(fig.put_s)}")
    print(f"{'ROS 2 tap lag':<28} {_us(fig.lag_s)} (tick here → its samples handed to Zenoh)")
    print(f"{'ROS 2 delivery':<28} {_us(fig.delivery_s)} (put → a subscriber on loopback)")
    print(
        f"{'ROS 2 samples':<28} {fig.samples_per_s:.0f} per second, /joint_states "
        f"{fig.joint_states_hz:.1f} Hz, {fig.dropped} records dropped by the tap"
    )


def run(quick: bool) -> None:
    """Measure and print (5 s each way with ``quick``, else 20 s)."""
    duration_s = 5.0 if quick else 20.0
    print(f"ROS 2 over Zenoh: control loop {duration_s:.0f} s without, {duration_s:.0f} s with …")
    print_ros2(measure(duration_s), lambda name, st: f"{name:<28} {st.summary()}")
