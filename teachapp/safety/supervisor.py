"""The safety supervisor: validates every measurement and limits every command of the loop.

Where it sits in one control tick (``teachapp.runtime.loop.ControlLoop``)::

    state   = backend.read_state()
    verdict = supervisor.check_input(state, t_ns)        # NaN / range / stale / frozen clock
    command = controller_step(..., verdict.wrench_sensor) if verdict.ok else RobotCommand.zero()
    command = supervisor.limit_command(command, state)   # never NaN; speed, accel, position, base
    backend.send_command(command)
    sinks  <- verdict.events                             # fault started / cleared, bias, ...

Behaviour, with the defaults of :class:`~teachapp.safety.config.SafetyConfig`:

- **Bad input** (fault kinds in :mod:`teachapp.safety.sensor`): ``check_input`` returns
  ``ok=False`` in the very tick the bad sample arrives, and ``limit_command`` returns an exact zero
  (arm and base) in that tick, whatever command it is given: the fault stops at once, it does
  not ramp down. An ERROR event ``fault`` is raised once when the fault starts; while it lasts the
  verdict's ``fault`` names the latest bad kind. Control resumes only after ``settle_s`` of
  consecutive valid samples (⌈settle_s / period_s⌉ ticks, counted in ticks so a frozen clock cannot
  shorten it); then one INFO event ``fault_cleared`` is raised and the command ramps up from rest
  at the acceleration limits.
- **Command**: a command with a NaN or ±inf, or of the wrong shape, becomes zero (and an ERROR
  event ``fault`` / kind ``nonfinite_command``, emitted with the next verdict); otherwise
  :class:`~teachapp.safety.limits.CommandLimiter` scales it (direction kept) to the joint speed,
  joint position, base speed and acceleration limits. While the robot is in a protective stop the
  command is zero and the limiter forgets its last command (a restart ramps up from rest); the
  same when the robot reports (almost) no motion although the last command asked for some
  (someone stopped it, e.g. ``backend.stop()``): ramping down from the old command would set it
  moving again. :meth:`stop_now` does that explicitly.
- **Bias**: ``zero_bias(reading)`` stores the reading as the sensor's bias (nobody touching the
  tool) and returns an INFO event ``bias`` with the values removed; ``reset()`` keeps the bias.

The supervisor is pure apart from these few numbers of state, does no I/O and reads no clock;
one ``check_input`` + ``limit_command`` pair costs about 20 µs (``teachapp bench safety``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from teachapp.errors import InvalidInputError, SafetyFault
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription
from teachapp.recording.records import EventLevel, EventRecord
from teachapp.robot.backend import RobotCommand, RobotState
from teachapp.safety.config import SafetyConfig
from teachapp.safety.limits import CommandLimiter
from teachapp.safety.sensor import (
    FAULT_BAD_STATE,
    FAULT_FROZEN_CLOCK,
    FAULT_STALE_SENSOR,
    BiasCompensator,
    ChangeWatch,
    state_fault,
    wrench_fault,
)

Array = NDArray[np.float64]

FAULT_NONFINITE_COMMAND = "nonfinite_command"
EVENT_FAULT = "fault"
EVENT_FAULT_CLEARED = "fault_cleared"
EVENT_BIAS = "bias"

_FAULT_TEXT = {
    "nan_wrench": "force-torque reading holds NaN or infinity",
    "wrench_range": "force-torque reading beyond the sensor range",
    "nan_state": "joint or base state holds NaN or infinity",
    "bad_state": "robot state array of the wrong shape",
    FAULT_STALE_SENSOR: "no new force-torque sample",
    FAULT_FROZEN_CLOCK: "robot clock not advancing",
}


@dataclass(slots=True)
class InputVerdict:
    """What :meth:`SafetySupervisor.check_input` decided about one measurement."""

    ok: bool
    """True: the controller may use the data. False: command zero this tick."""
    wrench_sensor: Array
    """Cleaned wrench in Σ_S (bias removed, dead band applied) [N, N·m], shape (6,); zeros
    when the reading itself is invalid."""
    fault: str = ""
    """'' when ok, else the fault kind (:mod:`teachapp.safety.sensor`); while settling after a
    fault, the kind of the last fault."""
    events: list[EventRecord] = field(default_factory=list)
    """Events to record this tick (fault started, fault cleared, non-finite command, …)."""


class SafetySupervisor:
    """Input validation and command limiting for one robot (module docstring)."""

    def __init__(self, desc: RobotDescription, config: SafetyConfig, period_s: float) -> None:
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise InvalidInputError(
                f"period_s must be a positive number of seconds, not {period_s}"
            )
        self.desc = desc
        self.config = config
        self.period_s = float(period_s)
        self.settle_ticks = math.ceil(config.settle_s / self.period_s - 1e-9)
        """Consecutive valid ticks needed before control resumes after a fault [ticks]."""
        self.limiter = CommandLimiter(desc.arm, config, self.period_s)
        self._kin = ArmKinematics(desc)  # the TCP's Jacobian for the TCP speed limit
        self._bias = BiasCompensator(config.dead_band_force_n, config.dead_band_torque_nm)
        self._seq_watch = ChangeWatch(config.stale_ticks)
        self._clock_watch = ChangeWatch(config.stale_ticks, monotonic=True)
        self._fault = ""
        self._fault_start_ns = 0
        self._valid_ticks = 0
        self._command_fault = False
        self._pending: list[EventRecord] = []
        self._last_t_ns = 0
        self._last_raw = np.zeros(6)
        self._have_raw = False

    # --- input -------------------------------------------------------------------------------
    def check_input(
        self, state: RobotState, t_ns: int, payload_sensor: Array | None = None
    ) -> InputVerdict:
        """Validate one measurement (see the module docstring); ``t_ns`` stamps the events.

        ``payload_sensor``: the wrench of a declared part held at the TCP, in Σ_S [N, N·m]
        (:func:`teachapp.kinematics.payload.payload_wrench_sensor`). It is removed before the
        bias and the dead band, ``dead_band(raw − payload − bias)``: removed after the dead
        band, the band's shrink of the part's weight would be left over as a push up. The range
        checks see the raw reading; :attr:`last_raw_wrench_sensor` is the reading without it
        (what the sensor would read with nobody touching the tool and no part)."""
        self._last_t_ns = t_ns
        events = self._pending
        self._pending = []
        cfg = self.config
        # The watchers see every tick, valid or not, so they count consecutive ticks.
        try:
            stale = self._seq_watch.update(int(state.wrench_seq))
            frozen = self._clock_watch.update(int(state.t_ns))
            kind = state_fault(state) or wrench_fault(
                state.wrench_sensor, cfg.force_range_n, cfg.torque_range_nm
            )
        except (TypeError, ValueError, OverflowError, AttributeError):  # not numbers at all
            stale = frozen = False
            kind = FAULT_BAD_STATE
        if not kind and stale:
            kind = FAULT_STALE_SENSOR
        if not kind and frozen:
            kind = FAULT_FROZEN_CLOCK
        if kind:
            self._valid_ticks = 0
            self.limiter.stop_now()
            if not self._fault:
                self._fault_start_ns = t_ns
                events.append(
                    EventRecord(
                        t_ns,
                        EventLevel.ERROR,
                        EVENT_FAULT,
                        f"safety fault {kind}: {_FAULT_TEXT.get(kind, kind)}; arm and base "
                        f"stopped until {cfg.settle_s:g} s of valid data",
                    )
                )
            self._fault = kind
            return InputVerdict(False, np.zeros(6), kind, events)
        if payload_sensor is None:
            self._last_raw[:] = state.wrench_sensor
        else:
            np.subtract(state.wrench_sensor, payload_sensor, out=self._last_raw)
        self._have_raw = True
        cleaned = self._bias.clean(self._last_raw, np.empty(6))
        if self._fault:
            self._valid_ticks += 1
            if self._valid_ticks < self.settle_ticks:
                return InputVerdict(False, cleaned, self._fault, events)
            lasted_s = (t_ns - self._fault_start_ns) * 1e-9
            events.append(
                EventRecord(
                    t_ns,
                    EventLevel.INFO,
                    EVENT_FAULT_CLEARED,
                    f"safety fault {self._fault} cleared after {lasted_s:.3f} s; control resumes",
                )
            )
            self._fault = ""
            self._valid_ticks = 0
        return InputVerdict(True, cleaned, "", events)

    # --- command -----------------------------------------------------------------------------
    def limit_command(self, command: RobotCommand, state: RobotState) -> RobotCommand:
        """The command to send: always finite, zero during a fault or a protective stop, else
        scaled to the speed, position and acceleration limits with its direction kept."""
        if self._fault or state.protective_stop:
            self.limiter.stop_now()
            return RobotCommand()
        qd = command.qd_rad_s
        if getattr(qd, "shape", None) != (6,):
            return self._reject_command("joint velocity command of the wrong shape")
        try:
            u = [*qd.tolist(), float(command.base_v_m_s), float(command.base_omega_rad_s)]
            finite = all(math.isfinite(x) for x in u)
        except (TypeError, ValueError):
            finite = False
        if not finite:
            return self._reject_command("command holds NaN, infinity or a non-number")
        q = state.q_rad
        if getattr(q, "shape", None) != (6,):
            return self._reject_command("joint positions are not six numbers")
        q_list = q.tolist()
        if not all(math.isfinite(x) for x in q_list):
            return self._reject_command("joint positions are not finite")
        if self._command_fault:
            self._command_fault = False
            self._pending.append(
                EventRecord(
                    self._last_t_ns,
                    EventLevel.INFO,
                    EVENT_FAULT_CLEARED,
                    f"safety fault {FAULT_NONFINITE_COMMAND} cleared: the command is finite",
                )
            )
        try:
            measured = [*state.qd_rad_s.tolist(), *state.base_twist_base.tolist()]
        except (AttributeError, TypeError):
            measured = []
        if len(measured) == 8 and self.limiter.robot_stopped_meanwhile(measured):
            self.limiter.stop_now()  # e.g. an operator stop: do not ramp down into motion again
        kin = self._kin.update(q)
        out = self.limiter.limit(u, q_list, (kin.jac_ee_base, kin.p_ee_base_m))
        return RobotCommand(qd_rad_s=np.array(out[:6]), base_v_m_s=out[6], base_omega_rad_s=out[7])

    def _reject_command(self, why: str) -> RobotCommand:
        self.limiter.stop_now()
        if not self._command_fault:
            self._command_fault = True
            self._pending.append(
                EventRecord(
                    self._last_t_ns,
                    EventLevel.ERROR,
                    EVENT_FAULT,
                    f"safety fault {FAULT_NONFINITE_COMMAND}: {why}; zero sent instead",
                )
            )
        return RobotCommand()

    # --- bias, reset, diagnostics ------------------------------------------------------------
    def zero_bias(self, wrench_sensor: Array, t_ns: int | None = None) -> EventRecord:
        """Take ``wrench_sensor`` (raw reading in Σ_S, nobody touching the tool) as the bias.

        Raises :class:`SafetyFault` for a reading that is not finite or beyond the sensor range:
        a broken sensor must not be zeroed away. Returns the INFO event ``bias`` that records the
        bias removed.
        """
        w = np.asarray(wrench_sensor, dtype=float)
        kind = wrench_fault(w, self.config.force_range_n, self.config.torque_range_nm)
        if kind:
            raise SafetyFault(
                f"cannot zero the force-torque bias: {_FAULT_TEXT.get(kind, kind)} "
                f"({kind}); a valid reading is six finite numbers within "
                f"±{self.config.force_range_n:g} N / ±{self.config.torque_range_nm:g} N·m"
            )
        self._bias.set(w)
        f = ", ".join(f"{v:.3f}" for v in w[:3])
        tau = ", ".join(f"{v:.4f}" for v in w[3:])
        stamp = self._last_t_ns if t_ns is None else t_ns
        return EventRecord(
            stamp,
            EventLevel.INFO,
            EVENT_BIAS,
            f"force-torque bias zeroed (sensor frame): f = ({f}) N, τ = ({tau}) N·m removed",
        )

    def stop_now(self) -> None:
        """The robot was stopped by other means (operator stop): the next command starts from
        rest instead of ramping down from the last one."""
        self.limiter.stop_now()

    @property
    def last_raw_wrench_sensor(self) -> Array | None:
        """The last valid raw FT reading in Σ_S [N, N·m] (a copy), None before the first one;
        without the declared part's weight when one was passed to :meth:`check_input`.

        What a "zero the sensor" button passes to :meth:`zero_bias` (with nobody touching)."""
        return self._last_raw.copy() if self._have_raw else None

    def clear_bias(self) -> None:
        """Forget the bias (raw readings are used again, dead band still applied)."""
        self._bias.clear()

    @property
    def bias_sensor(self) -> Array:
        """The bias removed from every reading, in Σ_S [N, N·m] (a copy)."""
        return self._bias.bias_sensor.copy()

    @property
    def fault(self) -> str:
        """'' when control is allowed, else the kind of the active (or settling) fault."""
        return self._fault

    @property
    def settling(self) -> bool:
        """The data is valid again but not yet for ``settle_s``."""
        return bool(self._fault) and self._valid_ticks > 0

    def reset(self) -> None:
        """Forget the stale counters and the last command (after a protective stop is reset).

        An active input fault is *not* cleared: it still needs ``settle_s`` of valid data from
        now on (a reset never shortens the settling). The bias stays.
        """
        self._seq_watch.reset()
        self._clock_watch.reset()
        self.limiter.reset()
        self._valid_ticks = 0
