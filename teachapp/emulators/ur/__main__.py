"""``python -m teachapp.emulators.ur``: the UR controller emulator in its own process.

Example::

    python -m teachapp.emulators.ur --host 127.0.0.2 --hand-wrench 0,0,-20,0,0,0@2-4 \
        --inject protective-stop@10
"""

from __future__ import annotations

import argparse
import signal
import sys

from teachapp.emulators.ur.config import EmulatorConfig, HandWrench, Injection
from teachapp.emulators.ur.server import UrEmulator
from teachapp.errors import TeachappError


def build_config(
    host: str,
    model: str,
    controller: str,
    hand_wrench: list[str],
    inject: list[str],
    clock: str = "start",
    watchdog_tolerance_s: float = 0.0,
) -> EmulatorConfig:
    """The emulator's configuration from command-line texts; raises InvalidInputError."""
    return EmulatorConfig(
        clock=clock,
        watchdog_tolerance_s=watchdog_tolerance_s,
        host=host,
        model=model,
        controller=controller,
        hand_wrenches=tuple(HandWrench.parse(t) for t in hand_wrench),
        injections=tuple(Injection.parse(t) for t in inject),
    )


def run(config: EmulatorConfig) -> None:
    """Run the emulator until SIGINT/SIGTERM; raises TeachappError when a port is taken."""
    emulator = UrEmulator(config)
    signal.signal(signal.SIGTERM, lambda *_: emulator.shutdown())
    try:
        emulator.run()
    except OSError as exc:
        raise TeachappError(f"emulator cannot listen on {config.host}: {exc.strerror}") from None
    except KeyboardInterrupt:
        emulator.shutdown()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m teachapp.emulators.ur",
        description="A UR controller EMULATOR (RTDE 30004, dashboard 29999, script 30003) "
        "with its own rules; not a robot.",
    )
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--model", default="ur10e")
    parser.add_argument("--controller", default="5.15", help="5.15 (e-series) or 3.15 (CB3)")
    parser.add_argument("--hand-wrench", action="append", default=[], metavar="W@T0-T1")
    parser.add_argument("--inject", action="append", default=[], metavar="EVENT@T")
    parser.add_argument(
        "--clock",
        default="start",
        choices=("start", "program"),
        help="--hand-wrench and --inject times count from the emulator's start or from the "
        "first control program's start",
    )
    parser.add_argument(
        "--watchdog-tolerance",
        type=float,
        default=0.0,
        metavar="S",
        help="extra seconds the RTDE watchdog allows beyond its client's period (UR: none; "
        "for tests on a shared machine that do not test the watchdog)",
    )
    args = parser.parse_args(argv)
    try:
        config = build_config(
            args.host,
            args.model,
            args.controller,
            args.hand_wrench,
            args.inject,
            args.clock,
            args.watchdog_tolerance,
        )
        run(config)
    except TeachappError as exc:
        sys.stderr.write(f"teachapp emulator ur: error: {exc}\n")
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
