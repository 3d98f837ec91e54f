"""The script port (30003) and the register handshake of ur_rtde 1.6.5's control script.

A program sent to 30003 (plain URScript text, ``def name(): ... end``) starts running; a new
program replaces the running one. The emulator does not interpret URScript: when the program is
ur_rtde's ``rtde_control`` it emulates that script's main loop, one iteration per controller
cycle, on the RTDE registers::

    cmd = input_int_register_0
    real-time command (speedJ = 9, ...):  process it, output_int_register_0 = 1 (ready)
    cmd == 0:                              executing = False, output_int_register_0 = 1
    other, not executing:                  process it, output_int_register_0 = 2 (done);
                                           executing = True (255 ends the script)

Commands emulated (numbers from the pinned 1.6.5 script): 8 ``zero_ftsensor``, 9 ``speedJ``
(double registers 0–5 speeds [rad/s], 6 acceleration [rad/s²], 7 time [s]), 15 ``speed_stop``
(double register 0 deceleration), 17 ``set_payload`` (double registers 0 mass [kg], 1–3 centre
of gravity [m]), 35 ``set_watchdog`` (double register 0 minimum frequency
[Hz]; ``rtde_set_watchdog("input_int_register_0", f, "stop")``), 40 ``get_tcp_offset`` (double
output registers 0–5), 255 stop script. Any other command is answered "done" and printed as not
emulated. Any other program just "runs" until stopped.
"""

from __future__ import annotations

import re
import socket
import threading
from collections.abc import Callable

from teachapp.emulators.ur.arm import EmulatedArm

PORT = 30003

CMD_ZERO_FT = 8
CMD_SPEEDJ = 9
CMD_SPEED_STOP = 15
CMD_SET_PAYLOAD = 17
CMD_SET_WATCHDOG = 35
CMD_GET_TCP_OFFSET = 40
CMD_STOP_SCRIPT = 255
REALTIME_CMDS = frozenset({24, 11, 9, 10, 6, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71})
"""Commands the script processes every cycle and answers with "ready" (from the 1.6.5 script)."""

_DEF = re.compile(r"^\s*def\s+(\w+)\s*\(\s*\)\s*:", re.MULTILINE)


class Registers:
    """RTDE input registers as last written by a client, and the script's output registers."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.inputs: dict[str, object] = {}
        self.outputs: dict[str, object] = {}
        self.clear_outputs()

    def clear_outputs(self) -> None:
        with self.lock:
            self.outputs = {f"output_int_register_{i}": 0 for i in range(48)}
            self.outputs.update({f"output_double_register_{i}": 0.0 for i in range(48)})

    def write_inputs(self, values: dict[str, object]) -> None:
        with self.lock:
            self.inputs.update(values)

    def in_int(self, i: int) -> int:
        with self.lock:
            return int(self.inputs.get(f"input_int_register_{i}", 0))  # type: ignore[call-overload]

    def in_double(self, i: int) -> float:
        with self.lock:
            v = self.inputs.get(f"input_double_register_{i}", 0.0)
            return float(v)  # type: ignore[arg-type]

    def set_out(self, name: str, value: object) -> None:
        with self.lock:
            self.outputs[name] = value

    def snapshot_outputs(self) -> dict[str, object]:
        with self.lock:
            return dict(self.outputs)


class ControlScript:
    """ur_rtde's control script's main loop, emulated on the registers (module docstring)."""

    def __init__(self, arm: EmulatedArm, regs: Registers, log: Callable[[str], None]) -> None:
        self.arm = arm
        self.regs = regs
        self.log = log
        self.active = False
        self._executing = False

    def start(self) -> None:
        self.active = True
        self._executing = False
        self.regs.set_out("output_int_register_0", 1)  # signal_ready()

    def stop(self) -> None:
        self.active = False

    def cycle(self) -> None:
        """One iteration of the script's main loop (one controller cycle)."""
        if not self.active:
            return
        cmd = self.regs.in_int(0)
        if cmd in REALTIME_CMDS:
            self._process(cmd)
            self.regs.set_out("output_int_register_0", 1)
        elif cmd == 0:
            self._executing = False
            self.regs.set_out("output_int_register_0", 1)
        else:
            if not self._executing:
                keep_running = self._process(cmd)
                if not keep_running:
                    self.arm.stop_program("the control script received stop (255)")
                    return
                self.regs.set_out("output_int_register_0", 2)  # signal_done_with_cmd()
            self._executing = True

    def _process(self, cmd: int) -> bool:
        regs, arm = self.regs, self.arm
        if cmd == CMD_SPEEDJ:
            arm.speedj([regs.in_double(i) for i in range(6)], regs.in_double(6))
        elif cmd == CMD_SPEED_STOP:
            arm.speed_stop(regs.in_double(0))
        elif cmd == CMD_ZERO_FT:
            arm.zero_ft()
            self.log("zero_ftsensor()")
        elif cmd == CMD_SET_PAYLOAD:
            arm.set_payload(
                regs.in_double(0), (regs.in_double(1), regs.in_double(2), regs.in_double(3))
            )
        elif cmd == CMD_SET_WATCHDOG:
            arm.set_watchdog("input_int_register_0", regs.in_double(0))
        elif cmd == CMD_GET_TCP_OFFSET:
            for i, v in enumerate(arm.config.tcp_offset):
                regs.set_out(f"output_double_register_{i}", float(v))
        elif cmd == CMD_STOP_SCRIPT:
            return False
        else:
            self.log(f"control script command {cmd} is not emulated (answered done)")
        return True


def program_name(text: str) -> str | None:
    """The name of the first ``def name():`` of a URScript program, or None."""
    m = _DEF.search(text)
    return m.group(1) if m else None


def serve_script_port(
    sock: socket.socket,
    on_program: Callable[[str, str], None],
    alive: Callable[[], bool],
) -> None:
    """Accept connections on 30003; a program is the text received until the sender pauses."""

    def handle(conn: socket.socket) -> None:
        conn.settimeout(0.05)
        buf = ""
        with conn:
            while alive():
                try:
                    data = conn.recv(65536)
                    if not data:
                        break
                    buf += data.decode("utf-8", "replace")
                    continue
                except TimeoutError:
                    pass
                except OSError:
                    break
                if buf and program_name(buf) is not None and buf.rstrip().endswith("end"):
                    on_program(program_name(buf) or "", buf)
                    buf = ""
            if buf and program_name(buf) is not None:
                on_program(program_name(buf) or "", buf)

    while alive():
        try:
            conn, _ = sock.accept()
        except TimeoutError:
            continue
        except OSError:
            return
        threading.Thread(target=handle, args=(conn,), daemon=True).start()
