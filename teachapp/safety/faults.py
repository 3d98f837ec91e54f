"""Fault injection: a backend wrapper that corrupts what the robot reports, for tests and soaks.

Wrap any :class:`~teachapp.robot.backend.RobotBackend` (usually the
:class:`~teachapp.robot.sim.SimulatedChimera`) and give it a schedule of faults in the inner
backend's clock::

    backend = FaultInjectingBackend(sim, [
        Fault("dropout", start_s=1.0, duration_s=0.05),     # FT samples stop: seq and value held
        Fault("nan", start_s=2.0, duration_s=0.01),         # NaN burst in the wrench
        Fault("frozen_clock", start_s=3.0, duration_s=0.1), # robot clock stops advancing
    ])
    loop = ControlLoop(desc, params, backend, supervisor=supervisor)

Fault kinds (what :meth:`FaultInjectingBackend.read_state` does while one is active):

================  ==========================================================================
``dropout``       the FT reading and its sequence number stay those of the last sample before
                  the fault (a sensor that stopped sending)
``nan``           one wrench component (cycling through the six) is NaN
``inf``           one wrench component is +inf or −inf
``spike``         one force component reads ``spike_n`` (default 5000 N, beyond any range)
``nan_joint``     one joint position is NaN
``frozen_clock``  ``t_ns`` stays at its value when the fault started
================  ==========================================================================

The wrapper also audits every command that reaches the inner backend (``sent``, ``nonfinite_sent``,
``max_abs_qd_sent``): "no NaN ever reaches a backend" is checked here, outside the supervisor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from teachapp.errors import InvalidInputError
from teachapp.robot.backend import RobotBackend, RobotCommand, RobotState, WrappedBackend

Array = NDArray[np.float64]

FaultKind = Literal["dropout", "nan", "inf", "spike", "nan_joint", "frozen_clock"]
FAULT_KINDS: tuple[FaultKind, ...] = ("dropout", "nan", "inf", "spike", "nan_joint", "frozen_clock")


@dataclass(frozen=True)
class Fault:
    """One fault: ``kind`` active for t ∈ [start_s, start_s + duration_s) of the inner clock."""

    kind: FaultKind
    start_s: float
    duration_s: float
    spike_n: float = 5000.0
    """Force of a ``spike`` [N]."""

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise InvalidInputError(f"unknown fault {self.kind!r}; valid: {', '.join(FAULT_KINDS)}")
        if not (math.isfinite(self.start_s) and math.isfinite(self.duration_s)):
            raise InvalidInputError("fault start_s and duration_s must be finite [s]")
        if self.duration_s <= 0.0:
            raise InvalidInputError("fault duration_s must be positive [s]")

    def active(self, t_s: float) -> bool:
        return self.start_s <= t_s < self.start_s + self.duration_s


def random_schedule(
    rng: np.random.Generator,
    duration_s: float,
    *,
    rate_per_s: float = 0.05,
    max_fault_s: float = 0.1,
    kinds: tuple[FaultKind, ...] = FAULT_KINDS,
) -> list[Fault]:
    """Faults at Poisson times (``rate_per_s`` [1/s]), durations uniform in (2 ms, max_fault_s]."""
    faults: list[Fault] = []
    t = 0.0
    while True:
        t += float(rng.exponential(1.0 / rate_per_s))
        if t >= duration_s:
            return faults
        kind = kinds[int(rng.integers(len(kinds)))]
        faults.append(Fault(kind, t, float(rng.uniform(0.002, max_fault_s))))


@dataclass
class FaultLog:
    """What happened at each read (for tests): which faults were active."""

    t_ns: list[int] = field(default_factory=list)
    """Inner (true) clock of each read [ns]."""
    active: list[tuple[FaultKind, ...]] = field(default_factory=list)


class FaultInjectingBackend(WrappedBackend):
    """A :class:`RobotBackend` that forwards to ``inner`` and corrupts its state (module doc)."""

    def __init__(
        self,
        inner: RobotBackend,
        faults: list[Fault] | tuple[Fault, ...] = (),
        *,
        keep_log: bool = True,
    ) -> None:
        super().__init__(inner)
        self.faults = sorted(faults, key=lambda f: f.start_s)
        self.keep_log = keep_log
        """Append every read to :attr:`log` (for tests; off for long runs: it grows per tick)."""
        self.log = FaultLog()
        self.sent = 0
        """Commands that reached the inner backend."""
        self.nonfinite_sent = 0
        """Of those, how many held a NaN or ±inf (must stay 0 behind a supervisor)."""
        self.max_abs_qd_sent = np.zeros(6)
        """Largest |q̇_k| that reached the inner backend [rad/s]."""
        self.max_abs_base_sent = np.zeros(2)
        """Largest |ẋ| [m/s], |θ̇| [rad/s] that reached the inner backend."""
        self.last_command: RobotCommand | None = None
        """The command of the last :meth:`send_command` (what the robot was asked to do)."""
        self._last_good: RobotState | None = None
        self._frozen_t_ns: int | None = None
        self._k = 0

    # --- RobotBackend (what it changes) --------------------------------------------------------
    def read_state(self) -> RobotState:
        state = self.inner.read_state()
        t_s = state.t_ns * 1e-9
        active = tuple(f.kind for f in self.faults if f.active(t_s))
        if self.keep_log:
            self.log.t_ns.append(state.t_ns)
            self.log.active.append(active)
        self._k += 1
        if "dropout" in active:
            if self._last_good is not None:
                state.wrench_sensor = self._last_good.wrench_sensor.copy()
                state.wrench_seq = self._last_good.wrench_seq
        else:
            self._last_good = state
        if "frozen_clock" in active:
            if self._frozen_t_ns is None:
                self._frozen_t_ns = state.t_ns
            state.t_ns = self._frozen_t_ns
        else:
            self._frozen_t_ns = None
        index = self._k % 6
        if "nan" in active or "inf" in active or "spike" in active:
            wrench = np.array(state.wrench_sensor, dtype=float)
            if "nan" in active:
                wrench[index] = math.nan
            if "inf" in active:
                wrench[(index + 1) % 6] = math.inf if self._k % 2 else -math.inf
            if "spike" in active:
                spike = next(f.spike_n for f in self.faults if f.kind == "spike" and f.active(t_s))
                wrench[index % 3] = spike
            state.wrench_sensor = wrench
        if "nan_joint" in active:
            q = np.array(state.q_rad, dtype=float)
            q[index] = math.nan
            state.q_rad = q
        return state

    def send_command(self, command: RobotCommand) -> RobotCommand:
        qd = np.asarray(command.qd_rad_s, dtype=float)
        base = np.array([command.base_v_m_s, command.base_omega_rad_s], dtype=float)
        self.sent += 1
        self.last_command = command
        if not (np.all(np.isfinite(qd)) and np.all(np.isfinite(base))):
            self.nonfinite_sent += 1
        else:
            np.maximum(self.max_abs_qd_sent, np.abs(qd), out=self.max_abs_qd_sent)
            np.maximum(self.max_abs_base_sent, np.abs(base), out=self.max_abs_base_sent)
        return self.inner.send_command(command)
