"""The emulator's process: RTDE server (30004), dashboard (29999), script port (30003), the clock.

One controller cycle (500 Hz e-series, 125 Hz CB3) on the clock thread::

    arm.step(dt) ─▶ control script cycle (registers) ─▶ each started RTDE client, when its
    period is due: one data package of its output recipe

RTDE rules emulated: the protocol version must be 2; output names the emulator does not know are
``NOT_FOUND`` (ur_rtde then throws); an input name another connection holds is ``IN_USE``; input
recipe ids are 1, 2, ... per connection in the order set up (ur_rtde assumes so); output data
flows after ``S`` until ``P``; input data packages are applied when they arrive, started or not
(ur_rtde 1.6.5's IO interface sets up its 16 input recipes and sends without ``S``); the output
rate is the requested one, at most the controller's.
"""

from __future__ import annotations

import os
import select
import socket
import struct
import sys
import threading
import time
from collections.abc import Callable

from teachapp.emulators.ur import dashboard, rtde, script
from teachapp.emulators.ur.arm import EmulatedArm
from teachapp.emulators.ur.config import EmulatorConfig

EMULATOR_PRIORITY = 15
"""SCHED_FIFO priority of every thread of the emulator, when allowed (a controller is real-time;
teachapp's control thread runs at 10)."""
MIN_SLEEP_S = 0.0002
"""Every controller cycle sleeps at least this long [s]: a real-time thread never spins."""


def _real_time() -> str:
    """SCHED_FIFO for this thread and the threads it starts; best effort, says what it did."""
    sched = getattr(os, "sched_setscheduler", None)
    if sched is None or not hasattr(os, "SCHED_FIFO"):
        return "normal priority"
    try:
        sched(0, os.SCHED_FIFO, os.sched_param(EMULATOR_PRIORITY))
    except OSError:
        return "normal priority (real-time scheduling refused)"
    return f"real-time priority (SCHED_FIFO {EMULATOR_PRIORITY})"


BANNER = (
    "teachapp UR controller EMULATOR (a test double of UR's published protocols with its own "
    "rules; not a robot, not URSim)"
)


class _Client:
    """One RTDE connection."""

    def __init__(self, conn: socket.socket, server: RtdeServer) -> None:
        self.conn = conn
        self.server = server
        self.send_lock = threading.Lock()
        self.output: rtde.Recipe | None = None
        self.output_period_s = 0.002
        self.next_send_s = 0.0
        self.inputs: dict[int, rtde.Recipe] = {}
        self.claimed: set[str] = set()
        self.started = False
        self.closed = False

    def send(self, msg_type: int, payload: bytes = b"") -> None:
        with self.send_lock:
            self.conn.sendall(rtde.pack(msg_type, payload))

    def close(self) -> None:
        self.closed = True
        self.started = False
        try:
            self.conn.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.conn.close()

    def run(self) -> None:
        try:
            while not self.closed:
                msg_type, payload = rtde.recv_packet(self.conn)
                self._handle(msg_type, payload)
        except (ConnectionError, OSError, rtde.ProtocolError, struct.error):
            pass
        finally:
            self.server.drop(self)

    def _handle(self, msg_type: int, payload: bytes) -> None:
        srv = self.server
        if msg_type == rtde.MSG_PROTOCOL_VERSION:
            (version,) = struct.unpack(">H", payload[:2])
            self.send(rtde.MSG_PROTOCOL_VERSION, struct.pack(">B", 1 if version == 2 else 0))
        elif msg_type == rtde.MSG_CONTROLLER_VERSION:
            self.send(rtde.MSG_CONTROLLER_VERSION, struct.pack(">IIII", *srv.config.version))
        elif msg_type == rtde.MSG_SETUP_OUTPUTS:
            (hz,) = struct.unpack(">d", payload[:8])
            names = [n for n in payload[8:].decode().split(",") if n]  # ur_rtde ends with ","
            types = [rtde.OUTPUT_TYPES.get(n, "NOT_FOUND") for n in names]
            if "NOT_FOUND" in types:
                srv.log(
                    f"RTDE outputs: NOT_FOUND {[n for n in names if n not in rtde.OUTPUT_TYPES]}"
                )
                self.send(rtde.MSG_SETUP_OUTPUTS, b"\x00" + ",".join(types).encode())
                return
            self.output = rtde.Recipe.build(1, names, rtde.OUTPUT_TYPES)
            rate = min(hz, srv.config.rate_hz) if hz > 0 else srv.config.rate_hz
            self.output_period_s = 1.0 / rate
            srv.log(f"RTDE outputs: {len(names)} fields at {rate:g} Hz")
            self.send(rtde.MSG_SETUP_OUTPUTS, b"\x01" + ",".join(types).encode())
        elif msg_type == rtde.MSG_SETUP_INPUTS:
            names = [n for n in payload.decode().split(",") if n]
            types = []
            for n in names:
                if n not in rtde.INPUT_TYPES:
                    types.append("NOT_FOUND")
                elif srv.claimed_elsewhere(n, self):
                    types.append("IN_USE")
                else:
                    types.append(rtde.INPUT_TYPES[n])
            if "NOT_FOUND" in types or "IN_USE" in types:
                srv.log(f"RTDE inputs refused: {dict(zip(names, types, strict=True))}")
                self.send(rtde.MSG_SETUP_INPUTS, b"\x00" + ",".join(types).encode())
                return
            rid = len(self.inputs) + 1
            self.inputs[rid] = rtde.Recipe.build(rid, names, rtde.INPUT_TYPES)
            self.claimed.update(names)
            self.send(rtde.MSG_SETUP_INPUTS, struct.pack(">B", rid) + ",".join(types).encode())
        elif msg_type == rtde.MSG_START:
            ok = self.output is not None or bool(self.inputs)
            self.next_send_s = 0.0
            self.started = ok
            self.send(rtde.MSG_START, struct.pack(">B", 1 if ok else 0))
        elif msg_type == rtde.MSG_PAUSE:
            self.started = False
            self.send(rtde.MSG_PAUSE, struct.pack(">B", 1))
        elif msg_type == rtde.MSG_DATA:
            recipe = self.inputs.get(payload[0]) if payload else None
            if recipe is None or len(payload) != recipe.layout.size:
                srv.log(f"RTDE data package with unknown recipe {payload[:1]!r} ignored")
                return
            values = rtde.decode_values(recipe, rtde.INPUT_TYPES, payload)
            srv.regs.write_inputs(values)
            srv.arm.inputs_updated(recipe.names)
            srv.arm.write_digital_outputs(values)
        # Other types (text messages) are ignored.


class RtdeServer:
    """RTDE connections and their data flow."""

    def __init__(
        self, config: EmulatorConfig, arm: EmulatedArm, regs: script.Registers, log: Callable
    ) -> None:
        self.config = config
        self.arm = arm
        self.regs = regs
        self.log = log
        self.clients: list[_Client] = []
        self.lock = threading.Lock()

    def claimed_elsewhere(self, name: str, client: _Client) -> bool:
        with self.lock:
            return any(name in c.claimed for c in self.clients if c is not client)

    def add(self, conn: socket.socket) -> None:
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.settimeout(None)
        client = _Client(conn, self)
        with self.lock:
            self.clients.append(client)
        threading.Thread(target=client.run, daemon=True).start()

    def drop(self, client: _Client) -> None:
        with self.lock:
            if client in self.clients:
                self.clients.remove(client)
        client.closed = True
        try:
            client.conn.close()
        except OSError:
            pass

    def drop_all(self) -> None:
        with self.lock:
            clients = list(self.clients)
        for c in clients:
            c.close()

    def inputs_pending(self) -> bool:
        """Input bytes have arrived on some connection that the reader has not taken yet."""
        with self.lock:
            socks = [c.conn for c in self.clients if c.inputs and not c.closed]
        if not socks:
            return False
        try:
            readable, _, _ = select.select(socks, [], [], 0.0)
        except (OSError, ValueError):
            return False
        return bool(readable)

    def publish(self, now_s: float) -> None:
        with self.lock:
            due = [c for c in self.clients if c.started and c.output and now_s >= c.next_send_s]
        if not due:
            return
        values = self.arm.outputs()
        values.update(self.regs.snapshot_outputs())
        for c in due:
            recipe = c.output
            assert recipe is not None
            c.next_send_s = max(c.next_send_s + c.output_period_s, now_s - c.output_period_s)
            try:
                c.send(rtde.MSG_DATA, rtde.encode_values(recipe, values))
            except OSError:
                self.drop(c)


def _listen(host: str, port: int) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    sock.listen(8)
    sock.settimeout(0.2)
    return sock


class UrEmulator:
    """The whole emulator; :meth:`run` blocks until :meth:`shutdown`."""

    def __init__(self, config: EmulatorConfig, out: Callable[[str], None] | None = None) -> None:
        self.config = config
        self._out = out or (lambda line: (sys.stdout.write(line + "\n"), sys.stdout.flush()))
        self.arm = EmulatedArm(config, self.log)
        self.regs = script.Registers()
        self.control_script = script.ControlScript(self.arm, self.regs, self.log)
        self.arm.on_program_stop = self.control_script.stop
        self.rtde = RtdeServer(config, self.arm, self.regs, self.log)
        self._alive = True
        self._socks: list[socket.socket] = []

    def log(self, line: str) -> None:
        self._out(f"[emulator t={self.arm.t_s:8.3f}s] {line}")

    def _on_program(self, name: str, text: str) -> None:
        self.arm.stop_program(f"replaced by program {name!r}")
        self.regs.clear_outputs()
        if self.arm.start_program(name) and name == "rtde_control":
            self.control_script.start()

    def shutdown(self) -> None:
        self._alive = False

    def run(self) -> None:
        cfg = self.config
        alive = lambda: self._alive  # noqa: E731
        rtde_sock = _listen(cfg.host, rtde.PORT)
        dash_sock = _listen(cfg.host, dashboard.PORT)
        script_sock = _listen(cfg.host, script.PORT)
        self._socks = [rtde_sock, dash_sock, script_sock]
        v = cfg.version
        kind = "e-series, built-in FT sensor" if cfg.e_series else "CB3, no FT sensor"
        priority = _real_time()  # before any thread starts: they inherit it
        self._out(BANNER)
        self._out(
            f"model {cfg.model}, controller {v[0]}.{v[1]}.{v[2]} ({kind}), {cfg.rate_hz:g} Hz; "
            f"RTDE {cfg.host}:{rtde.PORT}, dashboard {cfg.host}:{dashboard.PORT}, "
            f"script {cfg.host}:{script.PORT}; {priority}"
        )
        threading.Thread(
            target=dashboard.serve_dashboard,
            args=(dash_sock, self.arm, self.log, alive),
            daemon=True,
        ).start()
        threading.Thread(
            target=script.serve_script_port,
            args=(script_sock, self._on_program, alive),
            daemon=True,
        ).start()
        threading.Thread(target=self._accept_rtde, args=(rtde_sock,), daemon=True).start()
        self._out("ready")
        try:
            self._clock()
        finally:
            self._alive = False
            self.rtde.drop_all()
            for s in self._socks:
                s.close()

    def _accept_rtde(self, sock: socket.socket) -> None:
        while self._alive:
            try:
                conn, _ = sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            if self.arm.dropped:
                conn.close()
                continue
            self.rtde.add(conn)

    def _clock(self) -> None:
        period = 1.0 / self.config.rate_hz
        t0 = time.monotonic()
        sim_t = 0.0
        dropped_done = False
        while self._alive:
            now = time.monotonic() - t0
            # Catch up after a late wake-up, but never more than 20 ms of motion in one step.
            dt = min(max(now - sim_t, period), 0.02)
            sim_t += dt
            self.arm.step(dt, self.rtde.inputs_pending)
            self.control_script.cycle()
            if self.arm.dropped and not dropped_done:
                self.log("connection drop: closing every connection, refusing new ones")
                self.rtde.drop_all()
                dropped_done = True
            self.rtde.publish(sim_t)
            sleep = sim_t + period - (time.monotonic() - t0)
            time.sleep(max(sleep, MIN_SLEEP_S))
