"""An EMULATOR of a MiR base's rosbridge interface: a test double with its own rules, not a MiR.

Example::

    python -m teachapp.emulators.mir --host 127.0.0.1 --port 9090
    python -m teachapp.emulators.mir --port 0 --inject pause@3 --inject drop@6

It speaks the rosbridge v2 protocol (JSON over a websocket) well enough for the real
``roslibpy`` client, on the topics the DFKI ``mir_robot`` driver uses to drive a MiR. That path
(``/cmd_vel`` through the MiR's rosbridge) is the community driver's, not an interface MiR
documents. Operations: ``advertise``, ``unadvertise``, ``publish``, ``subscribe``,
``unsubscribe``, ``call_service`` (``/rosapi/topics`` only; any other service answers
``result: false``). ``roslibpy`` 2.1.0 sends nothing on connect besides these.

Topics::

    /cmd_vel      ◀ geometry_msgs/TwistStamped   (a plain geometry_msgs/Twist is ignored with a
                                                  warning, as MiR software ≥ 2.7 ignores it)
    /odom         ▶ nav_msgs/Odometry  at 50 Hz   (frame odom → base_footprint)
    /robot_state  ▶ mir_msgs/RobotState           (on subscribe, on every change and at 1 Hz)

The emulator's own rules (none of them is a claim about a real MiR):

- Motion is a unicycle (ẋ along the heading, θ̇; no sideways motion) with the velocity and
  acceleration limits of the DFKI ``mir_robot`` MiR100 model
  (``mir_description/config/diffdrive_controller.yaml``): |v| ≤ 1.0 m/s, |a| ≤ 2.0 m/s²,
  |ω| ≤ 1.5 rad/s, |α| ≤ 2.5 rad/s². Commands beyond the limits are clamped; the velocity
  follows the command under the acceleration limits, also when slowing down.
- When no TwistStamped has arrived for 0.5 s, the command becomes zero (the base decelerates
  to rest under the same limits).
- The base moves only in the state ``ManualControl`` (11), the state it starts in; in any other
  state the command is zero and ``/cmd_vel`` is ignored. ``/robot_state`` is the emulator's
  representation of ``mir_msgs/RobotState`` as the DFKI driver relays it:
  ``{"robot_state": <uint8>, "robot_state_string": <str>}`` with the constants of that message
  (3 Ready, 4 Pause, 5 Executing, 10 EmergencyStop, 11 ManualControl, 12 Error).
- ``--inject EVENT@T`` acts T seconds after the first client connected: ``manual``, ``ready``,
  ``pause``, ``executing``, ``estop``, ``error`` set the robot state; ``drop`` aborts every
  open connection (without a websocket close, as a lost network would), and later connections
  are accepted again.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import math
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from teachapp.errors import InvalidInputError

V_MAX_M_S = 1.0  # [m/s]     DFKI mir_description diffdrive_controller.yaml (MiR100 model)
A_MAX_M_S2 = 2.0  # [m/s²]
W_MAX_RAD_S = 1.5  # [rad/s]
ALPHA_MAX_RAD_S2 = 2.5  # [rad/s²]
CMD_TIMEOUT_S = 0.5  # [s]  the emulator's rule: no TwistStamped for this long → zero command
ODOM_RATE_HZ = 50.0  # [Hz]
STATE_PERIOD_S = 1.0  # [s]  /robot_state repeated this often
SUBSTEP_S = 0.002  # [s]   integration step inside one odometry period

ROBOT_STATES: dict[int, str] = {
    3: "Ready",
    4: "Pause",
    5: "Executing",
    10: "EmergencyStop",
    11: "ManualControl",
    12: "Error",
}
"""mir_msgs/RobotState constants (DFKI ``mir_msgs/msg/RobotState.msg``) the emulator uses."""
STATE_MANUAL = 11
INJECT_STATES: dict[str, int] = {
    "ready": 3,
    "pause": 4,
    "executing": 5,
    "estop": 10,
    "manual": 11,
    "error": 12,
}
INJECT_EVENTS: tuple[str, ...] = (*INJECT_STATES, "drop")

TWIST_STAMPED = ("geometry_msgs/TwistStamped", "geometry_msgs/msg/TwistStamped")
TOPIC_TYPES: dict[str, str] = {
    "/cmd_vel": "geometry_msgs/TwistStamped",
    "/odom": "nav_msgs/Odometry",
    "/robot_state": "mir_msgs/RobotState",
}

BANNER = (
    "teachapp MiR EMULATOR (rosbridge v2 over websocket) - a test double with its own rules, "
    "not a MiR and not rosbridge"
)


class InjectionError(InvalidInputError):
    """An ``--inject`` value is not ``EVENT@T`` with a known event and T ≥ 0."""


@dataclass(frozen=True, slots=True)
class Injection:
    """One scripted event: ``event`` at ``t_s`` seconds after the first client connected."""

    event: str
    t_s: float

    @staticmethod
    def parse(text: str) -> Injection:
        """``"pause@3.5"`` → Injection("pause", 3.5); raises :class:`InjectionError`."""
        event, sep, t_text = text.strip().partition("@")
        valid = ", ".join(INJECT_EVENTS)
        if not sep or event not in INJECT_EVENTS:
            raise InjectionError(f"--inject {text!r}: expected EVENT@T with EVENT one of {valid}")
        try:
            t_s = float(t_text)
        except ValueError:
            raise InjectionError(f"--inject {text!r}: T must be a number of seconds") from None
        if not (math.isfinite(t_s) and t_s >= 0.0):
            raise InjectionError(f"--inject {text!r}: T must be a finite number ≥ 0 [s]")
        return Injection(event, t_s)


def _toward(value: float, target: float, max_change: float) -> float:
    if target > value:
        return min(target, value + max_change)
    return max(target, value - max_change)


def _clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


@dataclass(slots=True)
class UnicycleBase:
    """The emulated base: pose (x [m], y [m], θ [rad]) in the odometry frame, velocity (v, ω).

    Per step of dt, the velocity moves toward the clamped command by at most a·dt and α·dt, then
    the pose follows the exact arc of the mean velocity over the step::

        θ' = θ + ω̄ dt,   x' = x + v̄ dt cos(θ + ω̄ dt / 2) · sinc(ω̄ dt / 2),   (y: sin)
    """

    x_m: float = 0.0
    y_m: float = 0.0
    theta_rad: float = 0.0
    v_m_s: float = 0.0
    omega_rad_s: float = 0.0

    def step(self, dt_s: float, v_cmd_m_s: float, omega_cmd_rad_s: float) -> None:
        """Advance by ``dt_s`` [s] under the command (v [m/s], ω [rad/s])."""
        v0, w0 = self.v_m_s, self.omega_rad_s
        self.v_m_s = _toward(v0, _clamp(v_cmd_m_s, V_MAX_M_S), A_MAX_M_S2 * dt_s)
        self.omega_rad_s = _toward(
            w0, _clamp(omega_cmd_rad_s, W_MAX_RAD_S), ALPHA_MAX_RAD_S2 * dt_s
        )
        v = 0.5 * (v0 + self.v_m_s)
        dtheta = 0.5 * (w0 + self.omega_rad_s) * dt_s
        half = 0.5 * dtheta
        sinc = 1.0 if abs(half) < 1e-9 else math.sin(half) / half
        heading = self.theta_rad + half
        self.x_m += v * dt_s * math.cos(heading) * sinc
        self.y_m += v * dt_s * math.sin(heading) * sinc
        self.theta_rad = math.remainder(self.theta_rad + dtheta, 2.0 * math.pi)


def _stamp(t_unix_s: float) -> dict[str, int]:
    secs = int(t_unix_s)
    return {"secs": secs, "nsecs": int((t_unix_s - secs) * 1e9)}


def odometry_message(base: UnicycleBase, seq: int, t_unix_s: float) -> dict[str, Any]:
    """nav_msgs/Odometry (ROS 1 field names) of ``base``, as rosbridge serialises it."""
    half = 0.5 * base.theta_rad
    pose_cov = [0.0] * 36
    twist_cov = [0.0] * 36
    for i, (p, t) in enumerate(
        zip((1e-5, 1e-5, 1e6, 1e6, 1e6, 1e3), (0.1, 0.1, 1e6, 1e6, 1e6, 1e3), strict=True)
    ):
        pose_cov[7 * i], twist_cov[7 * i] = p, t
    return {
        "header": {"seq": seq, "stamp": _stamp(t_unix_s), "frame_id": "odom"},
        "child_frame_id": "base_footprint",
        "pose": {
            "pose": {
                "position": {"x": base.x_m, "y": base.y_m, "z": 0.0},
                "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)},
            },
            "covariance": pose_cov,
        },
        "twist": {
            "twist": {
                "linear": {"x": base.v_m_s, "y": 0.0, "z": 0.0},
                "angular": {"x": 0.0, "y": 0.0, "z": base.omega_rad_s},
            },
            "covariance": twist_cov,
        },
    }


def robot_state_message(state: int) -> dict[str, Any]:
    """The emulator's mir_msgs/RobotState: the uint8 constant and its name."""
    return {"robot_state": state, "robot_state_string": ROBOT_STATES.get(state, "Unknown")}


@dataclass(slots=True)
class _Client:
    ws: Any
    name: str
    subscriptions: dict[str, set[str]] = field(default_factory=dict)
    """topic → subscribe ids."""
    advertised: dict[str, str] = field(default_factory=dict)
    """topic → advertised type."""
    warned: set[str] = field(default_factory=set)


class MirEmulator:
    """The emulator's state and its rosbridge protocol handler (one asyncio loop)."""

    def __init__(self, injections: Sequence[Injection] = (), *, quiet: bool = False) -> None:
        self.base = UnicycleBase()
        self.state = STATE_MANUAL
        self.v_cmd_m_s = 0.0
        self.omega_cmd_rad_s = 0.0
        self.last_cmd_mono_s = -math.inf
        self.clients: list[_Client] = []
        self.injections = sorted(injections, key=lambda i: i.t_s)
        self.first_connect_mono_s: float | None = None
        self.quiet = quiet
        self._seq = 0
        self._n_clients = 0

    def say(self, text: str) -> None:
        """One line of the emulator's log on stdout (always prefixed: it is an emulator)."""
        if not self.quiet:
            print(f"[mir emulator] {text}", flush=True)

    # -- rosbridge operations -------------------------------------------------------------

    async def handle(self, ws: Any) -> None:
        """Serve one websocket connection until it closes."""
        self._n_clients += 1
        client = _Client(ws, f"client {self._n_clients} ({_peer(ws)})")
        self.clients.append(client)
        if self.first_connect_mono_s is None:
            self.first_connect_mono_s = time.monotonic()
        self.say(f"{client.name} connected")
        try:
            async for raw in ws:
                self._on_message(client, raw)
        except Exception as exc:  # a dropped or broken connection ends only this client
            self.say(f"{client.name}: connection ended without a close handshake ({exc})")
        finally:
            if client in self.clients:
                self.clients.remove(client)
            self.say(f"{client.name} disconnected")

    def _on_message(self, client: _Client, raw: str | bytes) -> None:
        try:
            message = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError):
            self.say(f"{client.name}: not JSON, ignored")
            return
        if not isinstance(message, dict):
            self.say(f"{client.name}: not a rosbridge operation, ignored")
            return
        op = message.get("op")
        topic = str(message.get("topic", ""))
        if op == "advertise":
            client.advertised[topic] = str(message.get("type", ""))
        elif op == "unadvertise":
            client.advertised.pop(topic, None)
        elif op == "subscribe":
            self._subscribe(client, topic, str(message.get("type", "")), message.get("id"))
        elif op == "unsubscribe":
            ids = client.subscriptions.get(topic, set())
            ids.discard(str(message.get("id")))
            if not ids or message.get("id") is None:
                client.subscriptions.pop(topic, None)
        elif op == "publish":
            if topic == "/cmd_vel":
                self._on_cmd_vel(client, message.get("msg"))
            else:
                self._warn_once(client, f"pub:{topic}", f"publish to {topic}: not emulated")
        elif op == "call_service":
            self._call_service(client, message)
        else:
            self._warn_once(client, f"op:{op}", f"operation {op!r} not emulated, ignored")

    def _subscribe(self, client: _Client, topic: str, type_: str, sub_id: object) -> None:
        want = TOPIC_TYPES.get(topic)
        if want is None or topic == "/cmd_vel":
            self._warn_once(client, f"sub:{topic}", f"subscribe to {topic}: not emulated, ignored")
            return
        if type_ and type_ not in (want, want.replace("/", "/msg/", 1)):
            self._warn_once(
                client, f"sub:{topic}", f"subscribe to {topic} as {type_}: it is {want}, ignored"
            )
            return
        client.subscriptions.setdefault(topic, set()).add(str(sub_id))
        if topic == "/robot_state":
            self._send(client, "/robot_state", robot_state_message(self.state))

    def _on_cmd_vel(self, client: _Client, msg: object) -> None:
        advertised = client.advertised.get("/cmd_vel", "")
        stamped = (
            isinstance(msg, dict)
            and isinstance(msg.get("twist"), dict)
            and "header" in msg
            and (advertised == "" or advertised in TWIST_STAMPED)
        )
        if not stamped:
            self._warn_once(
                client,
                "twist",
                f"/cmd_vel as {advertised or 'an unstamped message'}: ignored "
                "(the emulator, like MiR software >= 2.7, takes only geometry_msgs/TwistStamped)",
            )
            return
        assert isinstance(msg, dict)
        twist = msg["twist"]
        try:
            v = float(twist.get("linear", {}).get("x", 0.0))
            w = float(twist.get("angular", {}).get("z", 0.0))
        except (TypeError, ValueError, AttributeError):
            self._warn_once(client, "bad", "/cmd_vel with non-numeric fields: ignored")
            return
        if not (math.isfinite(v) and math.isfinite(w)):
            self._warn_once(client, "bad", "/cmd_vel with a non-finite value: ignored")
            return
        if self.state != STATE_MANUAL:
            self._warn_once(
                client,
                f"state:{self.state}",
                f"/cmd_vel ignored in state {ROBOT_STATES.get(self.state, self.state)}",
            )
            return
        self.v_cmd_m_s, self.omega_cmd_rad_s = v, w
        self.last_cmd_mono_s = time.monotonic()

    def _call_service(self, client: _Client, message: dict[str, Any]) -> None:
        service = message.get("service")
        reply: dict[str, Any] = {"op": "service_response", "service": service}
        if "id" in message:
            reply["id"] = message["id"]
        if service == "/rosapi/topics":
            reply["values"] = {"topics": list(TOPIC_TYPES), "types": list(TOPIC_TYPES.values())}
            reply["result"] = True
        else:
            reply["values"] = f"service {service} is not emulated"
            reply["result"] = False
        self._send_raw(client, reply)

    def _warn_once(self, client: _Client, key: str, text: str) -> None:
        if key not in client.warned:
            client.warned.add(key)
            self.say(f"WARNING {client.name}: {text}")

    def _send(self, client: _Client, topic: str, msg: dict[str, Any]) -> None:
        self._send_raw(client, {"op": "publish", "topic": topic, "msg": msg})

    def _send_raw(self, client: _Client, message: dict[str, Any]) -> None:
        from websockets.asyncio.server import broadcast

        broadcast([client.ws], json.dumps(message))  # never blocks on a slow client

    def _publish(self, topic: str, msg: dict[str, Any]) -> None:
        from websockets.asyncio.server import broadcast

        targets = [c.ws for c in self.clients if c.subscriptions.get(topic)]
        if targets:
            broadcast(targets, json.dumps({"op": "publish", "topic": topic, "msg": msg}))

    # -- the base and the script ----------------------------------------------------------

    def set_state(self, state: int) -> None:
        """Change the robot state (stops the base outside ManualControl) and publish it."""
        if state == self.state:
            return
        self.state = state
        if state != STATE_MANUAL:
            self.v_cmd_m_s = self.omega_cmd_rad_s = 0.0
        self.say(f"robot state -> {state} {ROBOT_STATES.get(state, 'Unknown')}")
        self._publish("/robot_state", robot_state_message(state))

    def _run_injections(self, now_mono_s: float) -> None:
        if self.first_connect_mono_s is None:
            return
        while self.injections and now_mono_s - self.first_connect_mono_s >= self.injections[0].t_s:
            inj = self.injections.pop(0)
            self.say(f"inject {inj.event}@{inj.t_s:g}")
            if inj.event == "drop":
                for client in list(self.clients):
                    transport = getattr(client.ws, "transport", None)
                    if transport is not None:
                        transport.abort()
            else:
                self.set_state(INJECT_STATES[inj.event])

    async def physics(self) -> None:
        """Integrate the base and publish /odom at 50 Hz, /robot_state at 1 Hz, forever."""
        period = 1.0 / ODOM_RATE_HZ
        last = time.monotonic()
        next_tick = last + period
        next_state = last
        while True:
            await asyncio.sleep(max(0.0, next_tick - time.monotonic()))
            now = time.monotonic()
            next_tick = max(next_tick + period, now)  # late: skip, do not catch up in a burst
            self._run_injections(now)
            if now - self.last_cmd_mono_s > CMD_TIMEOUT_S and (
                self.v_cmd_m_s or self.omega_cmd_rad_s
            ):
                self.v_cmd_m_s = self.omega_cmd_rad_s = 0.0
                self.say(f"no TwistStamped for {CMD_TIMEOUT_S:g} s: stopping (emulator rule)")
            dt = now - last
            last = now
            n = max(1, math.ceil(dt / SUBSTEP_S))
            for _ in range(n):
                self.base.step(dt / n, self.v_cmd_m_s, self.omega_cmd_rad_s)
            self._seq += 1
            self._publish("/odom", odometry_message(self.base, self._seq, time.time()))
            if now >= next_state:
                next_state = now + STATE_PERIOD_S
                self._publish("/robot_state", robot_state_message(self.state))


def _peer(ws: Any) -> str:
    try:
        host, port = ws.remote_address[:2]
        return f"{host}:{port}"
    except (AttributeError, TypeError, ValueError):
        return "?"


async def serve(
    host: str, port: int, injections: Sequence[Injection] = (), *, quiet: bool = False
) -> None:
    """Run the emulator on ``host:port`` until cancelled (port 0: any free port, printed)."""
    from websockets.asyncio.server import serve as ws_serve

    emulator = MirEmulator(injections, quiet=quiet)
    # A client probing the port without a websocket handshake is not worth a traceback.
    ws_logger = logging.getLogger("teachapp.emulators.mir.websockets")
    ws_logger.setLevel(logging.CRITICAL)
    async with ws_serve(emulator.handle, host, port, compression=None, logger=ws_logger) as server:
        bound = [s.getsockname() for s in server.sockets]
        actual = bound[0][1] if bound else port
        print(BANNER, flush=True)
        print(f"[mir emulator] listening on ws://{host}:{actual}", flush=True)
        await emulator.physics()


def run(host: str = "127.0.0.1", port: int = 9090, injections: Sequence[Injection] = ()) -> None:
    """Run the emulator in the foreground until SIGINT/SIGTERM."""
    loop = asyncio.new_event_loop()
    task = loop.create_task(serve(host, port, injections))
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            loop.add_signal_handler(sig, task.cancel)
        except (NotImplementedError, RuntimeError):  # not the main thread / platform
            pass
    try:
        loop.run_until_complete(task)
    except asyncio.CancelledError:
        print("[mir emulator] stopped", flush=True)
    finally:
        loop.close()


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m teachapp.emulators.mir [--host H] [--port P] [--inject EVENT@T ...]``."""
    parser = argparse.ArgumentParser(
        prog="python -m teachapp.emulators.mir",
        description=BANNER + ". Rules: see the module docstring and docs/hardware-mir.md.",
    )
    parser.add_argument("--host", default="127.0.0.1", help="address to bind (127.0.0.1)")
    parser.add_argument("--port", type=int, default=9090, help="port (9090; 0: any free port)")
    parser.add_argument(
        "--inject",
        action="append",
        default=[],
        metavar="EVENT@T",
        help=f"at T s after the first client connected: one of {', '.join(INJECT_EVENTS)}",
    )
    args = parser.parse_args(list(argv) if argv is not None else None)
    try:
        injections = [Injection.parse(text) for text in args.inject]
    except InjectionError as exc:
        sys.stderr.write(f"mir emulator: error: {exc}\n")
        return 2
    if not 0 <= args.port <= 65535:
        sys.stderr.write(f"mir emulator: error: --port {args.port}: must be 0..65535\n")
        return 2
    try:
        run(args.host, args.port, injections)
    except OSError as exc:
        sys.stderr.write(f"mir emulator: error: cannot listen on {args.host}:{args.port}: {exc}\n")
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
