"""A UR e-series arm (and optionally a mobile base) as a :class:`RobotBackend`, over ur_rtde 1.6.5.

Usage::

    backend = URBackend(desc, URSetup(host="192.168.1.10"), base=None)   # fixed base
    backend.connect()          # dashboard, receive, control (uploads the script), watchdog, tare
    state = backend.read_state()
    backend.send_command(cmd)  # speedJ(q̇, a, period): feeds the RTDE watchdog every tick
    backend.disconnect()

One thread (the control thread) calls every method: ur_rtde's interfaces are not thread-safe.

At connect (refused with one line naming what failed): PolyScope ≥ 5 (a CB3 is refused), remote
control, robot mode RUNNING, no stop active, the robot's payload and TCP equal teachapp's model.
Then the control script is uploaded and the FT sensor tared at standstill; the RTDE watchdog
(:attr:`URSetup.watchdog_hz`) is armed by the first command, before the first ``speedJ``: from
then on a gap of more than 1/f between commands stops the script (reported as program stopped).

With an enabling input (:attr:`URSetup.enable_input`), a command moves the robot only while
that digital input reads held at the last :meth:`read_state`; otherwise zero joint speeds
(still feeding the watchdog) and a zero base twist are sent.

Every robot state that is not OK (:func:`teachapp.robot.ur.status.ur_status`: stops, fault,
reduced mode, program stopped / local mode / freedrive, speed slider; a lost connection; a base
not ready) is latched: ``protective_stop`` turns True with the reason, commands are zero, and
nothing resumes until :meth:`reset_protective_stop` (the operator's P): the dashboard unlock
(allowed by UR 5 s after the stop), the script uploaded again, the watchdog armed again (a
program stop removes it), a re-tare at standstill.

Digital outputs (:attr:`URSetup.digital_outputs`, ``teachapp run --robot ur``): ur_rtde's
``RTDEIOInterface`` is opened at connect, a connection of its own; :meth:`set_digital_output`
sends one RTDE input package (``tool_digital_output_mask`` / ``tool_digital_output`` or
``standard_digital_output_mask`` / ``standard_digital_output``: the mask selects the output)
and returns at once, without waiting (the watchdog must be fed meanwhile). Every later
:meth:`read_state` compares the robot's ``actual_digital_output_bits`` with what was set: an
output the robot does not report at its level within :data:`OUTPUT_CONFIRM_S` latches a fault.
:meth:`set_gripper` is the tool output :attr:`URSetup.gripper_tool_output`, and
``RobotState.gripper_closed`` is read from that output's reported level; with a part
(:attr:`URSetup.part_mass_kg`) the robot's payload is set with it on close and without it on
open (``setPayload``).
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from teachapp.errors import InvalidInputError, RobotError
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription, T_base_arm
from teachapp.robot.backend import (
    RobotBackend,
    RobotCommand,
    RobotCondition,
    RobotState,
    RobotStatus,
)
from teachapp.robot.base_drive import MobileBase
from teachapp.robot.ur.setup import (
    DIGITAL_OUTPUTS,
    E_SERIES_RATE_HZ,
    URSetup,
    check_payload,
    check_tcp,
    polyscope_major,
    refuse_cb3,
)
from teachapp.robot.ur.status import ur_status
from teachapp.robot.ur.wrench import wrench_sensor_from_tcp_force

Array = NDArray[np.float64]

RECEIVE_VARIABLES = [
    "timestamp",
    "actual_q",
    "actual_qd",
    "actual_TCP_pose",
    "actual_TCP_force",
    "robot_mode",
    "safety_mode",
    "safety_status_bits",
    "runtime_state",
    "speed_scaling",
    "payload",
    "payload_cog",
    "actual_digital_input_bits",
    "actual_digital_output_bits",
]
UNLOCK_WAIT_S = 5.0
"""UR unlocks a protective stop only this long after it [s]."""
SCRIPT_START_TIMEOUT_S = 3.0
OUTPUT_CONFIRM_S = 0.5
"""A digital output set must be reported at its level in ``actual_digital_output_bits`` within
this time [s], or the backend latches a fault."""


def open_dashboard(host: str) -> Any:
    """A connected ur_rtde DashboardClient; RobotError when it cannot connect."""
    import dashboard_client

    db = dashboard_client.DashboardClient(host)
    try:
        db.connect()
    except RuntimeError as exc:
        raise RobotError(f"UR dashboard at {host}:29999: {exc}") from None
    return db


def open_receive(host: str, rate_hz: float = E_SERIES_RATE_HZ) -> Any:
    """A ur_rtde RTDEReceiveInterface with :data:`RECEIVE_VARIABLES`."""
    import rtde_receive

    try:
        return rtde_receive.RTDEReceiveInterface(host, rate_hz, RECEIVE_VARIABLES)
    except RuntimeError as exc:
        raise RobotError(f"UR RTDE at {host}:30004: {exc}") from None


def open_io(host: str) -> Any:
    """A ur_rtde RTDEIOInterface (its own RTDE connection: 16 input recipes on
    ``input_int_register_18``–``23``, ``input_double_register_18``–``22`` and the output masks)."""
    import rtde_io

    try:
        return rtde_io.RTDEIOInterface(host)
    except RuntimeError as exc:
        raise RobotError(f"UR RTDE (IO interface) at {host}:30004: {exc}") from None


class URBackend(RobotBackend):
    """The UR arm (+ optional base) behind :class:`RobotBackend` (module docstring)."""

    def __init__(
        self,
        desc: RobotDescription,
        setup: URSetup,
        base: MobileBase | None = None,
        *,
        fixed_base_pose_world: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        """``fixed_base_pose_world``: without a base, where the arm's base stands in Σ_W
        (x [m], y [m], θ [rad]); ``read_state`` reports it as the base pose."""
        self.desc = desc
        self.setup = setup
        self.base = base
        self._kin = ArmKinematics(desc)
        self._R_base_arm = np.array(T_base_arm(desc.mount).rotation)
        self._db: Any = None
        self._rx: Any = None
        self._ctl: Any = None
        self._io: Any = None
        self._part_mass_kg = float(setup.part_mass_kg)
        """The part's mass [kg]: :attr:`URSetup.part_mass_kg`, or what :meth:`set_part_mass`
        declared since."""
        self._payload_part_kg = 0.0
        """The part mass the robot's payload setting includes now [kg] (set by teachapp)."""
        self._output_bits = 0
        """``actual_digital_output_bits`` at the last read_state."""
        self._expected_outputs: dict[int, tuple[bool, float, str]] = {}
        """Bit of ``actual_digital_output_bits`` → (level set, monotonic deadline [s], name) of
        every output set and not yet reported at its level."""
        self._watchdog_armed = False
        self._latched: RobotStatus | None = None
        self._lost: set[str] = set()
        """The links lost since connect ("arm", "base"): only a restart recovers them."""
        self._latched_at_s = 0.0
        self._speed_ref = 1.0
        self._last_ts = -1.0
        self._seq = 0
        self._base_pose0 = np.array(fixed_base_pose_world, dtype=float)
        self._enable_held = False
        """The enabling input was held at the last read_state (``setup.enable_input``)."""
        self.version = ""
        """PolyScope version of the connected robot ("5.15.0")."""

    # --- RobotBackend ---------------------------------------------------------------------------
    @property
    def period_s(self) -> float:
        return 1.0 / E_SERIES_RATE_HZ

    def connect(self) -> None:
        """Connect and check (module docstring); a no-op when connected."""
        if self._ctl is not None:
            return
        host, setup = self.setup.host, self.setup
        self._lost = set()
        try:
            self._db = open_dashboard(host)
            major, self.version = polyscope_major(self._db.polyscopeVersion())
            refuse_cb3(host, major, self.version)
            if not self._db.isInRemoteControl():
                raise RobotError(
                    f"the UR at {host} is in local control: switch it to remote control on the "
                    "pendant"
                )
            self._rx = open_receive(host)
            live = self._live_status(need_program=False)
            if not live.ok:
                raise RobotError(f"the UR at {host} is not ready: {live.text}")
            check_payload(setup, self._rx.getPayload(), self._rx.getPayloadCog())
            self._ctl = self._open_control()
            check_tcp(setup, list(self._ctl.getTCPOffset()), self.desc.mount.tcp_offset_flange_m)
            self._speed_ref = float(self._rx.getSpeedScaling())
            self._tare()
            self._watchdog_armed = False  # armed by the first command (see send_command)
            if setup.digital_outputs:
                self._io = open_io(host)
            if self.base is not None:
                self.base.connect()
        except RobotError:
            self.disconnect()
            raise
        except RuntimeError as exc:
            self.disconnect()
            raise RobotError(f"UR at {host}: {exc}") from None

    def read_state(self) -> RobotState:
        if self._rx is None:
            raise RobotError("the UR backend is not connected; call connect() first")
        rx = self._rx
        try:
            connected = bool(rx.isConnected())
            ts = float(rx.getTimestamp())
            q = np.array(rx.getActualQ(), dtype=float)
            qd = np.array(rx.getActualQd(), dtype=float)
            force_arm = np.array(rx.getActualTCPForce(), dtype=float)
            if self.setup.enable_input is not None:
                bits = int(rx.getActualDigitalInputBits())
                self._enable_held = bool((bits >> self.setup.enable_input) & 1)
            if self._io is not None:
                self._output_bits = int(rx.getActualDigitalOutputBits())
        except RuntimeError:
            self._enable_held = False
            connected, ts = False, self._last_ts
            q, qd, force_arm = np.zeros(6), np.zeros(6), np.zeros(6)
        if not connected:
            self._lose_arm()
        else:
            self._latch(self._live_status(need_program=True))
            self._check_outputs()
        if ts != self._last_ts:
            self._seq += 1
            self._last_ts = ts
        base_pose, base_twist = self._read_base()
        kin = self._kin.update(q)
        wrench = wrench_sensor_from_tcp_force(force_arm, kin, self._R_base_arm)
        status = self._latched or RobotStatus(speed_scaling=self._speed_ref)
        return RobotState(
            t_ns=round(ts * 1e9),
            q_rad=q,
            qd_rad_s=qd,
            base_pose_world=base_pose,
            base_twist_base=base_twist,
            wrench_sensor=wrench,
            wrench_seq=self._seq,
            protective_stop=self._latched is not None,
            stop_reason=self._latched.text if self._latched else "",
            enable_held=None if self.setup.enable_input is None else self._enable_held,
            status=status,
            gripper_closed=self._gripper_reads_closed(),
        )

    def send_command(self, command: RobotCommand) -> RobotCommand:
        if self._ctl is None:
            raise RobotError("the UR backend is not connected; call connect() first")
        qd = np.asarray(command.qd_rad_s, dtype=float).reshape(6)
        v, w = float(command.base_v_m_s), float(command.base_omega_rad_s)
        if self._latched is None and not math.isfinite(float(qd.sum()) + v + w):
            self._latch(RobotStatus(RobotCondition.FAULT, "non-finite velocity command"))
        if self._latched is None and not self._link_up():
            # Checked every tick: ur_rtde 1.6.5 can crash in speedJ while its receive thread
            # replaces a dropped connection.
            self._lose_arm()
        if self._latched is not None:
            return RobotCommand.zero()  # the watchdog is no longer fed: the script stops
        if self.setup.enable_input is not None and not self._enable_held:
            qd, v, w = np.zeros(6), 0.0, 0.0  # enabling input released: hold still (fed)
        try:
            if not self._watchdog_armed:
                # Armed with the first motion command, not at connect: from here on every tick
                # must feed it, and the loop's first ticks (warm-up) come after connect().
                self._arm_watchdog()
                self._watchdog_armed = True
            self._ctl.speedJ(qd.tolist(), self.setup.speedj_accel_rad_s2, self.period_s)
        except RuntimeError as exc:
            self._lose_arm(f" ({exc})")
            return RobotCommand.zero()
        if self.base is None:
            return RobotCommand(qd_rad_s=qd)
        self.base.send_twist(v, w)
        return RobotCommand(qd_rad_s=qd, base_v_m_s=v, base_omega_rad_s=w)

    def set_digital_output(self, target: str, index: int, value: bool) -> None:
        """Set tool output 0–1 or cabinet (standard) output 0–7 through ur_rtde's IO interface
        (module docstring); InvalidInputError for another target or index, RobotError when the
        IO interface is not open or refuses."""
        if target not in DIGITAL_OUTPUTS:
            raise InvalidInputError(
                f"digital output target {target!r}: one of {', '.join(DIGITAL_OUTPUTS)}"
            )
        first, count = DIGITAL_OUTPUTS[target]
        if not (isinstance(index, int) and 0 <= index < count):
            raise InvalidInputError(
                f"{target} digital output {index!r}: the UR's {target} outputs are 0..{count - 1}"
            )
        if self._io is None:
            raise RobotError(
                "the UR backend cannot set digital outputs: it was connected without its IO "
                "interface (URSetup.digital_outputs)"
            )
        try:
            ok = bool(
                self._io.setToolDigitalOut(index, bool(value))
                if target == "tool"
                else self._io.setStandardDigitalOut(index, bool(value))
            )
        except RuntimeError as exc:
            raise RobotError(f"the UR did not take {target} output {index}: {exc}") from None
        if not ok:
            raise RobotError(f"the UR's IO interface could not send {target} output {index}")
        name = f"{target} output {index} = {int(bool(value))}"
        self._expected_outputs[first + index] = (
            bool(value),
            time.monotonic() + OUTPUT_CONFIRM_S,
            name,
        )

    def set_gripper(self, closed: bool) -> None:
        """Close (True) or open the gripper: its tool output (:attr:`URSetup.gripper_tool_output`)
        at :attr:`URSetup.gripper_close_value` or the other level; with a part
        (:attr:`URSetup.part_mass_kg`, or :meth:`set_part_mass`) the robot's payload then
        includes it while closed."""
        setup = self.setup
        k = setup.gripper_tool_output
        if k is None:
            raise RobotError(
                "the UR backend has no gripper output (URSetup.gripper_tool_output; "
                "`serve --gripper-tool-output N`)"
            )
        level = setup.gripper_close_value if closed else not setup.gripper_close_value
        self.set_digital_output("tool", k, level)
        if self._part_mass_kg > 0.0 or self._payload_part_kg > 0.0:
            part = self._part_mass_kg if closed else 0.0
            self.set_payload(setup.payload_kg + part)
            self._payload_part_kg = part

    def set_part_mass(self, mass_kg: float) -> None:
        """Declare the part's mass [kg] (the page's *Part mass*): the robot's payload includes
        it from the next gripper close on, and at once while the gripper reads closed."""
        mass = float(mass_kg)
        if self._ctl is not None and self._gripper_reads_closed() and mass != self._payload_part_kg:
            self.set_payload(self.setup.payload_kg + mass)  # RobotError: nothing changed
            self._payload_part_kg = mass
        self._part_mass_kg = mass

    def set_payload(self, mass_kg: float) -> None:
        """The robot's payload setting: ``mass_kg`` [kg] at :attr:`URSetup.payload_cog_flange_m`
        (ur_rtde's ``setPayload``: the control script's ``set_payload``; waits for the script's
        answer, a few cycles)."""
        if self._ctl is None:
            raise RobotError("the UR backend is not connected; call connect() first")
        cog = list(self.setup.payload_cog_flange_m)
        try:
            ok = bool(self._ctl.setPayload(float(mass_kg), cog))
        except RuntimeError as exc:
            raise RobotError(f"the UR did not take the payload {mass_kg:g} kg: {exc}") from None
        if not ok:
            raise RobotError(f"the UR refused the payload {mass_kg:g} kg (setPayload)")

    @property
    def digital_output_bits(self) -> int:
        """The robot's ``actual_digital_output_bits`` at the last :meth:`read_state` (0 without
        the IO interface)."""
        return self._output_bits

    def stop(self) -> None:
        """Operator stop: speedStop and a zero base twist; later commands move again."""
        if self._link_up():
            try:
                if self._ctl.isProgramRunning():
                    self._ctl.speedStop(self.setup.speed_stop_decel_rad_s2)
            except RuntimeError:
                pass
        if self.base is not None:
            self.base.stop()

    def _link_up(self) -> bool:
        """The arm's RTDE links are up (ur_rtde's commands block on a dead link)."""
        try:
            return (
                "arm" not in self._lost
                and self._ctl is not None
                and self._rx is not None
                and bool(self._rx.isConnected())
                and bool(self._ctl.isConnected())
            )
        except RuntimeError:
            return False

    def reset_protective_stop(self) -> None:
        """Recover after the operator confirmed (P); raises RobotError saying what is missing."""
        if self._latched is None:
            return
        if self._lost or self._rx is None:
            raise RobotError(f"{self._latched.text}: restart teachapp")
        live = self._live_status(need_program=False)
        if live.condition is RobotCondition.PROTECTIVE_STOP:
            waited = time.monotonic() - self._latched_at_s
            if waited < UNLOCK_WAIT_S:
                raise RobotError(
                    f"protective stop: UR allows the unlock {UNLOCK_WAIT_S:.0f} s after the stop; "
                    f"press P again in {UNLOCK_WAIT_S - waited:.1f} s"
                )
            answer = self._db.unlockProtectiveStop()
            del answer
            live = self._wait_status(lambda s: s.condition is not RobotCondition.PROTECTIVE_STOP)
        if not live.ok:
            raise RobotError(f"cannot resume: {live.text}")
        self._check_base_resumable()
        if not self._db.isInRemoteControl():
            raise RobotError("cannot resume: the UR is in local control (switch to remote)")
        if not self._ctl.reuploadScript():
            raise RobotError("cannot resume: the control script was not accepted")
        self._wait_status(lambda s: s.ok, need_program=True, timeout_s=SCRIPT_START_TIMEOUT_S)
        self._tare()
        self._watchdog_armed = False  # a program stop removed it: the next command arms it
        self._speed_ref = float(self._rx.getSpeedScaling())
        self._latched = None

    def disconnect(self) -> None:
        if self.base is not None:
            try:
                self.base.disconnect()
            except RobotError:
                pass
        up = self._link_up()
        ctl, rx, db, io = self._ctl, self._rx, self._db, self._io
        self._ctl = self._rx = self._db = self._io = None
        self._expected_outputs = {}
        # ur_rtde 1.6.5 sleeps a fixed 0.5 s at the end of each interface's disconnect (with
        # the interpreter lock released): the receive interface is closed on a thread of its
        # own, beside the control interface, so that quitting waits 0.5 s, not 1 s.
        closing = [
            threading.Thread(target=_call_in_turn, args=(iface, ("disconnect",)))
            for iface in (rx, io)
        ]
        for thread in closing:
            thread.start()
        _call_in_turn(ctl, ("speedStop", "stopScript", "disconnect") if up else ("disconnect",))
        for thread in closing:
            thread.join()
        _call_in_turn(db, ("disconnect",))

    # --- internals ------------------------------------------------------------------------------
    def _open_control(self) -> Any:
        import rtde_control

        flags = rtde_control.RTDEControlInterface.FLAG_UPLOAD_SCRIPT
        return rtde_control.RTDEControlInterface(self.setup.host, E_SERIES_RATE_HZ, flags)

    def _arm_watchdog(self) -> None:
        if not self._ctl.setWatchdog(self.setup.watchdog_hz):
            raise RobotError("the UR refused the RTDE watchdog (setWatchdog returned False)")

    def _tare(self) -> None:
        """zeroFtSensor, only at standstill (hands off is the operator's part)."""
        deadline = time.monotonic() + 1.0
        while True:
            qd_max = float(np.abs(np.array(self._rx.getActualQd(), dtype=float)).max())
            if qd_max <= self.setup.standstill_rad_s:
                break
            if time.monotonic() > deadline:
                raise RobotError(
                    f"the arm is moving (|q̇| up to {qd_max:.3f} rad/s): the FT sensor is tared "
                    "only at standstill"
                )
            time.sleep(0.01)
        if not self._ctl.zeroFtSensor():
            raise RobotError("the UR refused zeroFtSensor")

    def _live_status(self, need_program: bool) -> RobotStatus:
        rx = self._rx
        return ur_status(
            int(rx.getSafetyStatusBits()),
            int(rx.getRobotMode()),
            int(rx.getRuntimeState()),
            float(rx.getSpeedScaling()),
            self._speed_ref,
            need_program=need_program,
        )

    def _wait_status(
        self, done: Any, need_program: bool = False, timeout_s: float = 1.0
    ) -> RobotStatus:
        deadline = time.monotonic() + timeout_s
        while True:
            status = self._live_status(need_program)
            if done(status) or time.monotonic() > deadline:
                return status
            time.sleep(0.01)

    def _latch(self, status: RobotStatus) -> None:
        if status.ok or self._latched is not None:
            return
        if status.condition is RobotCondition.PROGRAM_STOPPED and self._db is not None:
            try:  # name the pendant taking over when it did
                if not self._db.isInRemoteControl():
                    status = RobotStatus(
                        RobotCondition.LOCAL_MODE,
                        "the pendant took local control: switch back to remote control",
                        status.speed_scaling,
                    )
            except RuntimeError:
                pass
        self._latched = status
        self._latched_at_s = time.monotonic()
        self.stop()  # once: speedStop (if the script still runs) and a zero base twist

    def _check_outputs(self) -> None:
        """Latch a fault for an output set that the robot has not reported at its level in
        time (module docstring); forget those it reports."""
        now = time.monotonic()
        for bit, (level, deadline, name) in list(self._expected_outputs.items()):
            if bool((self._output_bits >> bit) & 1) == level:
                del self._expected_outputs[bit]
            elif now > deadline:
                del self._expected_outputs[bit]
                self._latch(
                    RobotStatus(
                        RobotCondition.FAULT,
                        f"the UR did not report {name} within {OUTPUT_CONFIRM_S:g} s "
                        f"(actual_digital_output_bits {self._output_bits:#x})",
                    )
                )

    def _gripper_reads_closed(self) -> bool:
        k = self.setup.gripper_tool_output
        if k is None or self._io is None:
            return False
        level = bool((self._output_bits >> (DIGITAL_OUTPUTS["tool"][0] + k)) & 1)
        return level == self.setup.gripper_close_value

    def _lose_arm(self, detail: str = "") -> None:
        self._lose(
            "arm",
            f"connection to the UR arm at {self.setup.host} lost{detail}; the base is stopped too",
        )

    def _lose(self, link: str, text: str) -> None:
        """A lost connection ("arm" or "base"): latched like any state, and named even when
        something else was latched first (a stalled process can make the other link look
        lost first: the text then names both)."""
        if link in self._lost:
            return
        self._lost.add(link)
        latched = self._latched
        if latched is None:
            self._latch(RobotStatus(RobotCondition.CONNECTION_LOST, text))
        else:
            self._latched = RobotStatus(
                latched.condition, f"{latched.text}; {text}", latched.speed_scaling
            )

    def _check_base_resumable(self) -> None:
        """Raise RobotError unless the base (if any) is connected and ready now."""
        if self.base is None:
            return
        reading = self.base.read()
        if not reading.connected:
            raise RobotError(f"cannot resume: the base is not connected ({reading.state_text})")
        if not reading.ready:
            raise RobotError(f"cannot resume: the base is not ready: {reading.state_text}")

    def _read_base(self) -> tuple[Array, Array]:
        if self.base is None:
            return self._base_pose0.copy(), np.zeros(2)
        reading = self.base.read()
        if not reading.connected:
            self._lose(
                "base",
                f"connection to the base lost ({reading.state_text}); the arm is stopped too",
            )
        elif not reading.ready:
            self._latch(
                RobotStatus(
                    RobotCondition.BASE_NOT_READY,
                    f"the base is not ready: {reading.state_text}; the arm is stopped too",
                )
            )
        return np.array(reading.pose_world, dtype=float), np.array(
            [reading.v_m_s, reading.omega_rad_s]
        )


def ur_backend(setup: URSetup, desc: RobotDescription) -> URBackend:
    """A fixed-base :class:`URBackend`: picklable as ``functools.partial(ur_backend, setup)``,
    the ``backend_factory`` the control process calls with the description."""
    return URBackend(desc, setup)


def ur_mir_backend(
    setup: URSetup, mir_host: str, mir_port: int, desc: RobotDescription
) -> URBackend:
    """A :class:`URBackend` with a MiR base over rosbridge at ``mir_host:mir_port``: picklable
    as ``functools.partial(ur_mir_backend, setup, mir_host, mir_port)``; the base is built in
    the control process (its threads and socket live there)."""
    from teachapp.robot.mir.base import MirBase

    return URBackend(desc, setup, base=MirBase(mir_host, mir_port))


def _call_in_turn(iface: Any, calls: tuple[str, ...]) -> None:
    """Call ``iface``'s methods ``calls`` in turn (nothing for None), stopping at the first one
    that raises: ur_rtde raises RuntimeError once its link is gone."""
    if iface is None:
        return
    for name in calls:
        try:
            getattr(iface, name)()
        except RuntimeError:
            return
