"""The parts of the MiR path without a network: the emulator's unicycle model, the messages,
and the rate-paced latest-wins twist sender."""

from __future__ import annotations

import math
import threading
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teachapp.emulators.mir import (
    A_MAX_M_S2,
    ALPHA_MAX_RAD_S2,
    V_MAX_M_S,
    W_MAX_RAD_S,
    Injection,
    InjectionError,
    UnicycleBase,
    odometry_message,
)
from teachapp.errors import RobotError
from teachapp.robot.mir.messages import RobotStateReading, odometry_fields, twist_stamped
from teachapp.robot.mir.sender import LatestTwistSender

# Robot emulators and control loops with real-time deadlines (the UR's 40 ms watchdog): `make
# test` runs these modules alone, one test at a time, after the parallel phase.
pytestmark = pytest.mark.realtime

speeds = st.floats(-3.0, 3.0, allow_nan=False)
steps = st.floats(1e-4, 0.05, allow_nan=False)


@settings(max_examples=200)
@given(st.lists(st.tuples(steps, speeds, speeds), min_size=1, max_size=40))
def test_the_unicycle_respects_its_speed_and_acceleration_limits(
    commands: list[tuple[float, float, float]],
) -> None:
    """Whatever the commands, |v| ≤ 1 m/s, |ω| ≤ 1.5 rad/s, and per step of dt the speeds
    change by at most 2 m/s² · dt and 2.5 rad/s² · dt."""
    base = UnicycleBase()
    for dt, v_cmd, w_cmd in commands:
        v0, w0 = base.v_m_s, base.omega_rad_s
        base.step(dt, v_cmd, w_cmd)
        assert abs(base.v_m_s) <= V_MAX_M_S and abs(base.omega_rad_s) <= W_MAX_RAD_S
        assert abs(base.v_m_s - v0) <= A_MAX_M_S2 * dt + 1e-12
        assert abs(base.omega_rad_s - w0) <= ALPHA_MAX_RAD_S2 * dt + 1e-12


@settings(max_examples=100)
@given(st.floats(0.05, 1.0), st.floats(0.1, 1.5))
def test_a_constant_twist_drives_a_circle_of_radius_v_over_omega(v: float, w: float) -> None:
    """At constant (v, ω) from the origin heading +x, the base stays on the circle of radius
    v/ω about (0, v/ω) and is back at the start after 2π/ω (exact arcs, no drift)."""
    base = UnicycleBase(v_m_s=v, omega_rad_s=w)
    radius = v / w
    period = 2 * math.pi / w
    n = 997
    for _ in range(n):
        base.step(period / n, v, w)
        assert math.hypot(base.x_m, base.y_m - radius) == pytest.approx(radius, abs=1e-9)
    assert base.x_m == pytest.approx(0.0, abs=1e-9) and base.y_m == pytest.approx(0.0, abs=1e-9)


def test_turning_in_place_never_translates() -> None:
    """v = 0 and any ω: the position stays exactly at the origin."""
    base = UnicycleBase()
    for _ in range(500):
        base.step(0.01, 0.0, 1.0)
    assert (base.x_m, base.y_m) == (0.0, 0.0) and base.theta_rad != 0.0


def test_odometry_round_trips_through_the_backend_parser() -> None:
    """The emulator's nav_msgs/Odometry reads back in the backend as the same pose and speeds
    (θ through the quaternion, also past ±π)."""
    for theta in (0.0, 0.7, -2.9, 3.1):
        base = UnicycleBase(x_m=1.5, y_m=-0.25, theta_rad=theta, v_m_s=0.2, omega_rad_s=-0.3)
        (x, y, th), v, w = odometry_fields(odometry_message(base, 1, 1e9))
        assert (x, y, v, w) == (1.5, -0.25, 0.2, -0.3)
        assert th == pytest.approx(theta, abs=1e-12)


def test_malformed_messages_are_robot_errors() -> None:
    """An /odom without its fields or with NaN, a /robot_state without robot_state: RobotError."""
    with pytest.raises(RobotError):
        odometry_fields({"pose": {}})
    msg = odometry_message(UnicycleBase(), 1, 0.0)
    msg["twist"]["twist"]["linear"]["x"] = float("nan")
    with pytest.raises(RobotError):
        odometry_fields(msg)
    with pytest.raises(RobotError):
        RobotStateReading.from_message({"robot_state_string": "Ready"})
    assert RobotStateReading.from_message({"robot_state": 4}).text == "Pause"


def test_twist_stamped_has_a_header_and_the_command() -> None:
    """The /cmd_vel message is a TwistStamped: header with a stamp, v on linear.x, ω on
    angular.z, nothing else."""
    msg = twist_stamped(0.25, -0.5, t_unix_s=12.75)
    assert msg["header"]["stamp"] == {"secs": 12, "nsecs": 750_000_000}
    assert msg["twist"]["linear"] == {"x": 0.25, "y": 0.0, "z": 0.0}
    assert msg["twist"]["angular"] == {"x": 0.0, "y": 0.0, "z": -0.5}


def test_injections_parse_and_refuse_bad_input() -> None:
    """``EVENT@T``: known events and T ≥ 0 only."""
    assert Injection.parse("drop@2.5") == Injection("drop", 2.5)
    for bad in ("drop", "boom@1", "pause@-0.1", "pause@inf", "pause@x"):
        with pytest.raises(InjectionError):
            Injection.parse(bad)


def _wait(condition, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


def test_the_sender_publishes_the_latest_twist_and_nothing_after_close() -> None:
    """Many set() calls between two periods: only set values are published, the last one wins;
    zero_now() publishes a zero twist; after close() nothing more is published."""
    published: list[tuple[float, float]] = []
    lock = threading.Lock()

    def publish(v: float, w: float) -> None:
        with lock:
            published.append((v, w))

    sender = LatestTwistSender(publish, rate_hz=40.0)
    values = [(0.001 * i, -0.002 * i) for i in range(1, 2001)]
    for value in values:
        sender.set(*value)
    _wait(lambda: published and published[-1] == values[-1])
    with lock:
        assert set(published) <= {*values, (0.0, 0.0)}
    sender.zero_now()
    _wait(lambda: published[-1] == (0.0, 0.0))
    sender.close()
    n = len(published)
    time.sleep(0.2)  # eight periods
    assert len(published) == n


def test_a_failing_publish_does_not_stop_the_sender() -> None:
    """A publish that raises is counted; the sender keeps publishing later periods."""
    calls: list[int] = []

    def publish(v: float, w: float) -> None:
        calls.append(1)
        if len(calls) <= 2:
            raise ConnectionError("transient")

    sender = LatestTwistSender(publish, rate_hz=50.0)
    _wait(lambda: len(calls) >= 5)
    sender.close()
    assert sender.errors == 2


def test_the_cli_command_refuses_bad_input_as_a_teachapp_error() -> None:
    """``emulator mir`` with a bad --inject or --port raises InvalidInputError (the CLI's one
    line and exit code 2), before it listens."""
    import typer

    from teachapp.cli.emulator_mir_cmd import register
    from teachapp.errors import InvalidInputError

    app = typer.Typer()
    register(app)

    @app.command("other")
    def _other() -> None:  # a second command, so that "mir" is a subcommand name
        """Unused."""

    for args in (["mir", "--inject", "boom@1"], ["mir", "--port", "70000"]):
        with pytest.raises(InvalidInputError):
            app(args=args, standalone_mode=False)


def test_a_twist_not_renewed_expires_to_zero() -> None:
    """A twist set once is published until it is older than max_age_s, then as zero: a control
    thread that stops renewing it (a hang) does not keep the base moving."""
    published: list[tuple[float, float]] = []
    sender = LatestTwistSender(lambda v, w: published.append((v, w)), 50.0, max_age_s=0.1)
    sender.set(0.2, 0.1)
    _wait(lambda: (0.2, 0.1) in published and published[-1] == (0.0, 0.0))
    sender.close()
    first_zero = published.index((0.0, 0.0), published.index((0.2, 0.1)))
    assert set(published[first_zero:]) == {(0.0, 0.0)}
    assert sender.expired >= 1
