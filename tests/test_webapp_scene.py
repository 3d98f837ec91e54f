"""Geometry of the page's scene and the small pieces of the app (no browser)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import viser
from hypothesis import given, settings
from hypothesis import strategies as st
from viser.extras import ViserUrdf
from webapp_helpers import run_serve_until_ready

from teachapp.errors import InvalidInputError
from teachapp.kinematics.mobile_manipulator import (
    FRAME_TCP,
    RobotDescription,
    build_mobile_model,
    q_mobile,
)
from teachapp.recording.records import TickRecord, WaypointRecord
from teachapp.safety.access import AccessToken
from teachapp.webapp.access import ControlGate
from teachapp.webapp.commands import Debounce
from teachapp.webapp.robot_model import view_urdf
from teachapp.webapp.scene import (
    FORCE_SCALE_M_PER_N,
    TORQUE_SCALE_M_PER_NM,
    UrdfPoser,
    arrow_vectors_world,
    circle_segments,
    waypoint_pose_world,
)
from teachapp.webapp.serve import check_host, start_teach_server
from teachapp.webapp.session import serve_params
from teachapp.webapp.snapshot import ViewSink

DESC = RobotDescription()
angles = st.floats(-math.pi, math.pi, allow_nan=False)


@pytest.fixture(scope="module")
def server() -> viser.ViserServer:
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield s
    s.stop()


def test_arrows_rotate_with_the_base_and_keep_their_scale() -> None:
    """A wrench in Σ_B is drawn in Σ_W rotated by the base yaw: 10 N along x_B with the base
    turned by 90° is a 10·scale arrow along +y_W from the TCP; τ_mir is vertical at the base."""
    tick = TickRecord(t_ns=0)
    tick.base_pose_world = np.array([1.0, 2.0, math.pi / 2])
    tick.tcp_position_world_m = np.array([1.5, 2.5, 1.0])
    tick.wrench_ext_base = np.array([10.0, 0.0, 0.0, 0.0, 0.0, 2.0])
    tick.tau_mir_nm = 3.0
    arrows = arrow_vectors_world(tick)
    start, end = arrows["operator_force"]
    np.testing.assert_allclose(start, tick.tcp_position_world_m)
    np.testing.assert_allclose(end - start, [0.0, 10 * FORCE_SCALE_M_PER_N, 0.0], atol=1e-12)
    s, e = arrows["operator_torque"]
    np.testing.assert_allclose(e - s, [0.0, 0.0, 2 * TORQUE_SCALE_M_PER_NM], atol=1e-12)
    s, e = arrows["base_torque"]
    np.testing.assert_allclose(s[:2], [1.0, 2.0])
    np.testing.assert_allclose(e - s, [0.0, 0.0, 3 * TORQUE_SCALE_M_PER_NM], atol=1e-12)


def test_circle_is_closed_and_of_constant_radius() -> None:
    """The zone circle's segments chain end to start, every vertex at the radius."""
    seg = circle_segments(0.8, n=64)
    np.testing.assert_allclose(np.linalg.norm(seg[:, :, :2], axis=2), 0.8)
    np.testing.assert_allclose(seg[1:, 0], seg[:-1, 1])
    np.testing.assert_allclose(seg[0, 0], seg[-1, 1], atol=1e-12)


@settings(max_examples=15, deadline=None)
@given(q=st.lists(angles, min_size=6, max_size=6), x=st.floats(-3, 3), th=angles)
def test_waypoint_pose_is_mobile_model_tcp(q: list[float], x: float, th: float) -> None:
    """The waypoint's frame in the scene (TCP pose in Σ_M + base pose) is the TCP frame of the
    planar-base pinocchio model at (base pose, q)."""
    model = build_mobile_model(DESC)
    data = model.createData()
    base = np.array([x, -0.5 * x, th])
    pin.framesForwardKinematics(model, data, q_mobile(base, np.array(q)))
    T_w_tcp = data.oMf[model.getFrameId(FRAME_TCP)]
    T_w_m = data.oMf[model.getFrameId("arm_base")]
    T_m_tcp = T_w_m.inverse() * T_w_tcp
    wp = WaypointRecord(
        index=0,
        label="",
        t_ns=0,
        q_rad=np.array(q),
        tcp_position_arm_m=T_m_tcp.translation,
        tcp_rotvec_arm_rad=pin.log3(T_m_tcp.rotation),
        base_pose_world=base,
    )
    position, wxyz = waypoint_pose_world(DESC, wp)
    np.testing.assert_allclose(position, T_w_tcp.translation, atol=1e-9)
    R = pin.Quaternion(*wxyz).toRotationMatrix()  # (w, x, y, z) constructor order
    np.testing.assert_allclose(R, T_w_tcp.rotation, atol=1e-9)


@settings(max_examples=10, deadline=None)
@given(q=st.lists(angles, min_size=6, max_size=6))
def test_fast_urdf_poser_matches_yourdfpy(server: viser.ViserServer, q: list[float]) -> None:
    """The poser's joint frames equal those of ViserUrdf.update_cfg (yourdfpy's kinematics)."""
    if not hasattr(test_fast_urdf_poser_matches_yourdfpy, "views"):
        fast = ViserUrdf(server, view_urdf(DESC), root_node_name="/fast")
        ref = ViserUrdf(server, view_urdf(DESC), root_node_name="/ref")
        test_fast_urdf_poser_matches_yourdfpy.views = (fast, ref)  # type: ignore[attr-defined]
    fast, ref = test_fast_urdf_poser_matches_yourdfpy.views  # type: ignore[attr-defined]
    poser = UrdfPoser(fast, tuple(DESC.arm.joint_names))
    assert poser._fast
    poser.update(np.array(q))
    ref.update_cfg(np.array(q))
    for a, b in zip(fast._joint_frames, ref._joint_frames, strict=True):
        # Two computation paths (ours, yourdfpy's): quaternions agree to rounding, which
        # reaches ~1.4e-9 for some angles; q and −q are the same rotation.
        same = min(np.abs(a.wxyz - b.wxyz).max(), np.abs(a.wxyz + b.wxyz).max())
        assert same < 1e-8
        np.testing.assert_allclose(a.position, b.position, atol=1e-9)


def test_debounce_turns_key_repeats_into_one_press() -> None:
    """Repeats 30 ms apart count once; a press after a quiet window counts again."""
    now = [0.0]
    d = Debounce(0.3, clock=lambda: now[0])
    accepted = []
    for t in (0.0, 0.03, 0.06, 0.09, 0.12, 0.5, 0.53, 1.2):
        now[0] = t
        accepted.append(d.accept("w"))
    assert accepted == [True, False, False, False, False, True, False, True]
    now[0] = 1.21
    assert d.accept("r")  # keys are independent


def test_control_gate_one_holder_token_checked() -> None:
    """Only the token takes control; only the holder can release it."""
    gate = ControlGate(AccessToken("abc"))
    assert not gate.take(1, "abd") and gate.holder is None
    assert gate.take(1, " abc ") and gate.holds(1)
    assert not gate.release(2) and gate.holds(1)
    assert gate.take(2, "abc") and gate.holds(2) and not gate.holds(1)
    assert gate.release(2) and gate.holder is None


def test_bind_address_policy() -> None:
    """Loopback binds silently; another address needs allow_remote and then warns."""
    assert check_host("127.0.0.1", allow_remote=False) is None
    assert check_host("localhost", allow_remote=False) is None
    assert check_host("::1", allow_remote=False) is None
    with pytest.raises(InvalidInputError, match="allow-remote"):
        check_host("0.0.0.0", allow_remote=False)
    warning = check_host("0.0.0.0", allow_remote=True)
    assert warning is not None and "0.0.0.0" in warning


def test_view_sink_history_is_chronological_after_wrap() -> None:
    """The plot history keeps the last window of decimated ticks, oldest first."""
    sink = ViewSink(rate_hz=100.0, window_s=0.5, decimation=2)  # 25 samples
    for k in range(1, 201):
        tick = TickRecord(t_ns=k * 10_000_000)
        tick.wrench_ext_base = np.array([3.0, 4.0, 0.0, 0.0, 0.0, 0.0])
        tick.mode = "pull" if k % 4 else "push"
        sink.log_tick(tick)
    h = sink.history()
    assert len(h.t_s) == 25
    assert np.all(np.diff(h.t_s) > 0)
    assert h.t_s[-1] == pytest.approx(2.0)
    np.testing.assert_allclose(h.f_ext_n, 5.0)
    assert sink.latest is not None and sink.latest.t_ns == 200 * 10_000_000


def test_cli_serve_refuses_remote_bind_and_has_example() -> None:
    """`teachapp serve --host 0.0.0.0` fails with exit code 2 and one line; --help shows an
    example."""
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "teachapp", "serve", "--host", "0.0.0.0", "--port", "0"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1 and "--allow-remote" in out.stderr
    out = subprocess.run(
        [sys.executable, "-m", "teachapp", "serve", "--help"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0 and "Example: teachapp serve" in out.stdout


def test_cli_serve_prints_url_and_token_and_stops_on_ctrl_c(tmp_path: Path) -> None:
    """`teachapp serve` prints one loopback URL, which answers HTTP and carries the control
    token it prints (the one-click link), the guard profile in use (barrier by default) and the bias
    removed by the tare at start; Ctrl-C (SIGINT) stops it cleanly (exit code 0)."""
    import urllib.parse

    text = run_serve_until_ready(["--port", "0", "--recordings", str(tmp_path)], check_url=True)
    assert len([w for w in text.split() if w.startswith("http://")]) == 1
    (link_line,) = [line for line in text.splitlines() if line.startswith("teachapp: open ")]
    url = link_line.split()[2]
    (token,) = urllib.parse.parse_qs(urllib.parse.urlsplit(url).query)["token"]
    assert f"control token: {token} " in text
    assert "guard profile 'barrier'" in text
    assert "force-torque sensor tared: removed f = (" in text and "N·m" in text


def test_cli_serve_respects_guard_profile_of_params_file(tmp_path: Path) -> None:
    """A --params file that sets guard_profile = "linear" is respected (and said so);
    --no-zero-bias skips the tare."""
    params = tmp_path / "p.toml"
    params.write_text('guard_profile = "linear"\nk_pull_n_m = 150.0\n', encoding="utf-8")
    args = ["--port", "0", "--recordings", str(tmp_path), "--params", str(params)]
    text = run_serve_until_ready([*args, "--no-zero-bias"], check_url=False)
    assert "guard profile 'linear' (set in" in text
    assert "not tared (--no-zero-bias)" in text


def test_serve_guard_profile_barrier_unless_file_sets_it(tmp_path: Path) -> None:
    """serve's parameters: barrier guards with no file and with a file that does not name
    guard_profile (its other values kept); a file's guard_profile is respected."""
    params, source = serve_params(None)
    assert (params.guard_profile, source) == ("barrier", "default")
    partial = tmp_path / "partial.toml"
    partial.write_text("k_pull_n_m = 200.0\n", encoding="utf-8")
    params, source = serve_params(partial)
    assert (params.guard_profile, source, params.k_pull_n_m) == ("barrier", "default", 200.0)
    for profile in ("linear", "barrier"):
        explicit = tmp_path / f"{profile}.toml"
        explicit.write_text(f'[controller]\nguard_profile = "{profile}"\n', encoding="utf-8")
        params, source = serve_params(explicit)
        assert (params.guard_profile, source) == (profile, "file")
        assert params.shoulder_guard  # not named in the file: serve's default (on)


def test_serve_shoulder_guard_on_unless_file_turns_it_off(tmp_path: Path) -> None:
    """serve guards the shoulder by default; a file that sets shoulder_guard is respected."""
    assert serve_params(None)[0].shoulder_guard
    off = tmp_path / "off.toml"
    off.write_text("shoulder_guard = false\n", encoding="utf-8")
    params, _ = serve_params(off)
    assert not params.shoulder_guard and params.guard_profile == "barrier"


def test_teach_server_runs_barrier_guards_by_default(tmp_path: Path) -> None:
    """The controller of a teach server started without parameters runs the barrier guards,
    and the page's "Table 1 defaults" keep that profile."""
    ts = start_teach_server(port=0, recordings_dir=tmp_path, token=False)
    try:
        assert ts.session.params.guard_profile == "barrier"
        assert ts.app.params_panel.defaults.guard_profile == "barrier"
        assert ts.app.params_panel.values()["guard_profile"] == "barrier"
    finally:
        ts.close()
