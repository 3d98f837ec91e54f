"""What the UR controller emulator emulates: model, controller version, hand wrenches, events."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from enum import StrEnum

from teachapp.errors import InvalidInputError
from teachapp.kinematics.arm_models import ARM_MODELS


class Event(StrEnum):
    """What ``--inject EVENT@T`` raises at T seconds after the emulator started."""

    PROTECTIVE_STOP = "protective-stop"
    SAFEGUARD_STOP = "safeguard-stop"
    EMERGENCY_STOP = "emergency-stop"
    LOCAL_MODE = "local-mode"
    CONNECTION_DROP = "connection-drop"
    REDUCED_MODE = "reduced-mode"
    FAULT = "fault"
    PROGRAM_STOP = "program-stop"
    SPEED_SLIDER = "speed-slider"
    FREEDRIVE = "freedrive"
    OUTPUTS_FROZEN = "outputs-frozen"
    """The digital outputs stop following RTDE input packages (they keep their levels): stands
    for a controller that does not apply what a client sends."""
    INPUT = "input"
    """A digital input changes: ``inputN=on@T`` / ``inputN=off@T`` (N = 0..7)."""


@dataclass(frozen=True, slots=True)
class HandWrench:
    """A wrench on the tool in UR's base frame Σ_M at the TCP [N, N·m], during t0..t1 [s]."""

    wrench_base: tuple[float, float, float, float, float, float]
    t0_s: float
    t1_s: float

    @staticmethod
    def parse(text: str) -> HandWrench:
        """``FX,FY,FZ,TX,TY,TZ@T0-T1``, e.g. ``0,0,-20,0,0,0@2-4``."""
        try:
            values, times = text.split("@")
            w = tuple(float(v) for v in values.split(","))
            t0, t1 = (float(t) for t in times.split("-"))
        except ValueError:
            raise InvalidInputError(
                f"--hand-wrench {text!r}: expected FX,FY,FZ,TX,TY,TZ@T0-T1 [N, N·m, s], "
                "e.g. 0,0,-20,0,0,0@2-4"
            ) from None
        if len(w) != 6 or not all(math.isfinite(v) for v in (*w, t0, t1)) or not 0 <= t0 < t1:
            raise InvalidInputError(
                f"--hand-wrench {text!r}: expected FX,FY,FZ,TX,TY,TZ@T0-T1, six finite numbers "
                "and 0 ≤ T0 < T1 [s]"
            )
        return HandWrench((w[0], w[1], w[2], w[3], w[4], w[5]), t0, t1)


@dataclass(frozen=True, slots=True)
class Injection:
    """An event at ``t_s`` seconds after the emulator started."""

    event: Event
    t_s: float
    input_index: int = -1
    """For :attr:`Event.INPUT`: which standard digital input (0..7)."""
    input_on: bool = False
    """For :attr:`Event.INPUT`: held (True) or released."""

    @staticmethod
    def parse(text: str) -> Injection:
        """``EVENT@T``, e.g. ``protective-stop@3``, or ``inputN=on@T`` / ``inputN=off@T``."""
        names = ", ".join(e.value for e in Event if e is not Event.INPUT)
        try:
            name, t = text.split("@")
            t_s = float(t)
            index, on = -1, False
            match = re.fullmatch(r"input([0-7])=(on|off)", name)
            if match:
                event, index, on = Event.INPUT, int(match[1]), match[2] == "on"
            else:
                event = Event(name)
                if event is Event.INPUT:
                    raise ValueError(name)
        except ValueError:
            raise InvalidInputError(
                f"--inject {text!r}: expected EVENT@T with EVENT one of {names}, "
                "or inputN=on|off (N = 0..7)"
            ) from None
        if not (math.isfinite(t_s) and t_s >= 0.0):
            raise InvalidInputError(f"--inject {text!r}: T must be a time ≥ 0 [s]")
        return Injection(event, t_s, index, on)


CONTROLLERS: dict[str, tuple[int, int, int, int]] = {
    "5.15": (5, 15, 0, 12345),
    "3.15": (3, 15, 8, 12345),
}


@dataclass(frozen=True, slots=True)
class EmulatorConfig:
    """Everything the emulator is started with."""

    host: str = "127.0.0.1"
    model: str = "ur10e"
    controller: str = "5.15"
    hand_wrenches: tuple[HandWrench, ...] = ()
    injections: tuple[Injection, ...] = ()
    q0_rad: tuple[float, ...] = (0.0, -1.9, 1.9, -1.57, -1.57, 0.0)
    payload_kg: float = 0.0
    payload_cog_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tcp_offset: tuple[float, ...] = (0.0,) * 6
    """TCP in the flange: x, y, z [m], rotation vector [rad] (as the pendant's TCP setting)."""
    remote_control: bool = True
    speed_slider_after: float = 0.5
    """The speed slider after a ``speed-slider`` event [-]."""
    clock: str = "start"
    """What ``--hand-wrench`` and ``--inject`` times count from: ``start`` (the emulator's
    start) or ``program`` (the first control program started: after a client's connect)."""
    watchdog_tolerance_s: float = 0.0
    """Extra time [s] the emulator's RTDE watchdog allows beyond the period its client armed
    (UR's rule: none). For tests on a shared machine whose stalls are not what they test; the
    tests of the watchdog itself keep 0."""
    extra: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.model not in ARM_MODELS or not self.model.startswith("ur"):
            names = ", ".join(n for n in ARM_MODELS if n.startswith("ur"))
            raise InvalidInputError(f"--model {self.model!r}: one of {names}")
        if self.controller not in CONTROLLERS:
            raise InvalidInputError(
                f"--controller {self.controller!r}: one of {', '.join(CONTROLLERS)}"
            )
        if self.clock not in ("start", "program"):
            raise InvalidInputError(f"--clock {self.clock!r}: one of start, program")
        if not 0.0 <= self.watchdog_tolerance_s <= 10.0:
            raise InvalidInputError(f"--watchdog-tolerance {self.watchdog_tolerance_s}: 0..10 s")
        if len(self.q0_rad) != 6 or len(self.tcp_offset) != 6:
            raise InvalidInputError("q0_rad and tcp_offset need six numbers")

    @property
    def version(self) -> tuple[int, int, int, int]:
        return CONTROLLERS[self.controller]

    @property
    def e_series(self) -> bool:
        """e-series (major > 3): 500 Hz and a built-in FT sensor; CB3: 125 Hz, no FT sensor."""
        return self.version[0] > 3

    @property
    def rate_hz(self) -> float:
        return 500.0 if self.e_series else 125.0
