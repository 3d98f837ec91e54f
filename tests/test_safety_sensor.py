"""Sensor validation (teachapp.safety.sensor): range and NaN checks, stale counting, dead band.

Oracles: the configured range per axis, vector norms (the dead band shrinks |f| by exactly the
band), parallelism, and counting ticks by hand.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from teachapp.safety.config import SafetyConfig
from teachapp.safety.sensor import BiasCompensator, ChangeWatch, apply_dead_band, wrench_fault

vec3 = st.lists(st.floats(-100.0, 100.0), min_size=3, max_size=3)


@settings(max_examples=200)
@given(f=vec3, tau=vec3, band_f=st.floats(0.0, 20.0), band_t=st.floats(0.0, 2.0))
def test_dead_band_shrinks_the_norm_and_keeps_the_direction(
    f: list[float], tau: list[float], band_f: float, band_t: float
) -> None:
    """|out_f| = max(0, |f| − δ_f) and out_f ∥ f (same sense); likewise for the torque."""
    w = np.array(f + tau)
    out = apply_dead_band(w.copy(), band_f, band_t, np.empty(6))
    for sl, band in ((slice(0, 3), band_f), (slice(3, 6), band_t)):
        x, y = w[sl], out[sl]
        nx = float(np.linalg.norm(x))
        assert math.isclose(float(np.linalg.norm(y)), max(0.0, nx - band), abs_tol=1e-9)
        assert float(np.linalg.norm(np.cross(x, y))) <= 1e-9 * max(1.0, nx * nx)
        assert float(x @ y) >= -1e-12


def test_dead_band_is_continuous_at_its_edge() -> None:
    """Just above the band the output is just above zero: no step the operator would feel."""
    band = SafetyConfig().dead_band_force_n
    e = np.array([0.6, 0.0, 0.8])
    for eps in (1e-3, 1e-6):
        w = np.concatenate((e * (band + eps), np.zeros(3)))
        out = apply_dead_band(w, band, 0.2, np.empty(6))
        assert 0.0 < np.linalg.norm(out[:3]) <= eps * (1 + 1e-6)


@settings(max_examples=200)
@given(w=st.lists(st.floats(-600.0, 600.0), min_size=6, max_size=6))
def test_wrench_range_is_per_axis(w: list[float]) -> None:
    """Fault 'wrench_range' exactly when some |f_i| > 500 N or some |τ_i| > 50 N·m."""
    beyond = any(abs(x) > 500.0 for x in w[:3]) or any(abs(x) > 50.0 for x in w[3:])
    assert (wrench_fault(np.array(w), 500.0, 50.0) == "wrench_range") == beyond
    assert wrench_fault(np.array(w), 500.0, 50.0) in ("", "wrench_range")


@given(index=st.integers(0, 5), bad=st.sampled_from([math.nan, math.inf, -math.inf]))
def test_any_nonfinite_component_is_nan_wrench(index: int, bad: float) -> None:
    """A NaN or ±inf in any of the six components is 'nan_wrench' (not a range fault)."""
    w = np.ones(6)
    w[index] = bad
    assert wrench_fault(w, 500.0, 50.0) == "nan_wrench"


def test_malformed_wrench_is_bad_state() -> None:
    """Wrong shape or non-real values are 'bad_state', never an exception."""
    for w in (np.zeros(5), np.zeros((2, 3)), np.array([1j, 0, 0, 0, 0, 0]), [0.0] * 6):
        assert wrench_fault(w, 500.0, 50.0) == "bad_state"  # type: ignore[arg-type]


@given(pattern=st.lists(st.booleans(), min_size=1, max_size=60), limit=st.integers(1, 6))
def test_change_watch_counts_consecutive_repeats(pattern: list[bool], limit: int) -> None:
    """update() is True exactly when the value has repeated more than `limit` ticks in a row
    (counted here by hand)."""
    watch = ChangeWatch(limit)
    value, repeats = 0, 0
    watch.update(value)
    for fresh in pattern:
        if fresh:
            value += 1
            repeats = 0
        else:
            repeats += 1
        assert watch.update(value) == (repeats > limit)


def test_clock_watch_treats_backwards_as_not_advancing() -> None:
    """With monotonic=True a clock that goes back counts as frozen; moving forward clears it."""
    watch = ChangeWatch(1, monotonic=True)
    assert [watch.update(t) for t in (10, 9, 8, 11)] == [False, False, True, False]


def test_bias_compensator_subtracts_then_applies_the_band() -> None:
    """clean(b + x) = dead_band(x) once b is the bias; clear() restores raw readings."""
    comp = BiasCompensator(2.0, 0.2)
    b = np.array([5.0, -1.0, 2.0, 0.1, 0.2, -0.3])
    comp.set(b)
    x = np.array([0.0, 0.0, 10.0, 1.0, 0.0, 0.0])
    assert np.allclose(comp.clean(b + x, np.empty(6)), [0, 0, 8.0, 0.8, 0, 0])
    comp.clear()
    assert np.allclose(comp.clean(x, np.empty(6)), [0, 0, 8.0, 0.8, 0, 0])
