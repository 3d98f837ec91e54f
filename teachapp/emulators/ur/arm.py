"""The emulated arm: joint integration, the emulator's stop rules, the FT reading, injected events.

The emulator's own rules (not claims about a real controller), documented in ``docs/hardware.md``:

- ``speedj(qd, a)``: each joint's speed ramps towards ``qd`` so that the leading joint
  accelerates at ``a`` [rad/s²] and all arrive together; q ← q + q̇ dt.
- Protective stop (safety mode 3, safety status bit 2) when a commanded joint speed is over the
  model's joint speed limit (UR's published maximum joint speeds), when the acceleration is over
  :data:`ACCEL_MAX_RAD_S2`, when a command is not finite, or when a joint would pass ±2π (UR's
  ±360° joint range). A stop halts the arm at once and stops the running program; it is never
  cleared by itself: ``unlock protective stop`` clears it, not before :data:`UNLOCK_WAIT_S`.
- The RTDE watchdog (``rtde_set_watchdog(..., "stop")``): when the watched input register is not
  updated for longer than 1/f, the program stops and the arm decelerates at
  :data:`PROGRAM_STOP_DECEL_RAD_S2`. A program stop removes the watchdog.
- ``actual_TCP_force``: the sum of the active ``--hand-wrench`` wrenches (Σ_M, at the TCP) minus
  the reading at the last ``zero_ftsensor()``. CB3: zero (it has no FT sensor).
- ``outputs-frozen``: from then on output packages are ignored (the outputs keep their levels).
- Injected events latch until the emulator restarts, except the protective stop (unlockable),
  the speed slider and the digital inputs (``inputN=on|off``, in ``actual_digital_input_bits``).
- ``--clock program``: hand-wrench and injection times count from the first program start
  (a client connected and its control script runs), not from the emulator's start.
- Digital outputs: an RTDE input package carrying ``standard_digital_output_mask`` /
  ``standard_digital_output`` (likewise ``configurable_…``, ``tool_…``) switches the outputs
  the mask selects to the given levels at once, whether or not that connection sent ``S``
  (ur_rtde 1.6.5's IO interface never does), with or without a running program or a stop;
  ``actual_digital_output_bits`` reports them (bits 0–7 standard, 8–15 configurable, 16–17
  tool, as UR's RTDE guide numbers them). They keep their levels until changed (no reset at a
  program stop) and the emulator prints every change (``digital output tool 0 = 1``).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from teachapp.emulators.ur.config import EmulatorConfig, Event, Injection
from teachapp.kinematics.arm_models import ARM_MODELS
from teachapp.kinematics.dh import dh_frames

ACCEL_MAX_RAD_S2 = 40.0
"""Largest ``speedj`` acceleration the emulator accepts [rad/s²] (its own rule)."""
UNLOCK_WAIT_S = 5.0
"""UR's wait between a protective stop and its unlock [s]."""
PROGRAM_STOP_DECEL_RAD_S2 = 10.0
"""Deceleration after a program stop or ``speed_stop`` without its own [rad/s²]."""
Q_LIMIT_RAD = 2.0 * math.pi
"""UR's joint range ±360° [rad]."""

# Enumerations of UR's RTDE guide.
ROBOT_MODE_POWER_OFF = 3
ROBOT_MODE_RUNNING = 7
SAFETY_NORMAL = 1
SAFETY_REDUCED = 2
SAFETY_PROTECTIVE_STOP = 3
SAFETY_SAFEGUARD_STOP = 5
SAFETY_ROBOT_EMERGENCY_STOP = 7
SAFETY_FAULT = 9
RUNTIME_STOPPED = 1
RUNTIME_PLAYING = 2
BIT_NORMAL, BIT_REDUCED, BIT_PROTECTIVE, BIT_SAFEGUARD = 0, 1, 2, 4
BIT_ROBOT_ESTOP, BIT_ESTOP, BIT_FAULT = 6, 7, 9
DIGITAL_OUTPUT_FIELDS = (
    # (mask field, value field, name, first bit of actual_digital_output_bits, outputs)
    ("standard_digital_output_mask", "standard_digital_output", "standard", 0, 8),
    ("configurable_digital_output_mask", "configurable_digital_output", "configurable", 8, 8),
    ("tool_digital_output_mask", "tool_digital_output", "tool", 16, 2),
)
"""The RTDE input fields that set digital outputs, and where ``actual_digital_output_bits``
reports them (UR's RTDE guide)."""


class EmulatedArm:
    """State of the emulated controller; every public method takes the one lock."""

    def __init__(self, config: EmulatorConfig, log: Callable[[str], None]) -> None:
        self.config = config
        self.log = log
        self.lock = threading.RLock()
        self.arm_model = ARM_MODELS[config.model]
        self.qd_max = [float(v) for v in self.arm_model.qd_max_rad_s]
        self.t_s = 0.0
        self.q = [float(v) for v in config.q0_rad]
        self.qd = [0.0] * 6
        self.qd_target = [0.0] * 6
        self.accel = PROGRAM_STOP_DECEL_RAD_S2
        self.safety_mode = SAFETY_NORMAL
        self.safety_bits = 1 << BIT_NORMAL
        self.robot_mode = ROBOT_MODE_RUNNING
        self.program_running = False
        self.program_name = ""
        self.remote_control = config.remote_control
        self.speed_scaling = 1.0
        self.freedrive = False
        self.protective_stop_t_s: float | None = None
        self.stop_reason = ""
        self.ft_zero = [0.0] * 6
        self.watchdog_hz: float | None = None
        self.watchdog_field = ""
        self.input_updated_wall_s: dict[str, float] = {}
        """Local monotonic time each input register was last written by a client [s]."""
        self.digital_inputs = 0
        self.digital_outputs = 0
        """``actual_digital_output_bits``: 0–7 standard, 8–15 configurable, 16–17 tool."""
        self.payload_kg = float(config.payload_kg)
        """The payload setting [kg] (``set_payload`` changes it)."""
        self.payload_cog_m = tuple(float(v) for v in config.payload_cog_m)
        """Its centre of gravity in the flange frame [m]."""
        self.outputs_frozen = False
        """``outputs-frozen`` was injected: output packages are ignored."""
        self.dropped = False
        """A ``connection-drop`` happened: the servers close every connection and refuse more."""
        self._pending = sorted(config.injections, key=lambda i: i.t_s)
        self.clock_origin_s: float | None = 0.0 if config.clock == "start" else None
        """Emulator time [s] the ``--hand-wrench`` and ``--inject`` times count from (None:
        ``--clock program`` before the first program started)."""
        self.on_program_stop: Callable[[], None] = lambda: None

    # --- commands (from the control script and the dashboard) ----------------------------------
    def speedj(self, qd: list[float], accel: float) -> None:
        with self.lock:
            if not self.program_running or self.stopped_by_safety:
                return
            if not all(math.isfinite(v) for v in (*qd, accel)):
                self.protective_stop("non-finite speedj command")
                return
            for i, (v, m) in enumerate(zip(qd, self.qd_max, strict=True)):
                if abs(v) > m:
                    self.protective_stop(
                        f"joint {i + 1} speed {abs(v):.3f} rad/s over its limit {m:.3f} rad/s"
                    )
                    return
            if accel > ACCEL_MAX_RAD_S2:
                self.protective_stop(
                    f"speedj acceleration {accel:.1f} rad/s² over {ACCEL_MAX_RAD_S2} rad/s²"
                )
                return
            self.qd_target = list(qd)
            self.accel = max(accel, 1e-6)

    def speed_stop(self, decel: float) -> None:
        with self.lock:
            self.qd_target = [0.0] * 6
            ok = math.isfinite(decel) and decel > 0
            self.accel = decel if ok else PROGRAM_STOP_DECEL_RAD_S2

    def zero_ft(self) -> None:
        with self.lock:
            self.ft_zero = self._hand_wrench()

    def set_watchdog(self, field: str, min_hz: float) -> None:
        with self.lock:
            self.watchdog_field = field
            self.watchdog_hz = min_hz if min_hz > 0 else None
            self.input_updated_wall_s[field] = time.monotonic()
            tolerance = self.config.watchdog_tolerance_s
            extra = f"; {tolerance:g} s tolerance, not UR's rule" if tolerance > 0.0 else ""
            self.log(f"watchdog on {field} at {min_hz:g} Hz (action: stop){extra}")

    def inputs_updated(self, names: tuple[str, ...]) -> None:
        with self.lock:
            now = time.monotonic()
            for n in names:
                self.input_updated_wall_s[n] = now

    def set_payload(self, mass_kg: float, cog_m: tuple[float, float, float]) -> None:
        """``set_payload(m, cog)``: reported as ``payload`` / ``payload_cog`` from now on."""
        with self.lock:
            self.payload_kg = float(mass_kg)
            self.payload_cog_m = tuple(float(v) for v in cog_m)
            cog = ", ".join(f"{v:g}" for v in self.payload_cog_m)
            self.log(f"set_payload({self.payload_kg:g}, [{cog}])")

    def write_digital_outputs(self, values: dict[str, object]) -> None:
        """An RTDE input package arrived: switch the outputs its masks select (module doc)."""
        with self.lock:
            for mask_field, value_field, name, first, count in DIGITAL_OUTPUT_FIELDS:
                if mask_field not in values or value_field not in values:
                    continue
                if self.outputs_frozen:
                    self.log(f"digital outputs frozen: {name} output package ignored")
                    continue
                mask = int(values[mask_field]) & ((1 << count) - 1)  # type: ignore[call-overload]
                level = int(values[value_field]) & mask  # type: ignore[call-overload]
                before = self.digital_outputs
                self.digital_outputs = (before & ~(mask << first)) | (level << first)
                for i in range(count):
                    bit = 1 << (first + i)
                    if (before ^ self.digital_outputs) & bit:
                        on = int(bool(self.digital_outputs & bit))
                        self.log(f"digital output {name} {i} = {on}")

    def start_program(self, name: str) -> bool:
        """A program arrived on the script port; False when the robot cannot run it."""
        with self.lock:
            if self.stopped_by_safety or not self.remote_control or self.freedrive:
                self.log(f"program {name!r} refused: {self.why_not_running()}")
                return False
            self.program_running = True
            self.program_name = name
            if self.clock_origin_s is None:
                self.clock_origin_s = self.t_s
            self.log(f"program {name!r} running")
            return True

    def stop_program(self, why: str) -> None:
        with self.lock:
            if self.program_running:
                self.log(f"program {self.program_name!r} stopped: {why}")
            self.program_running = False
            self.watchdog_hz = None  # a program stop removes all watchdogs
            self.qd_target = [0.0] * 6
            self.accel = PROGRAM_STOP_DECEL_RAD_S2
            self.on_program_stop()

    def protective_stop(self, reason: str) -> None:
        with self.lock:
            self.log(f"PROTECTIVE STOP: {reason}")
            self.safety_mode = SAFETY_PROTECTIVE_STOP
            self.safety_bits = 1 << BIT_PROTECTIVE
            self.protective_stop_t_s = self.t_s
            self.stop_reason = reason
            self._halt_now()
            self.stop_program("protective stop")

    def unlock_protective_stop(self) -> tuple[bool, str]:
        """(done, the dashboard's answer)."""
        with self.lock:
            if self.safety_mode != SAFETY_PROTECTIVE_STOP or self.protective_stop_t_s is None:
                return False, "Cannot unlock protective stop, robot is not in protective stop"
            if self.t_s - self.protective_stop_t_s < UNLOCK_WAIT_S:
                return False, (
                    "Cannot unlock protective stop until 5s after occurrence. "
                    "Always inspect cause of protective stop before unlocking"
                )
            self.safety_mode = SAFETY_NORMAL
            self.safety_bits = 1 << BIT_NORMAL
            self.protective_stop_t_s = None
            self.stop_reason = ""
            self.log("protective stop unlocked")
            return True, "Protective stop releasing"

    # --- state ---------------------------------------------------------------------------------
    @property
    def stopped_by_safety(self) -> bool:
        return self.safety_mode not in (SAFETY_NORMAL, SAFETY_REDUCED)

    def why_not_running(self) -> str:
        if self.stopped_by_safety:
            return f"safety mode {self.safety_mode}"
        if not self.remote_control:
            return "the robot is in local control"
        if self.freedrive:
            return "freedrive"
        return "ready"

    def step(self, dt_s: float, inputs_pending: Callable[[], bool] = lambda: False) -> None:
        """Advance by ``dt_s`` [s]: injected events, watchdog, integration, joint range.

        The watchdog is measured in local time from the arrival of each input package, so the
        emulator's own lateness is never the client's: ``inputs_pending()`` says that input
        bytes are waiting to be read (they arrived; the emulator has not parsed them yet).
        """
        with self.lock:
            self.t_s += dt_s
            while self._pending and self._pending[0].t_s <= self.event_time_s:
                self._inject(self._pending.pop(0))
            if self.watchdog_hz is not None and self.program_running:
                now = time.monotonic()
                age_s = now - self.input_updated_wall_s.get(self.watchdog_field, now)
                allowed_s = 1.0 / self.watchdog_hz + self.config.watchdog_tolerance_s
                if age_s > allowed_s and not inputs_pending():
                    self.log(
                        f"watchdog: {self.watchdog_field} not updated for {age_s:.3f} s "
                        f"(minimum {self.watchdog_hz:g} Hz)"
                    )
                    self.stop_program("RTDE watchdog")
            self._integrate(dt_s)

    def _integrate(self, dt_s: float) -> None:
        # Leading-axis ramp: every joint's speed error shrinks in the same proportion.
        err = [t - v for t, v in zip(self.qd_target, self.qd, strict=True)]
        lead = max(abs(e) for e in err)
        if lead > 0.0:
            frac = min(1.0, self.accel * dt_s / lead)
            self.qd = [v + frac * e for v, e in zip(self.qd, err, strict=True)]
        q_next = [q + v * dt_s for q, v in zip(self.q, self.qd, strict=True)]
        for i, qn in enumerate(q_next):
            if abs(qn) > Q_LIMIT_RAD:
                self.protective_stop(f"joint {i + 1} at its position limit {qn:.3f} rad")
                return
        self.q = q_next

    def _halt_now(self) -> None:
        self.qd = [0.0] * 6
        self.qd_target = [0.0] * 6

    @property
    def event_time_s(self) -> float:
        """The time ``--hand-wrench`` and ``--inject`` count [s] (−∞ before the clock runs)."""
        if self.clock_origin_s is None:
            return -math.inf
        return self.t_s - self.clock_origin_s

    def _inject(self, injection: Injection) -> None:
        event = injection.event
        if event is Event.INPUT:
            bit = 1 << injection.input_index
            held = "on" if injection.input_on else "off"
            self.log(f"injected: input{injection.input_index}={held}")
            if injection.input_on:
                self.digital_inputs |= bit
            else:
                self.digital_inputs &= ~bit
            return
        self.log(f"injected: {event.value}")
        if event is Event.PROTECTIVE_STOP:
            self.protective_stop("injected")
        elif event is Event.SAFEGUARD_STOP:
            self.safety_mode = SAFETY_SAFEGUARD_STOP
            self.safety_bits = 1 << BIT_SAFEGUARD
            self._halt_now()
            self.stop_program("safeguard stop")
        elif event is Event.EMERGENCY_STOP:
            self.safety_mode = SAFETY_ROBOT_EMERGENCY_STOP
            self.safety_bits = (1 << BIT_ROBOT_ESTOP) | (1 << BIT_ESTOP)
            self.robot_mode = ROBOT_MODE_POWER_OFF
            self._halt_now()
            self.stop_program("emergency stop")
        elif event is Event.FAULT:
            self.safety_mode = SAFETY_FAULT
            self.safety_bits = 1 << BIT_FAULT
            self._halt_now()
            self.stop_program("fault")
        elif event is Event.REDUCED_MODE:
            self.safety_mode = SAFETY_REDUCED
            self.safety_bits = (1 << BIT_NORMAL) | (1 << BIT_REDUCED)
        elif event is Event.LOCAL_MODE:
            self.remote_control = False
            self.stop_program("the pendant took local control")
        elif event is Event.PROGRAM_STOP:
            self.stop_program("stopped on the pendant")
        elif event is Event.FREEDRIVE:
            self.freedrive = True
            self.stop_program("freedrive on the pendant")
        elif event is Event.SPEED_SLIDER:
            self.speed_scaling = self.config.speed_slider_after
        elif event is Event.CONNECTION_DROP:
            self.dropped = True
        elif event is Event.OUTPUTS_FROZEN:
            self.outputs_frozen = True

    def _hand_wrench(self) -> list[float]:
        w = [0.0] * 6
        if not self.config.e_series:
            return w
        for hand in self.config.hand_wrenches:
            if hand.t0_s <= self.event_time_s <= hand.t1_s:
                w = [a + b for a, b in zip(w, hand.wrench_base, strict=True)]
        return w

    def tcp_pose(self) -> tuple[float, ...]:
        """actual_TCP_pose: TCP position [m] and rotation vector [rad] in Σ_M."""
        T_M_F = dh_frames(self.arm_model, np.array(self.q))[6]
        off = self.config.tcp_offset
        T_F_E = np.eye(4)
        T_F_E[:3, :3] = pin.exp3(np.array(off[3:6]))
        T_F_E[:3, 3] = off[0:3]
        T_M_E = T_M_F @ T_F_E
        rv = pin.log3(T_M_E[:3, :3])
        return (*T_M_E[:3, 3].tolist(), *rv.tolist())

    def outputs(self) -> dict[str, object]:
        """Every RTDE output field the emulator reports (registers come from the script)."""
        with self.lock:
            hand = self._hand_wrench()
            force = [h - z for h, z in zip(hand, self.ft_zero, strict=True)]
            status = (1 << 0) | ((1 << 1) if self.program_running else 0)
            if self.robot_mode == ROBOT_MODE_POWER_OFF:
                status = 0
            pose = self.tcp_pose()
            q, qd = tuple(self.q), tuple(self.qd)
            zeros = (0.0,) * 6
            return {
                "timestamp": self.t_s,
                "target_q": q,
                "target_qd": tuple(self.qd_target),
                "target_qdd": zeros,
                "target_current": zeros,
                "target_moment": zeros,
                "actual_q": q,
                "actual_qd": qd,
                "actual_qdd": zeros,
                "actual_current": zeros,
                "actual_current_as_torque": zeros,
                "actual_moment": zeros,
                "joint_control_output": zeros,
                "actual_TCP_pose": pose,
                "actual_TCP_speed": zeros,
                "actual_TCP_force": tuple(force),
                "target_TCP_pose": pose,
                "target_TCP_speed": zeros,
                "actual_digital_input_bits": self.digital_inputs,
                "joint_temperatures": (30.0,) * 6,
                "actual_execution_time": 0.1,
                "robot_mode": self.robot_mode,
                "joint_mode": (253,) * 6,
                "safety_mode": self.safety_mode,
                "safety_status": self.safety_mode,
                "actual_tool_accelerometer": (0.0, 0.0, 9.81),
                "speed_scaling": self.speed_scaling,
                "target_speed_fraction": self.speed_scaling,
                "actual_momentum": 0.0,
                "actual_main_voltage": 48.0,
                "actual_robot_voltage": 48.0,
                "actual_robot_current": 1.0,
                "actual_joint_voltage": (48.0,) * 6,
                "actual_digital_output_bits": self.digital_outputs,
                "runtime_state": RUNTIME_PLAYING if self.program_running else RUNTIME_STOPPED,
                "robot_status_bits": status,
                "safety_status_bits": self.safety_bits,
                "standard_analog_input0": 0.0,
                "standard_analog_input1": 0.0,
                "standard_analog_output0": 0.0,
                "standard_analog_output1": 0.0,
                "ft_raw_wrench": tuple(hand),
                "payload": self.payload_kg,
                "payload_cog": tuple(self.payload_cog_m),
                "payload_inertia": zeros,
                "tcp_offset": tuple(self.config.tcp_offset),
                "output_bit_registers0_to_31": 0,
                "output_bit_registers32_to_63": 0,
            }
