"""The safety supervisor: bad input stops arm and base within one tick, with one event at the
start and one at the end of a fault, and control resumes only after the settling time.

Oracles: the configured range, stale count and settling time (counted independently here), exact
zeros, the bias arithmetic and the speed box of the arm model.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teachapp.errors import InvalidInputError, SafetyFault, TeachappError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.records import EventLevel
from teachapp.robot.backend import RobotCommand, RobotState
from teachapp.safety.config import SafetyConfig
from teachapp.safety.supervisor import SafetySupervisor

PERIOD_S = 0.002  # [s]
TICK_NS = 2_000_000
Q_HOME = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
MOVING = RobotCommand(np.array([0.5, -0.2, 0.3, 0.1, 0.2, -0.1]), 0.2, 0.1)


class Feed:
    """A fresh, advancing measurement each tick (new FT sample, clock moving); the measured
    velocities are the last command sent (a robot that follows its command exactly)."""

    def __init__(self, wrench: np.ndarray | None = None) -> None:
        self.k = 0
        self.wrench = np.array([10.0, -5.0, 3.0, 0.5, 0.1, -0.2]) if wrench is None else wrench
        self.sent = RobotCommand()

    def state(self, **override: object) -> RobotState:
        self.k += 1
        s = RobotState(
            t_ns=self.k * TICK_NS,
            q_rad=Q_HOME.copy(),
            qd_rad_s=np.array(self.sent.qd_rad_s, dtype=float),
            base_pose_world=np.zeros(3),
            base_twist_base=np.array([self.sent.base_v_m_s, self.sent.base_omega_rad_s]),
            wrench_sensor=self.wrench.copy(),
            wrench_seq=self.k,
        )
        for name, value in override.items():
            setattr(s, name, value)
        return s


def _sup(**cfg: object) -> SafetySupervisor:
    return SafetySupervisor(RobotDescription.named(), SafetyConfig(**cfg), PERIOD_S)  # type: ignore[arg-type]


def _is_zero(cmd: RobotCommand) -> bool:
    return bool(
        np.all(cmd.qd_rad_s == 0.0) and cmd.base_v_m_s == 0.0 and cmd.base_omega_rad_s == 0.0
    )


def _tick(sup: SafetySupervisor, state: RobotState, command: RobotCommand = MOVING, feed=None):
    verdict = sup.check_input(state, state.t_ns)
    sent = sup.limit_command(command if verdict.ok else RobotCommand.zero(), state)
    if feed is not None:
        feed.sent = sent
    return verdict, sent


def _bad_wrench(kind: str) -> dict[str, object]:
    w = np.array([10.0, -5.0, 3.0, 0.5, 0.1, -0.2])
    if kind == "nan":
        w[2] = math.nan
    elif kind == "inf":
        w[4] = -math.inf
    elif kind == "force_range":
        w[1] = 500.5  # [N], default range 500 N per axis
    elif kind == "torque_range":
        w[5] = 50.01  # [N·m]
    return {"wrench_sensor": w}


BAD_INPUTS: dict[str, tuple[dict[str, object], str]] = {
    "nan": (_bad_wrench("nan"), "nan_wrench"),
    "inf": (_bad_wrench("inf"), "nan_wrench"),
    "force_range": (_bad_wrench("force_range"), "wrench_range"),
    "torque_range": (_bad_wrench("torque_range"), "wrench_range"),
    "nan_joint": ({"q_rad": np.array([0.0, math.nan, 1.9, -1.57, -1.57, 0.0])}, "nan_state"),
    "inf_joint_rate": ({"qd_rad_s": np.array([0, 0, math.inf, 0, 0, 0.0])}, "nan_state"),
    "nan_base": ({"base_pose_world": np.array([0.0, math.nan, 0.0])}, "nan_state"),
    "short_wrench": ({"wrench_sensor": np.zeros(5)}, "bad_state"),
}


@pytest.mark.parametrize("name", list(BAD_INPUTS))
def test_bad_input_stops_within_the_tick_and_resumes_after_settling(name: str) -> None:
    """A bad sample while moving: that same tick the verdict is not ok, the command sent is an
    exact zero (arm and base), one ERROR 'fault' event names the kind; the fault lasts as long as
    the data is bad without more events; after good data returns, control resumes exactly after
    ⌈settle_s / dt⌉ valid ticks with one 'fault_cleared' event, and ramps up from rest."""
    override, kind = BAD_INPUTS[name]
    sup = _sup()
    feed = Feed()
    for _ in range(200):  # cruise: the command is non-zero
        verdict, sent = _tick(sup, feed.state(), feed=feed)
        assert verdict.ok and not verdict.events
    assert not _is_zero(sent)

    events = []
    for i in range(7):
        verdict, sent = _tick(sup, feed.state(**override), feed=feed)
        assert not verdict.ok and verdict.fault == kind
        assert _is_zero(sent), f"tick {i} of the fault sent a non-zero command"
        events += verdict.events
    assert [(e.kind, e.level) for e in events] == [("fault", EventLevel.ERROR)]
    assert kind in events[0].text

    settle_ticks = math.ceil(0.2 / PERIOD_S)
    events = []
    for i in range(1, settle_ticks + 1):
        verdict, sent = _tick(sup, feed.state(), feed=feed)
        events += verdict.events
        if i < settle_ticks:
            assert not verdict.ok and _is_zero(sent), f"resumed early, at valid tick {i}"
    assert verdict.ok and verdict.fault == ""
    assert [(e.kind, e.level) for e in events] == [("fault_cleared", EventLevel.INFO)]
    # Ramp-up from rest: the first command after the fault is one acceleration step.
    step = np.array(SafetyConfig().joint_accel_max_rad_s2) * PERIOD_S
    assert np.all(np.abs(sent.qd_rad_s) <= step * (1 + 1e-9))
    assert np.linalg.norm(sent.qd_rad_s) > 0.0


def test_stale_sensor_after_more_than_n_ticks() -> None:
    """The FT sequence number unchanged for N ticks is tolerated; for N + 1 it is a
    'stale_sensor' fault that zeroes the command in that tick (N = 3 by default)."""
    sup = _sup()
    feed = Feed()
    for _ in range(50):
        _tick(sup, feed.state(), feed=feed)
    seq = feed.k
    for repeat in range(1, 4):
        verdict, sent = _tick(sup, feed.state(wrench_seq=seq), feed=feed)
        assert verdict.ok, f"stale after only {repeat} repeated ticks"
    verdict, sent = _tick(sup, feed.state(wrench_seq=seq), feed=feed)
    assert not verdict.ok and verdict.fault == "stale_sensor" and _is_zero(sent)
    assert [e.kind for e in verdict.events] == ["fault"]


def test_frozen_clock_is_a_fault() -> None:
    """The robot clock not advancing for more than N ticks (FT samples still new) is a
    'frozen_clock' fault; a clock running backwards counts as not advancing."""
    sup = _sup(stale_ticks=2)
    feed = Feed()
    for _ in range(20):
        _tick(sup, feed.state(), feed=feed)
    t_frozen = feed.k * TICK_NS
    verdicts = [_tick(sup, feed.state(t_ns=t_frozen - k), feed=feed)[0] for k in range(3)]
    assert [v.ok for v in verdicts] == [True, True, False]
    assert verdicts[-1].fault == "frozen_clock"


def test_bad_data_during_settling_restarts_the_settling_time() -> None:
    """One bad sample in the middle of the settling time restarts it: the whole settle time of
    consecutive valid data is needed, and no second 'fault' event is raised."""
    sup = _sup(settle_s=0.02)  # 10 ticks
    feed = Feed()
    _tick(sup, feed.state(), feed=feed)
    events = list(_tick(sup, feed.state(**_bad_wrench("nan")), feed=feed)[0].events)
    oks = []
    for k in range(30):
        override = _bad_wrench("nan") if k == 5 else {}
        verdict, _ = _tick(sup, feed.state(**override), feed=feed)
        oks.append(verdict.ok)
        events += verdict.events
    first_ok = oks.index(True)
    assert first_ok == 5 + 10  # 10 valid ticks after the bad one at index 5
    assert all(oks[first_ok:])
    assert [e.kind for e in events] == ["fault", "fault_cleared"]


def test_zero_bias_removes_the_reading_and_records_it() -> None:
    """After zero_bias(b), a reading b + x yields dead_band(x) (norm band, 2 N / 0.2 N·m), and
    the event states the removed bias; the bias survives reset()."""
    sup = _sup()
    bias = np.array([12.5, -3.0, 7.25, 0.4, -0.3, 0.05])
    event = sup.zero_bias(bias, t_ns=42)
    assert event.kind == "bias" and event.t_ns == 42 and event.level == EventLevel.INFO
    assert "12.500" in event.text and "-3.000" in event.text and "7.250" in event.text
    sup.reset()
    x = np.array([3.0, 4.0, 0.0, 0.0, 0.3, 0.4])  # |f| = 5 N, |τ| = 0.5 N·m
    feed = Feed(wrench=bias + x)
    verdict = sup.check_input(feed.state(), 0)
    assert verdict.ok
    expected = np.concatenate((x[:3] * (5.0 - 2.0) / 5.0, x[3:] * (0.5 - 0.2) / 0.5))
    assert np.allclose(verdict.wrench_sensor, expected, atol=1e-12)
    below = Feed(wrench=bias + np.array([1.0, 1.0, 1.0, 0.1, 0.1, 0.1]))  # inside both bands
    assert np.all(sup.check_input(below.state(), 0).wrench_sensor == 0.0)


def test_a_declared_payload_is_removed_before_the_dead_band() -> None:
    """A held part's weight passed as ``payload_sensor``: a reading of bias + weight (nobody
    touching) is exactly zero, not the band's 2 N shrink of the weight left over as a push up;
    bias + weight + x yields dead_band(x); zeroing then takes the reading without the weight."""
    sup = _sup()
    bias = np.array([1.0, -2.0, 0.5, 0.05, 0.0, -0.02])
    sup.zero_bias(bias)
    weight = np.array([0.0, 0.0, -19.6133, 0.4, -0.3, 0.0])  # 2 kg, its moment about Σ_S
    held = Feed(wrench=bias + weight)
    assert np.all(sup.check_input(held.state(), 0, weight).wrench_sensor == 0.0)
    x = np.array([0.0, 6.0, 8.0, 0.0, 0.0, 0.0])  # |f| = 10 N
    pushed = Feed(wrench=bias + weight + x)
    cleaned = sup.check_input(pushed.state(), 0, weight).wrench_sensor
    assert np.allclose(cleaned, np.concatenate((x[:3] * (10.0 - 2.0) / 10.0, np.zeros(3))))
    assert np.allclose(sup.last_raw_wrench_sensor, bias + x)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "reading",
    [np.array([math.nan, 0, 0, 0, 0, 0]), np.array([0, 0, 600.0, 0, 0, 0]), np.zeros(3)],
)
def test_zero_bias_refuses_invalid_readings(reading: np.ndarray) -> None:
    """A NaN, out-of-range or malformed reading cannot be zeroed away: SafetyFault (a
    TeachappError) with a message saying what is valid, and the bias is unchanged."""
    sup = _sup()
    with pytest.raises(SafetyFault, match="valid reading") as info:
        sup.zero_bias(reading)
    assert isinstance(info.value, TeachappError)
    assert np.all(sup.bias_sensor == 0.0)


@pytest.mark.parametrize(
    "command",
    [
        RobotCommand(np.array([0.1, math.nan, 0, 0, 0, 0]), 0.0, 0.0),
        RobotCommand(np.zeros(6), math.inf, 0.0),
        RobotCommand(np.zeros(6), 0.0, -math.nan),
        RobotCommand(np.zeros(7), 0.0, 0.0),
    ],
)
def test_nonfinite_command_never_reaches_the_backend(command: RobotCommand) -> None:
    """A command holding NaN/inf (or of the wrong shape) becomes an exact zero; one 'fault'
    event (nonfinite_command) is reported with the next verdict and one 'fault_cleared' once the
    commands are finite again; after it the command ramps up from rest."""
    sup = _sup()
    feed = Feed()
    for _ in range(100):
        _tick(sup, feed.state(), feed=feed)
    events = []
    for _ in range(3):
        state = feed.state()
        events += sup.check_input(state, state.t_ns).events
        assert _is_zero(sup.limit_command(command, state))
    for _ in range(3):
        verdict, sent = _tick(sup, feed.state(), feed=feed)
        events += verdict.events
    events += sup.check_input(feed.state(), 0).events
    assert [e.kind for e in events] == ["fault", "fault_cleared"]
    assert "nonfinite_command" in events[0].text
    step = np.array(SafetyConfig().joint_accel_max_rad_s2) * PERIOD_S
    assert np.all(np.abs(sent.qd_rad_s) <= 3 * step * (1 + 1e-9))


def test_protective_stop_sends_zero_and_restarts_from_rest() -> None:
    """While the backend reports a protective stop the command is zero; after it the command
    ramps up again from rest (one acceleration step)."""
    sup = _sup()
    feed = Feed()
    for _ in range(100):
        _tick(sup, feed.state(), feed=feed)
    _, sent = _tick(sup, feed.state(protective_stop=True), feed=feed)
    assert _is_zero(sent)
    _, sent = _tick(sup, feed.state(), feed=feed)
    step = np.array(SafetyConfig().joint_accel_max_rad_s2) * PERIOD_S
    assert np.all(np.abs(sent.qd_rad_s) <= step * (1 + 1e-9)) and not _is_zero(sent)


finite = st.floats(-1e3, 1e3, allow_nan=False)
anything = st.one_of(
    finite, st.just(math.nan), st.just(math.inf), st.just(-math.inf), st.floats(-1e300, 1e300)
)


@settings(max_examples=60)
@given(
    ticks=st.lists(
        st.tuples(
            st.lists(anything, min_size=6, max_size=6),  # wrench
            st.lists(anything, min_size=6, max_size=6),  # command q̇
            anything,  # base v
            anything,  # base ω
            st.booleans(),  # new FT sample?
            st.floats(-3.0, 3.0),  # q1
        ),
        min_size=1,
        max_size=40,
    ),
    fraction=st.floats(0.05, 1.0),
    v_max=st.floats(0.01, 2.0),
    w_max=st.floats(0.01, 2.0),
)
def test_sent_command_is_always_finite_and_within_limits(
    ticks: list, fraction: float, v_max: float, w_max: float
) -> None:
    """Whatever the readings and commands (NaN, inf, huge, stale), every command sent is finite,
    inside the joint speed box (fraction × qd_max) and the base limits, and is an exact zero in
    every tick whose verdict is not ok."""
    desc = RobotDescription.named()
    cfg = SafetyConfig(
        joint_speed_fraction=fraction, base_speed_max_m_s=v_max, base_turn_rate_max_rad_s=w_max
    )
    sup = SafetySupervisor(desc, cfg, PERIOD_S)
    qd_max = np.array(desc.arm.qd_max_rad_s) * fraction
    seq = 0
    for k, (wrench, qd, v, w, fresh, q1) in enumerate(ticks * 3):
        seq += int(fresh)
        q = Q_HOME.copy()
        q[0] = q1
        state = RobotState(
            (k + 1) * TICK_NS, q, np.zeros(6), np.zeros(3), np.zeros(2), np.array(wrench), seq
        )
        verdict = sup.check_input(state, state.t_ns)
        sent = sup.limit_command(RobotCommand(np.array(qd), v, w), state)
        assert np.all(np.isfinite(sent.qd_rad_s))
        assert math.isfinite(sent.base_v_m_s) and math.isfinite(sent.base_omega_rad_s)
        assert np.all(np.abs(sent.qd_rad_s) <= qd_max * (1 + 1e-9))
        assert abs(sent.base_v_m_s) <= v_max * (1 + 1e-9)
        assert abs(sent.base_omega_rad_s) <= w_max * (1 + 1e-9)
        if not verdict.ok:
            assert _is_zero(sent)


def test_invalid_period_is_rejected() -> None:
    """A period that is not a positive finite number is an InvalidInputError."""
    for period in (0.0, -0.002, math.nan, math.inf):
        with pytest.raises(InvalidInputError):
            SafetySupervisor(RobotDescription.named(), SafetyConfig(), period)


def test_operator_stop_is_not_undone_by_the_ramp_down() -> None:
    """The robot was stopped from outside (backend.stop(): it reports zero velocity while the
    last command moved it). A zero command then sends an exact zero (no ramp-down that would set
    it moving again), and a moving command restarts from rest (one acceleration step)."""
    sup = _sup()
    feed = Feed()
    for _ in range(200):
        _, sent = _tick(sup, feed.state(), feed=feed)
    assert np.max(np.abs(sent.qd_rad_s)) > 0.1
    feed.sent = RobotCommand()  # what backend.stop() does to the measured velocities
    _, sent = _tick(sup, feed.state(), RobotCommand.zero(), feed=feed)
    assert _is_zero(sent)
    for _ in range(50):  # cruise again, then stop from outside while still commanding motion
        _, sent = _tick(sup, feed.state(), feed=feed)
    feed.sent = RobotCommand()
    _, sent = _tick(sup, feed.state(), feed=feed)
    step = np.array(SafetyConfig().joint_accel_max_rad_s2) * PERIOD_S
    assert np.all(np.abs(sent.qd_rad_s) <= step * (1 + 1e-9)) and not _is_zero(sent)


def test_reset_never_shortens_the_settling() -> None:
    """reset() (a protective-stop reset) in the middle of the settling time does not resume
    control: the full settling time of valid data is needed from the reset on."""
    sup = _sup(settle_s=0.02)  # 10 ticks
    feed = Feed()
    _tick(sup, feed.state(), feed=feed)
    _tick(sup, feed.state(**_bad_wrench("nan")), feed=feed)
    oks = []
    for k in range(25):
        if k == 5:
            sup.reset()
        oks.append(_tick(sup, feed.state(), feed=feed)[0].ok)
    # Without the reset, the 10th valid tick (index 9) would resume; with it, the 10th valid tick
    # counted from the reset (index 5 + 9).
    assert oks.index(True) == 5 + 9


@pytest.mark.parametrize(
    "override",
    [
        {"wrench_seq": None},
        {"wrench_seq": math.nan},
        {"t_ns": "later"},
        {"q_rad": None},
        {"wrench_sensor": "ten newtons"},
        {"base_twist_base": np.zeros((2, 2))},
    ],
)
def test_garbage_state_is_a_fault_not_an_exception(override: dict[str, object]) -> None:
    """State fields that are not numbers at all (None, NaN sequence numbers, strings, wrong
    shapes) make a 'bad_state' fault with a zero command, never an exception in the loop."""
    sup = _sup()
    feed = Feed()
    for _ in range(20):
        _tick(sup, feed.state(), feed=feed)
    verdict, sent = _tick(sup, feed.state(**override), feed=feed)
    assert not verdict.ok and verdict.fault == "bad_state" and _is_zero(sent)


def test_zero_bias_from_the_last_reading() -> None:
    """last_raw_wrench_sensor is the last valid raw reading (before bias and dead band), so a
    'zero' button can pass it to zero_bias; afterwards that same reading cleans to zero."""
    sup = _sup()
    assert sup.last_raw_wrench_sensor is None
    raw = np.array([4.0, -2.0, 9.0, 0.3, 0.0, -0.1])
    feed = Feed(wrench=raw)
    _tick(sup, feed.state(), feed=feed)
    _tick(sup, feed.state(**_bad_wrench("nan")), feed=feed)  # an invalid one is not kept
    last = sup.last_raw_wrench_sensor
    assert last is not None and np.array_equal(last, raw)
    sup.zero_bias(last)
    assert np.all(sup.check_input(feed.state(), 0).wrench_sensor == 0.0)
