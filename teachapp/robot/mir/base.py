"""A MiR base over rosbridge with ``roslibpy``: the :class:`~teachapp.robot.base_drive.MobileBase`
of a real MiR.

Usage::

    base = MirBase("192.168.12.20")          # rosbridge on port 9090 of the MiR
    base.connect()                           # RobotError with one line on failure
    base.send_twist(0.1, 0.0)                # from the 500 Hz control thread; never blocks
    reading = base.read()                    # odometry, connected, ready, the MiR's state text
    base.disconnect()                        # zero twist, then close

    MirBase(host, command=False)             # read only (robot-check): never touches /cmd_vel

**Not an official MiR interface.** MiR's documented REST API is mission based and has no
velocity command. This backend drives the base the way the community DFKI ``mir_robot``
driver does: ``geometry_msgs/TwistStamped`` on the MiR's internal ROS topic ``/cmd_vel``
through its rosbridge (websocket, port 9090); MiR software ≥ 2.7 ignores a plain ``Twist``.
Odometry comes from ``/odom`` (nav_msgs/Odometry), the robot state from ``/robot_state``
(mir_msgs/RobotState).

Data flow::

    control thread ── send_twist(v, ω) ──▶ LatestTwistSender ──(rate_hz, own thread)──▶ /cmd_vel
    /odom, /robot_state ──(roslibpy's loop thread)──▶ latest values ──▶ read() (never blocks)

Rules:

- ``/cmd_vel`` carries the latest twist at ``rate_hz`` (default 40 Hz, 25–50 Hz allowed), a
  zero twist whenever the base is not ready; :meth:`stop` sends a zero twist at once,
  :meth:`disconnect` a zero twist before it closes.
- A twist expires ``command_max_age_s`` (default 0.1 s: 50 ticks of the 500 Hz loop) after the
  last :meth:`send_twist`: the control loop calls it every tick, so a hung control thread stops
  the base instead of the sender repeating its last command. (If the whole process dies, the
  stream stops and only the MiR's own behaviour stops the base: see docs/hardware-mir.md.)
- Ready means: connected, the last ``/robot_state`` is one of ``accept_states`` (default
  ManualControl only: a MiR that leaves manual/remote mode, pauses, enters an emergency stop or
  an error is not ready, and the reading says the MiR's state text) and the last ``/odom`` is
  younger than ``odom_timeout_s``. On becoming not ready the latest twist is cleared: the base
  does not resume on its own when the state comes back; a new command is needed.
- A closed connection, or no ``/odom`` for ``odom_timeout_s``, is a lost connection:
  ``connected=False`` until :meth:`connect` is called again. roslibpy's automatic reconnect is
  switched off for this connection.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Iterable
from typing import Any

from teachapp.errors import RobotError
from teachapp.robot.base_drive import BaseReading
from teachapp.robot.mir.messages import (
    STATE_MANUAL_CONTROL,
    STATE_NAMES,
    TOPIC_CMD_VEL,
    TOPIC_ODOM,
    TOPIC_ROBOT_STATE,
    TYPE_ODOMETRY,
    TYPE_ROBOT_STATE,
    TYPE_TWIST_STAMPED,
    RobotStateReading,
    odometry_fields,
    twist_stamped,
)
from teachapp.robot.mir.sender import LatestTwistSender

RATE_MIN_HZ = 25.0  # [Hz]
RATE_MAX_HZ = 50.0  # [Hz]


class MirBase:
    """A MiR base commanded by ``TwistStamped`` on ``/cmd_vel`` over rosbridge (module doc)."""

    def __init__(
        self,
        host: str,
        port: int = 9090,
        *,
        rate_hz: float = 40.0,
        connect_timeout_s: float = 3.0,
        odom_timeout_s: float = 0.5,
        accept_states: Iterable[int] = (STATE_MANUAL_CONTROL,),
        command: bool = True,
        command_max_age_s: float = 0.1,
    ) -> None:
        """``command=False``: read odometry and state only; /cmd_vel is never advertised or
        published (a check that must disturb nothing), :meth:`send_twist` does nothing."""
        if not RATE_MIN_HZ <= rate_hz <= RATE_MAX_HZ:
            raise RobotError(
                f"MiR command rate {rate_hz} Hz: must be {RATE_MIN_HZ:g}-{RATE_MAX_HZ:g} Hz"
            )
        if not (math.isfinite(odom_timeout_s) and odom_timeout_s > 0.0):
            raise RobotError(f"MiR odometry timeout {odom_timeout_s} s: must be > 0")
        if not (math.isfinite(command_max_age_s) and command_max_age_s > 0.0):
            raise RobotError(f"MiR command max age {command_max_age_s} s: must be > 0")
        self.host = host
        self.port = int(port)
        self.rate_hz = float(rate_hz)
        self.connect_timeout_s = float(connect_timeout_s)
        self.odom_timeout_s = float(odom_timeout_s)
        self._odom_timeout_ns = int(self.odom_timeout_s * 1e9)
        self.accept_states = frozenset(int(s) for s in accept_states)
        self.command = bool(command)
        self.command_max_age_s = float(command_max_age_s)
        self._lock = threading.Lock()
        self._ros: Any = None
        self._cmd_topic: Any = None
        self._sender: LatestTwistSender | None = None
        self._first_data = threading.Event()
        self._reset()

    def _reset(self) -> None:
        self._pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._v_m_s = 0.0
        self._omega_rad_s = 0.0
        self._odom_mono_ns: int | None = None
        self._state: RobotStateReading | None = None
        self._connected = False
        self._lost_reason = ""
        self._closing = False
        self._was_ready = False
        self._first_data.clear()
        self._refresh()

    def _refresh(self) -> None:
        """With the lock held (or before any thread runs): rebuild the reading read() returns.

        Called on every change (odometry, state, connection), so read() costs one reference.
        """
        ready, text = self._readiness()
        self._reading = BaseReading(
            t_ns=self._odom_mono_ns if self._odom_mono_ns is not None else time.monotonic_ns(),
            pose_world=self._pose,
            v_m_s=self._v_m_s,
            omega_rad_s=self._omega_rad_s,
            connected=self._connected,
            ready=ready,
            state_text=text,
        )

    @property
    def where(self) -> str:
        return f"MiR rosbridge at {self.host}:{self.port}"

    # -- MobileBase ------------------------------------------------------------------------

    def connect(self) -> None:
        """Connect, subscribe to /odom and /robot_state, wait for both, start /cmd_vel.

        Raises :class:`RobotError` (one line naming the address) when the port refuses, the
        websocket does not open or no odometry and state arrive within ``connect_timeout_s``.
        """
        if self._connected:
            return
        self._reset()
        try:  # a refused or unreachable port is reported at once, not after a timeout
            socket.create_connection((self.host, self.port), self.connect_timeout_s).close()
        except OSError as exc:
            raise RobotError(f"{self.where}: {exc.strerror or exc}") from None
        import roslibpy

        try:  # RuntimeError: another roslibpy transport already bound in this process
            ros = roslibpy.Ros(self.host, self.port, transport="asyncio")
        except RuntimeError as exc:
            raise RobotError(f"{self.where}: roslibpy: {exc}") from None
        ros.factory.maxRetries = 0  # this connection: a loss is final, no silent reconnect
        ros.on("close", self._on_close)
        try:
            ros.run(timeout=self.connect_timeout_s)
        except roslibpy.core.RosTimeoutError:
            ros.close()
            raise RobotError(
                f"{self.where}: no websocket within {self.connect_timeout_s:g} s"
            ) from None
        self._ros = ros
        with self._lock:
            self._connected = True
            self._refresh()
        odom = roslibpy.Topic(
            ros, TOPIC_ODOM, TYPE_ODOMETRY, queue_length=1, reconnect_on_close=False
        )
        odom.subscribe(self._on_odom)
        state = roslibpy.Topic(
            ros, TOPIC_ROBOT_STATE, TYPE_ROBOT_STATE, queue_length=1, reconnect_on_close=False
        )
        state.subscribe(self._on_state)
        if self.command:
            self._cmd_topic = roslibpy.Topic(
                ros, TOPIC_CMD_VEL, TYPE_TWIST_STAMPED, queue_size=1, reconnect_on_close=False
            )
            self._cmd_topic.advertise()
        if not self._first_data.wait(self.connect_timeout_s):
            missing = " and ".join(
                name
                for name, seen in (
                    ("/odom", self._odom_mono_ns is not None),
                    ("/robot_state", self._state is not None),
                )
                if not seen
            )
            self.disconnect()
            raise RobotError(f"{self.where}: no {missing} within {self.connect_timeout_s:g} s")
        if self.command:
            self._sender = LatestTwistSender(
                self._publish, self.rate_hz, max_age_s=self.command_max_age_s, name="mir-cmd-vel"
            )

    def read(self) -> BaseReading:
        """The latest odometry and state; never blocks on the network (one reference, and
        the lock only when the odometry has just timed out)."""
        reading = self._reading
        odom_ns = self._odom_mono_ns
        if reading.connected and odom_ns is not None:
            if time.monotonic_ns() - odom_ns > self._odom_timeout_ns:
                with self._lock:
                    self._check_odom_age(time.monotonic_ns())
                    reading = self._reading
        return reading

    def send_twist(self, v_m_s: float, omega_rad_s: float) -> None:
        """Latest wins; sent at ``rate_hz`` by the sender thread, for at most
        ``command_max_age_s`` unless renewed. A non-finite value is zero."""
        sender = self._sender
        if sender is None:
            return
        if math.isfinite(v_m_s) and math.isfinite(omega_rad_s):
            sender.set(float(v_m_s), float(omega_rad_s))
        else:
            sender.zero_now()

    def stop(self) -> None:
        """Zero twist now (the sender thread publishes it at once)."""
        if self._sender is not None:
            self._sender.zero_now()

    def disconnect(self) -> None:
        """Zero twist, then close the connection; idempotent."""
        sender, self._sender = self._sender, None
        if sender is not None:
            sender.close()
        ros, self._ros = self._ros, None
        cmd_topic, self._cmd_topic = self._cmd_topic, None
        with self._lock:
            connected = self._connected
            self._closing = True
            self._connected = False
            if not self._lost_reason:
                self._lost_reason = "disconnected"
            self._refresh()
        if ros is None:
            return
        if connected and cmd_topic is not None:
            try:  # queued on roslibpy's loop before the close: the zero twist goes out first
                self._send(0.0, 0.0, cmd_topic)
            except Exception:
                pass
        try:
            ros.close(timeout=self.connect_timeout_s)
        except Exception:  # closing an already broken connection
            pass

    # -- internals -------------------------------------------------------------------------

    def _send(self, v_m_s: float, omega_rad_s: float, topic: Any) -> None:
        import roslibpy

        topic.publish(roslibpy.Message(twist_stamped(v_m_s, omega_rad_s, time.time())))

    def _publish(self, v_m_s: float, omega_rad_s: float) -> None:
        """The sender thread's publish: the twist when ready, else a zero twist (and the latest
        twist cleared, so a returning state does not resume an old command)."""
        now_ns = time.monotonic_ns()
        with self._lock:
            self._check_odom_age(now_ns)
            if not self._connected:
                return  # publishing into a closed roslibpy connection would queue forever
            ready = self._reading.ready
            if not ready and self._was_ready and self._sender is not None:
                self._sender.set(0.0, 0.0)
            self._was_ready = ready
        if not ready:
            v_m_s = omega_rad_s = 0.0
        topic = self._cmd_topic
        if topic is not None:
            self._send(v_m_s, omega_rad_s, topic)

    def _check_odom_age(self, now_ns: int) -> None:
        """With the lock held: no /odom for ``odom_timeout_s`` after the first is a lost link."""
        if self._connected and self._odom_mono_ns is not None:
            age_s = (now_ns - self._odom_mono_ns) * 1e-9
            if age_s > self.odom_timeout_s:
                self._connected = False
                self._lost_reason = f"no /odom for {age_s:.2f} s (connection lost)"
                self._refresh()

    def _readiness(self) -> tuple[bool, str]:
        """With the lock held: (ready, the text to show)."""
        if not self._connected:
            return False, f"{self.where}: {self._lost_reason or 'not connected'}"
        state = self._state
        if state is None:
            return False, "waiting for /robot_state"
        if self._odom_mono_ns is None:
            return False, f"{state.text}; waiting for /odom"
        if state.state not in self.accept_states:
            wanted = " or ".join(STATE_NAMES.get(s, str(s)) for s in sorted(self.accept_states))
            return False, f"{state.text} (the MiR must be in {wanted} to be hand guided)"
        return True, state.text

    def _on_odom(self, msg: Any) -> None:
        try:
            pose, v, omega = odometry_fields(msg)
        except RobotError:
            return  # an invalid message is not odometry: it ages out like a missing one
        with self._lock:
            self._pose, self._v_m_s, self._omega_rad_s = pose, v, omega
            self._odom_mono_ns = time.monotonic_ns()
            self._refresh()
            if self._state is not None:
                self._first_data.set()

    def _on_state(self, msg: Any) -> None:
        try:
            reading = RobotStateReading.from_message(msg)
        except RobotError:
            return
        with self._lock:
            self._state = reading
            self._refresh()
            if self._odom_mono_ns is not None:
                self._first_data.set()

    def _on_close(self, _proto: Any) -> None:
        with self._lock:
            if not self._closing:
                self._lost_reason = "connection lost"
            self._connected = False
            self._refresh()
