"""``robot-check`` for a UR: read everything, move nothing, disturb nothing.

Only the dashboard and the RTDE *receive* interface are used: creating ur_rtde's control
interface uploads its script and stops whatever program runs on the robot. So the TCP offset
(readable only through the control script) is not read here; ``serve`` checks it at connect.
"""

from __future__ import annotations

import time

from teachapp.errors import RobotError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.robot.ur.backend import open_dashboard, open_receive
from teachapp.robot.ur.setup import URSetup, check_payload, polyscope_major, refuse_cb3
from teachapp.robot.ur.status import ROBOT_MODE_NAMES, ur_status

RATE_SAMPLE_S = 0.5
"""How long the RTDE rate is measured [s]."""


def _f(values: list[float], digits: int = 3) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in values) + ")"


def check_ur(desc: RobotDescription, setup: URSetup) -> list[str]:
    """Lines to print; raises :class:`RobotError` (one line) naming what failed."""
    host = setup.host
    lines: list[str] = []
    db = open_dashboard(host)
    rx = None
    try:
        major, version = polyscope_major(db.polyscopeVersion())
        lines.append(f"controller: PolyScope {version} at {host}")
        refuse_cb3(host, major, version)
        remote = bool(db.isInRemoteControl())
        lines.append(f"control: {'remote' if remote else 'LOCAL'}")
        if not remote:
            raise RobotError(f"the UR at {host} is in local control: switch to remote control")
        lines.append(f"program: {db.programState().strip()}")
        rx = open_receive(host)
        t_start, ts0 = time.monotonic(), rx.getTimestamp()
        seen = {ts0}
        while time.monotonic() - t_start < RATE_SAMPLE_S:
            seen.add(rx.getTimestamp())
            time.sleep(0.0005)
        span = max(seen) - min(seen)
        rate = (len(seen) - 1) / span if span > 0 else 0.0
        lines.append(f"RTDE rate: {rate:.0f} Hz measured (e-series: 500 Hz)")
        mode = int(rx.getRobotMode())
        status = ur_status(
            int(rx.getSafetyStatusBits()),
            mode,
            int(rx.getRuntimeState()),
            float(rx.getSpeedScaling()),
            float(rx.getSpeedScaling()),
            need_program=False,
        )
        lines.append(
            f"robot mode: {ROBOT_MODE_NAMES.get(mode, str(mode))}, safety mode "
            f"{int(rx.getSafetyMode())}, speed scaling {float(rx.getSpeedScaling()):.2f}"
        )
        if not status.ok:
            raise RobotError(f"the UR at {host}: {status.text}")
        lines.append(f"joints q [rad]: {_f(list(rx.getActualQ()))}")
        payload, cog = float(rx.getPayload()), list(rx.getPayloadCog())
        lines.append(
            f"payload: robot {payload:.3f} kg at {_f(cog)} m; teachapp {setup.payload_kg:.3f} kg "
            f"at {_f(list(setup.payload_cog_flange_m))} m"
        )
        check_payload(setup, payload, cog)
        lines.append(
            f"TCP: teachapp {_f(list(desc.mount.tcp_offset_flange_m))} m; the robot's TCP is "
            "read by serve at connect (it needs the control script)"
        )
        lines.append(
            f"FT actual_TCP_force [N, N·m] (base frame): {_f(list(rx.getActualTCPForce()), 2)}"
        )
        lines.append(f"digital inputs: {int(rx.getActualDigitalInputBits()):#x}")
    finally:
        for iface in (rx, db):
            if iface is not None:
                try:
                    iface.disconnect()
                except RuntimeError:
                    pass
    return lines
