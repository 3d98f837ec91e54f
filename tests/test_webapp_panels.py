"""The side panel's singularity gauges and live plot show what the ticks say (issue #5).

viser-level: a real ``viser.ViserServer`` (no browser); the gauges and the plot are fed ticks
and read back from viser's own GUI handles, which is what a page is sent.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
import viser

from teachapp.recording.records import TickRecord
from teachapp.webapp.gui import SHOULDER_GAUGE_FULL_M, LivePlot, SingularityGauges
from teachapp.webapp.session import serve_default_params
from teachapp.webapp.snapshot import ViewSink


@pytest.fixture()
def server() -> Iterator[viser.ViserServer]:
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield s
    s.stop()


def _tick(q3_rad: float, q5_rad: float, shoulder_m: float, **flags: bool) -> TickRecord:
    tick = TickRecord(t_ns=0)
    tick.q_rad = np.array([0.0, -1.9, q3_rad, -1.57, q5_rad, 0.0])
    tick.elbow = abs(math.sin(q3_rad))
    tick.wrist = abs(math.sin(q5_rad))
    tick.shoulder_m = shoulder_m
    for name, value in flags.items():
        setattr(tick, name, value)
    return tick


def test_gauges_show_each_distance_and_turn_red_when_a_guard_acts(
    server: viser.ViserServer,
) -> None:
    gauges = SingularityGauges(server.gui)
    params = serve_default_params()
    gauges.update(_tick(1.9, -1.57, 0.4), params)
    (elbow_md, elbow_bar), (wrist_md, wrist_bar), (shoulder_md, shoulder_bar) = (
        gauges.rows[k] for k in ("elbow", "wrist", "shoulder")
    )
    assert elbow_bar.value == pytest.approx(100 * abs(math.sin(1.9)), abs=0.1)
    assert elbow_bar.color == "green" and "|q3| = 1.90 rad" in elbow_md.content
    assert f"|q3| < {params.t_elbow_rad:.2f} rad" in elbow_md.content  # the guard threshold
    assert wrist_bar.value == pytest.approx(100.0) and wrist_bar.color == "green"
    assert shoulder_bar.value == pytest.approx(100 * 0.4 / SHOULDER_GAUGE_FULL_M)
    assert "ACTIVE" not in elbow_md.content + wrist_md.content + shoulder_md.content

    # Near the elbow singularity with its guard acting, the wrist close, the shoulder very close
    # (S < 0: the distance is |S|).
    gauges.update(_tick(0.05, -0.2, -0.02, elbow_guard_active=True), params)
    assert elbow_bar.value == pytest.approx(100 * math.sin(0.05), abs=0.1)
    assert elbow_bar.color == "red" and "**ACTIVE**" in elbow_md.content
    assert wrist_bar.value == pytest.approx(100 * math.sin(0.2), abs=0.1)
    assert wrist_bar.color == "orange" and "ACTIVE" not in wrist_md.content
    assert shoulder_bar.value == pytest.approx(100 * 0.02 / SHOULDER_GAUGE_FULL_M)
    assert shoulder_bar.color == "red" and "|S| = 0.020 m" in shoulder_md.content


def test_gauges_say_when_a_guard_is_off(server: viser.ViserServer) -> None:
    gauges = SingularityGauges(server.gui)
    params = serve_default_params().model_copy(update={"elbow_guard": False})
    gauges.update(_tick(1.0, -1.57, 0.4), params)
    assert "guard (off)" in gauges.rows["elbow"][0].content
    assert "guard (on)" in gauges.rows["wrist"][0].content


def test_live_plot_shows_the_last_seconds_of_force_mode_and_distances(
    server: viser.ViserServer,
) -> None:
    plot = LivePlot(server.gui)
    sink = ViewSink(rate_hz=100.0, window_s=1.0, decimation=1)
    sink.log_tick(TickRecord(t_ns=0))
    plot.update(sink.history())
    assert len(plot.plot.data[0]) == 1  # one sample is no line yet: the plot stays as it was
    for k in range(1, 301):  # 3 s at 100 Hz; the plot keeps the last 1 s
        tick = _tick(1.0 + 0.001 * k, -1.57, 0.3)
        tick.t_ns = k * 10_000_000
        tick.wrench_ext_base = np.array([3.0, 4.0, 0.0, 0.0, 0.0, 0.0])  # |f_ext| = 5 N
        tick.mode = "pull"
        sink.log_tick(tick)
    plot.update(sink.history())
    t_s, f_ext_n, mode, elbow, wrist, shoulder_m = (np.asarray(a) for a in plot.plot.data)
    assert t_s[-1] == pytest.approx(3.0)
    assert t_s[-1] - t_s[0] == pytest.approx(1.0, abs=0.02)
    np.testing.assert_allclose(f_ext_n, 5.0)
    np.testing.assert_allclose(mode, 1.0)  # pull = +1
    np.testing.assert_allclose(elbow[-1], abs(math.sin(1.3)), atol=1e-9)
    np.testing.assert_allclose(wrist, 1.0, atol=1e-6)
    np.testing.assert_allclose(shoulder_m, 0.3)
