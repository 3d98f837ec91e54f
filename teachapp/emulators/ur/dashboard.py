"""The dashboard server (29999): one text line per request, one text line per answer.

The answers are the dashboard server's published ones for the requests ur_rtde 1.6.5 and
teachapp send. Every request is printed, so a test can see what a client sent (teachapp never
sends ``power on`` or ``brake release``). An unknown request gets ``could not understand``.
"""

from __future__ import annotations

import socket
import threading
from collections.abc import Callable

from teachapp.emulators.ur import arm as arm_mod
from teachapp.emulators.ur.arm import EmulatedArm

PORT = 29999

_ROBOT_MODES = {
    -1: "NO_CONTROLLER",
    0: "DISCONNECTED",
    1: "CONFIRM_SAFETY",
    2: "BOOTING",
    3: "POWER_OFF",
    4: "POWER_ON",
    5: "IDLE",
    6: "BACKDRIVE",
    7: "RUNNING",
}
_SAFETY_MODES = {
    1: "NORMAL",
    2: "REDUCED",
    3: "PROTECTIVE_STOP",
    4: "RECOVERY",
    5: "SAFEGUARD_STOP",
    6: "SYSTEM_EMERGENCY_STOP",
    7: "ROBOT_EMERGENCY_STOP",
    8: "VIOLATION",
    9: "FAULT",
}


def answer(arm: EmulatedArm, request: str) -> str:
    """The dashboard's answer to one request line."""
    req = request.strip()
    v = arm.config.version
    with arm.lock:
        if req == "PolyscopeVersion":
            return f"URSoftware {v[0]}.{v[1]}.{v[2]}.{v[3]} (Dec 01 2023)"
        if req == "is in remote control":
            return "true" if arm.remote_control else "false"
        if req == "get serial number":
            return "20235500001"
        if req == "get robot model":
            return arm.config.model.rstrip("e").upper()
        if req == "robotmode":
            return f"Robotmode: {_ROBOT_MODES.get(arm.robot_mode, 'RUNNING')}"
        if req in ("safetystatus", "safetymode"):
            name = _SAFETY_MODES.get(arm.safety_mode, "NORMAL")
            return f"{'Safetystatus' if req == 'safetystatus' else 'Safetymode'}: {name}"
        if req == "programState":
            state = "PLAYING" if arm.program_running else "STOPPED"
            return f"{state} {arm.program_name or '<unnamed>'}"
        if req == "running":
            return f"Program running: {'true' if arm.program_running else 'false'}"
        if req == "get loaded program":
            return "No program loaded"
        if req == "stop":
            if not arm.program_running:
                return "Failed to execute: stop"
            arm.stop_program("dashboard stop")
            return "Stopped"
        if req == "pause":
            return "Failed to execute: pause"
        if req == "play":
            return "Failed to execute: play"
        if req == "unlock protective stop":
            return arm.unlock_protective_stop()[1]
        if req == "close safety popup":
            return "closing safety popup"
        if req == "close popup":
            return "closing popup"
        if req == "power on":
            return "Powering on"
        if req == "brake release":
            return "Brake releasing"
        if req == "power off":
            arm.robot_mode = arm_mod.ROBOT_MODE_POWER_OFF
            arm.stop_program("power off")
            return "Powering off"
        if req.startswith("addToLog"):
            return "Added log message"
        if req.startswith("popup"):
            return "showing popup"
        if req == "isProgramSaved":
            return "true <unnamed>"
        return f"could not understand: '{req}'"


def serve_dashboard(
    sock: socket.socket, arm: EmulatedArm, log: Callable[[str], None], alive: Callable[[], bool]
) -> None:
    """Accept dashboard connections until ``alive()`` turns False."""

    def handle(conn: socket.socket) -> None:
        conn.settimeout(0.2)
        buf = b""
        with conn:
            try:
                conn.sendall(b"Connected: Universal Robots Dashboard Server\n")
                while alive() and not arm.dropped:
                    try:
                        data = conn.recv(4096)
                    except TimeoutError:
                        continue
                    if not data:
                        return
                    buf += data
                    while b"\n" in buf:
                        line, buf = buf.split(b"\n", 1)
                        req = line.decode("utf-8", "replace").strip()
                        if not req:
                            continue
                        log(f"dashboard: {req!r}")
                        if req == "quit":
                            conn.sendall(b"Disconnected\n")
                            return
                        conn.sendall((answer(arm, req) + "\n").encode())
            except OSError:
                return

    while alive():
        try:
            conn, _ = sock.accept()
        except TimeoutError:
            continue
        except OSError:
            return
        if arm.dropped:
            conn.close()
            continue
        threading.Thread(target=handle, args=(conn,), daemon=True).start()
