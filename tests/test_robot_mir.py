"""The MiR base over rosbridge: the REAL roslibpy client against teachapp's MiR emulator.

Each test starts its own emulator process on loopback with a free port (``--port 0``). The
numbers checked are the emulator's own rules (docs/hardware-mir.md): unicycle motion under
|a| ≤ 2 m/s², |α| ≤ 2.5 rad/s², a zero command 0.5 s after the last TwistStamped.
"""

from __future__ import annotations

import math
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import roslibpy

import teachapp
from teachapp.errors import RobotError
from teachapp.robot.base_drive import BaseReading, MobileBase
from teachapp.robot.mir.base import MirBase

# Robot emulators and control loops with real-time deadlines (the UR's 40 ms watchdog): `make
# test` runs these modules alone, one test at a time, after the parallel phase.
pytestmark = pytest.mark.realtime

A_MAX = 2.0  # [m/s²]  the emulator's acceleration limit
ALPHA_MAX = 2.5  # [rad/s²]
TIMEOUT_S = 0.5  # [s]  the emulator's command timeout


class Emulator:
    """``python -m teachapp.emulators.mir`` in its own process; its output collected."""

    def __init__(self, *args: str) -> None:
        env = dict(os.environ)
        root = str(Path(teachapp.__file__).resolve().parents[1])
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "teachapp.emulators.mir", "--port", "0", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        )
        self.lines: list[str] = []
        self._port: int | None = None
        self._ready = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()
        if not self._ready.wait(30.0) or self._port is None:
            self.close()
            raise AssertionError("the emulator did not start:\n" + "\n".join(self.lines))
        self.port: int = self._port

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))
            if "listening on ws://" in line:
                self._port = int(line.rsplit(":", 1)[1])
                self._ready.set()
        self._ready.set()

    def output(self) -> str:
        return "\n".join(self.lines)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10.0)


@pytest.fixture
def emulator_factory() -> Iterator[Callable[..., Emulator]]:
    started: list[Emulator] = []

    def start(*args: str) -> Emulator:
        emulator = Emulator(*args)
        started.append(emulator)
        return emulator

    yield start
    for emulator in started:
        emulator.close()


class Observer:
    """A second, independent roslibpy client that records /odom as the emulator publishes it."""

    def __init__(self, port: int) -> None:
        self.ros = roslibpy.Ros("127.0.0.1", port, transport="asyncio")
        self.ros.run(timeout=10)
        self.odom: list[dict[str, Any]] = []
        self._topic = roslibpy.Topic(self.ros, "/odom", "nav_msgs/Odometry")
        self._topic.subscribe(self.odom.append)
        wait_for(lambda: len(self.odom) > 0, "first /odom")

    def pose(self) -> tuple[float, float, float, float]:
        """(x [m], y [m], θ [rad], v [m/s]) of the latest /odom."""
        msg = self.odom[-1]
        p, o = msg["pose"]["pose"]["position"], msg["pose"]["pose"]["orientation"]
        theta = 2.0 * math.atan2(o["z"], o["w"])
        return p["x"], p["y"], theta, msg["twist"]["twist"]["linear"]["x"]

    def wait_at_rest(self) -> tuple[float, float, float, float]:
        """Wait until 10 consecutive /odom messages show zero speed; their pose."""

        def at_rest() -> bool:
            last = self.odom[-10:]
            return len(last) == 10 and all(
                m["twist"]["twist"]["linear"]["x"] == 0.0
                and m["twist"]["twist"]["angular"]["z"] == 0.0
                for m in last
            )

        wait_for(at_rest, "the base at rest")
        return self.pose()

    def close(self) -> None:
        self.ros.close()


class ControlThread:
    """Calls ``base.send_twist(v, ω)`` at 500 Hz from its own thread, as the control loop does,
    until :meth:`halt` (or while ``keep_going()`` is true)."""

    def __init__(
        self, base: MobileBase, v: float, w: float, keep_going: Callable[[], bool] = lambda: True
    ) -> None:
        self._base, self._v, self._w, self._keep_going = base, v, w, keep_going
        self._halt = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._halt.is_set() and self._keep_going():
            self._base.send_twist(self._v, self._w)
            time.sleep(0.002)

    def halt(self) -> None:
        self._halt.set()
        self._thread.join(5.0)


def wait_for(condition: Callable[[], bool], what: str, timeout_s: float = 15.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


def twist_stamped(v: float, w: float) -> roslibpy.Message:
    return roslibpy.Message(
        {
            "header": {"stamp": {"secs": 0, "nsecs": 0}, "frame_id": ""},
            "twist": {"linear": {"x": v, "y": 0.0, "z": 0.0}, "angular": {"x": 0, "y": 0, "z": w}},
        }
    )


def publish_for(topic: roslibpy.Topic, message: roslibpy.Message, duration_s: float) -> None:
    """Publish ``message`` at 50 Hz for ``duration_s``."""
    t0 = time.monotonic()
    n = 0
    while time.monotonic() - t0 < duration_s:
        topic.publish(message)
        n += 1
        time.sleep(max(0.0, t0 + n * 0.02 - time.monotonic()))


# -- the emulator, with the plain roslibpy client --------------------------------------------


def test_twist_stamped_drives_forward_under_the_acceleration_limit(emulator_factory) -> None:
    """1 s of TwistStamped at 0.2 m/s, then a zero twist: x ≈ 0.2 m (the ramps up and down
    cancel: v²/2a each), no sideways motion, no turn; the emulator says it is an emulator."""
    emu = emulator_factory()
    assert "EMULATOR" in emu.output() and "not a MiR" in emu.output()
    obs = Observer(emu.port)
    ros = roslibpy.Ros("127.0.0.1", emu.port, transport="asyncio")
    ros.run(timeout=10)
    cmd = roslibpy.Topic(ros, "/cmd_vel", "geometry_msgs/TwistStamped")
    publish_for(cmd, twist_stamped(0.2, 0.0), 1.0)
    cmd.publish(twist_stamped(0.0, 0.0))
    x, y, theta, _ = obs.wait_at_rest()
    assert x == pytest.approx(0.2, abs=0.03)
    assert abs(y) < 1e-9 and abs(theta) < 1e-9
    speeds = [m["twist"]["twist"]["linear"]["x"] for m in obs.odom]
    assert max(speeds) == pytest.approx(0.2, abs=1e-9)  # reached the command, not beyond
    ros.close()
    obs.close()


def test_twist_stamped_turns_the_base_in_place(emulator_factory) -> None:
    """1 s of TwistStamped at ω = 0.5 rad/s, then zero: θ ≈ 0.5 rad, the base does not move."""
    emu = emulator_factory()
    obs = Observer(emu.port)
    ros = roslibpy.Ros("127.0.0.1", emu.port, transport="asyncio")
    ros.run(timeout=10)
    cmd = roslibpy.Topic(ros, "/cmd_vel", "geometry_msgs/TwistStamped")
    publish_for(cmd, twist_stamped(0.0, 0.5), 1.0)
    cmd.publish(twist_stamped(0.0, 0.0))
    x, y, theta, _ = obs.wait_at_rest()
    assert theta == pytest.approx(0.5, abs=0.06)
    assert abs(x) < 1e-9 and abs(y) < 1e-9
    ros.close()
    obs.close()


def test_plain_twist_is_ignored_with_a_warning(emulator_factory) -> None:
    """A geometry_msgs/Twist on /cmd_vel does not move the base, and the emulator warns."""
    emu = emulator_factory()
    obs = Observer(emu.port)
    ros = roslibpy.Ros("127.0.0.1", emu.port, transport="asyncio")
    ros.run(timeout=10)
    cmd = roslibpy.Topic(ros, "/cmd_vel", "geometry_msgs/Twist")
    twist = roslibpy.Message(
        {"linear": {"x": 0.3, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.4}}
    )
    publish_for(cmd, twist, 1.0)
    n = len(obs.odom)
    wait_for(lambda: len(obs.odom) > n + 5, "more /odom")
    assert obs.pose() == (0.0, 0.0, 0.0, 0.0)
    assert all(m["twist"]["twist"]["linear"]["x"] == 0.0 for m in obs.odom)
    wait_for(lambda: "geometry_msgs/Twist" in emu.output(), "the warning")
    assert "ignored" in emu.output()
    ros.close()
    obs.close()


def test_the_base_stops_half_a_second_after_the_commands_stop(emulator_factory) -> None:
    """When TwistStamped messages stop (no zero twist), the base keeps the last command for
    the 0.5 s timeout, then decelerates to rest: it travels ≈ v·0.5 + v²/2a after the last."""
    emu = emulator_factory()
    obs = Observer(emu.port)
    ros = roslibpy.Ros("127.0.0.1", emu.port, transport="asyncio")
    ros.run(timeout=10)
    cmd = roslibpy.Topic(ros, "/cmd_vel", "geometry_msgs/TwistStamped")
    v = 0.3
    publish_for(cmd, twist_stamped(v, 0.0), 0.8)
    x_last_command = obs.pose()[0]
    x_rest, _, _, _ = obs.wait_at_rest()
    expected = v * TIMEOUT_S + v * v / (2 * A_MAX)  # 0.1725 m
    assert x_rest - x_last_command == pytest.approx(expected, abs=0.05)
    assert "no TwistStamped for 0.5 s: stopping (emulator rule)" in emu.output()
    ros.close()
    obs.close()


def test_an_invalid_injection_is_refused_with_one_line() -> None:
    """``--inject`` with an unknown event or a bad time: exit code 2, one line on stderr."""
    env = dict(os.environ)
    root = str(Path(teachapp.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    for bad in ("explode@1", "pause", "pause@-1", "pause@soon"):
        done = subprocess.run(
            [sys.executable, "-m", "teachapp.emulators.mir", "--inject", bad],
            capture_output=True,
            text=True,
            env=env,
            timeout=60,
        )
        assert done.returncode == 2, done
        assert len(done.stderr.strip().splitlines()) == 1 and "--inject" in done.stderr


# -- the base backend ------------------------------------------------------------------------


def test_the_backend_is_a_mobile_base_that_drives_and_reads_odometry(emulator_factory) -> None:
    """MirBase: connected and ready in ManualControl; send_twist (called at 500 Hz, latest
    wins) drives the base; read() returns the odometry; stop() brings it to rest."""
    emu = emulator_factory()
    base: MobileBase = MirBase("127.0.0.1", emu.port)
    base.connect()
    try:
        first = base.read()
        assert isinstance(first, BaseReading)
        assert first.connected and first.ready and first.state_text == "ManualControl"
        t0 = time.monotonic()
        while time.monotonic() - t0 < 1.0:
            base.send_twist(0.2, 0.0)
            time.sleep(0.002)
        base.stop()
        wait_for(lambda: base.read().v_m_s == 0.0, "the base at rest")
        reading = base.read()
        assert reading.pose_world[0] == pytest.approx(0.2, abs=0.03)
        assert reading.ready and reading.connected
    finally:
        base.disconnect()
    assert not base.read().connected
    base.disconnect()  # idempotent


def test_the_backend_reports_leaving_manual_mode_and_does_not_resume(emulator_factory) -> None:
    """The MiR leaves ManualControl (injected Pause): ready=False with the MiR's state text and
    the base stops; back in ManualControl it is ready again but stays at rest until a new
    command (the latest twist was cleared)."""
    emu = emulator_factory("--inject", "pause@2.5", "--inject", "manual@4")
    base = MirBase("127.0.0.1", emu.port)
    base.connect()
    try:
        # The control thread commands every tick while the base is ready (the runtime halts
        # teaching when it is not).
        control = ControlThread(base, 0.1, 0.0, keep_going=lambda: base.read().ready)
        wait_for(lambda: not base.read().ready, "ready=False")
        control.halt()
        reading = base.read()
        assert reading.connected and "Pause" in reading.state_text
        wait_for(lambda: base.read().ready, "ready again")
        wait_for(lambda: base.read().v_m_s == 0.0, "the base at rest")
        x_rest = base.read().pose_world[0]
        assert x_rest > 0.05  # it had moved before the pause
        time.sleep(1.0)
        assert base.read().pose_world[0] == x_rest  # nothing resumed on its own
        control = ControlThread(base, 0.1, 0.0)  # new commands move it again
        wait_for(lambda: base.read().pose_world[0] > x_rest + 0.01, "motion on a new command")
        control.halt()
    finally:
        base.disconnect()


def test_the_backend_reports_a_dropped_connection(emulator_factory) -> None:
    """The emulator drops the connection: connected=False, ready=False, the text says so, and
    it stays so (no silent reconnect)."""
    emu = emulator_factory("--inject", "drop@1.5")
    base = MirBase("127.0.0.1", emu.port)
    base.connect()
    try:
        assert base.read().connected
        wait_for(lambda: not base.read().connected, "connected=False")
        reading = base.read()
        assert not reading.ready and "lost" in reading.state_text
        time.sleep(2.5)  # roslibpy would have reconnected after ~1 s
        assert not base.read().connected
    finally:
        base.disconnect()


def test_disconnect_sends_a_zero_twist_that_stops_the_base_at_once(emulator_factory) -> None:
    """disconnect() while driving at 0.3 m/s: the base stops within v²/2a ≈ 0.023 m, far less
    than the ≈ 0.17 m the emulator's 0.5 s timeout alone would let it run."""
    emu = emulator_factory()
    obs = Observer(emu.port)
    base = MirBase("127.0.0.1", emu.port)
    base.connect()
    control = ControlThread(base, 0.3, 0.0)  # still commanding while it disconnects
    wait_for(lambda: obs.pose()[3] == pytest.approx(0.3), "cruise speed")
    time.sleep(0.3)
    x_disconnect = obs.pose()[0]
    base.disconnect()
    x_rest, _, _, _ = obs.wait_at_rest()
    control.halt()
    assert x_rest - x_disconnect < 0.3 * 0.3 / (2 * A_MAX) + 0.04
    obs.close()


def test_a_hung_control_thread_stops_the_base(emulator_factory) -> None:
    """The control thread stops calling send_twist (a hang) while the connection stays up: the
    twist expires after 0.1 s and the sender sends zero; the base stops within about
    v·0.1 + v²/2a ≈ 0.05 m, not the ≈ 0.17 m of the emulator's own 0.5 s timeout."""
    emu = emulator_factory()
    obs = Observer(emu.port)
    base = MirBase("127.0.0.1", emu.port)
    base.connect()
    try:
        control = ControlThread(base, 0.3, 0.0)
        wait_for(lambda: obs.pose()[3] == pytest.approx(0.3), "cruise speed")
        time.sleep(0.3)
        control.halt()
        x_hang = obs.pose()[0]
        x_rest, _, _, _ = obs.wait_at_rest()
        assert x_rest - x_hang < 0.3 * 0.1 + 0.3 * 0.3 / (2 * A_MAX) + 0.05
        assert base.read().connected  # the link stayed up: the expiry stopped it
    finally:
        base.disconnect()
        obs.close()


KILLED_CLIENT = """
import sys, time
from teachapp.robot.mir.base import MirBase
base = MirBase("127.0.0.1", int(sys.argv[1]))
base.connect()
print("driving", flush=True)
while True:
    base.send_twist(0.3, 0.0)
    time.sleep(0.002)
"""


def test_a_killed_client_leaves_the_base_to_the_emulator_timeout(emulator_factory) -> None:
    """SIGKILL of a process driving the base at 0.3 m/s (no zero twist can be sent): the
    emulator's 0.5 s command timeout stops the base, ≈ v·0.5 + v²/2a after the kill."""
    emu = emulator_factory()
    obs = Observer(emu.port)
    env = dict(os.environ)
    root = str(Path(teachapp.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    client = subprocess.Popen(
        [sys.executable, "-c", KILLED_CLIENT, str(emu.port)],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        assert client.stdout is not None and client.stdout.readline().strip() == "driving"
        wait_for(lambda: obs.pose()[3] == pytest.approx(0.3), "cruise speed")
        client.kill()
        client.wait(10)
        x_kill = obs.pose()[0]
        x_rest, _, _, _ = obs.wait_at_rest()
        assert x_rest - x_kill == pytest.approx(0.3 * TIMEOUT_S + 0.3**2 / (2 * A_MAX), abs=0.06)
    finally:
        if client.poll() is None:
            client.kill()
            client.wait(10)
        obs.close()


def test_a_refused_port_is_one_robot_error_naming_the_address() -> None:
    """No rosbridge on the port: connect() raises RobotError at once, naming host and port."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    base = MirBase("127.0.0.1", port)
    with pytest.raises(RobotError, match=f"127.0.0.1:{port}"):
        base.connect()
    assert not base.read().connected


def test_a_read_only_backend_reads_but_never_commands(emulator_factory) -> None:
    """MirBase(command=False), as a check that must disturb nothing uses it: it reads the
    odometry and state, and send_twist does not move the base."""
    emu = emulator_factory()
    obs = Observer(emu.port)
    base = MirBase("127.0.0.1", emu.port, command=False)
    base.connect()
    try:
        reading = base.read()
        assert reading.connected and reading.state_text == "ManualControl"
        for _ in range(500):
            base.send_twist(0.3, 0.3)
            time.sleep(0.002)
        n = len(obs.odom)
        wait_for(lambda: len(obs.odom) > n + 5, "more /odom")
        assert all(m["twist"]["twist"]["linear"]["x"] == 0.0 for m in obs.odom)
        assert obs.pose()[:2] == (0.0, 0.0)
    finally:
        base.disconnect()
        obs.close()


def test_the_emulator_answers_rosapi_topics_and_refuses_other_services(emulator_factory) -> None:
    """roslibpy's get_topics() lists the three emulated topics with their types; any other
    service call fails (result false) instead of hanging."""
    emu = emulator_factory()
    ros = roslibpy.Ros("127.0.0.1", emu.port, transport="asyncio")
    ros.run(timeout=10)
    try:
        assert sorted(ros.get_topics()) == ["/cmd_vel", "/odom", "/robot_state"]
        service = roslibpy.Service(ros, "/rosapi/nodes", "rosapi/Nodes")
        with pytest.raises(roslibpy.core.ServiceException, match="not emulated"):
            service.call(roslibpy.ServiceRequest(), timeout=10)
    finally:
        ros.close()
