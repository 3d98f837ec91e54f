"""The control loop in its own process (:mod:`teachapp.runtime.process`): what happens when either
side breaks, and that calls, errors and the robot's behaviour cross the process boundary intact.

The "server" of the failure tests is a real second Python process (a small script below) that
holds a :class:`TeachSession`: it is killed or frozen (SIGKILL, SIGSTOP) as a crash or a hang
would, and the recording the control process wrote is the evidence.
"""

from __future__ import annotations

import functools
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from teachapp.errors import RecordingError, RobotError, SafetyFault
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.reader import load_recording
from teachapp.robot.sim import SimConfig, SimulatedChimera
from teachapp.runtime.control_protocol import StartRecording, Waypoints, ZeroBias
from teachapp.webapp.session import TeachSession, serve_default_params

SERVER_SCRIPT = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    import numpy as np
    from teachapp.kinematics.mobile_manipulator import RobotDescription
    from teachapp.webapp.session import TeachSession, serve_default_params

    if __name__ == "__main__":
        session = TeachSession(RobotDescription(), serve_default_params(),
                               recordings_dir=Path(sys.argv[1]))
        session.start()
        session.start_recording("crash-test")
        while session.view.latest is None:
            time.sleep(0.01)
        tick = session.view.latest
        session.mark_waypoint("first")
        # The hand pulls 5 cm sideways: the robot moves while it holds.
        p = np.array(tick.tcp_position_world_m) + np.array([0.0, 0.05, 0.0])
        session.set_hand_target(p, np.array(tick.tcp_quat_world_xyzw))
        time.sleep(0.3)
        session.mark_waypoint("second")
        print("READY", session.process.pid, flush=True)
        sys.stdin.readline()            # the test freezes or kills us meanwhile
        print("DONE", session.close(), flush=True)
    """
)


def start_server(tmp_path: Path) -> tuple[subprocess.Popen[str], int]:
    script = tmp_path / "server.py"
    script.write_text(SERVER_SCRIPT)
    proc = subprocess.Popen(
        [sys.executable, str(script), str(tmp_path)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline().split()
    assert line and line[0] == "READY", f"server did not start: {line}"
    return proc, int(line[1])


def wait_gone(pid: int, timeout_s: float = 20.0) -> None:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    raise AssertionError(f"the control process {pid} is still running")


def test_server_killed_recording_is_finished(tmp_path: Path) -> None:
    """The web server dies (SIGKILL: no clean-up of its own): the control process sees the pipe
    close, finishes the recording as a complete ``.mcap`` (no ``.part``) with both waypoints and
    every tick up to the end, and exits."""
    proc, control_pid = start_server(tmp_path)
    proc.kill()
    proc.wait(10)
    wait_gone(control_pid)
    assert not list(tmp_path.glob("*.part"))
    rec = load_recording(tmp_path / "crash-test.mcap")
    assert [w.label for w in rec.waypoints] == ["first", "second"]
    assert len(rec.ticks) >= 0.3 * 500 * 0.9  # ≥ the 0.3 s of pulling at 500 Hz
    t_ns = np.array([t.t_ns for t in rec.ticks])
    assert np.all(np.diff(t_ns) > 0)


def test_server_frozen_hand_released_and_robot_halted(tmp_path: Path) -> None:
    """The web server hangs (SIGSTOP, 1.5 s) while the hand pulls: after the watchdog's silence
    the control process lets go and halts (an ``operator_lost`` event); the recording goes on, and
    from then on the measured force is zero and the base and joints come to rest."""
    proc, _ = start_server(tmp_path)
    os.kill(proc.pid, signal.SIGSTOP)
    time.sleep(1.5)
    os.kill(proc.pid, signal.SIGCONT)
    out, _ = proc.communicate("\n", timeout=20)
    assert "DONE" in out
    rec = load_recording(tmp_path / "crash-test.mcap")
    lost = [e for e in rec.events if e.kind == "operator_lost"]
    assert len(lost) == 1, [e.kind for e in rec.events]
    assert any(e.kind == "halt" and "halted" in e.text for e in rec.events)
    after = [t for t in rec.ticks if t.t_ns > lost[0].t_ns + 50_000_000]  # 50 ms later
    assert len(after) > 100
    before = [t for t in rec.ticks if t.t_ns < lost[0].t_ns]
    assert max(float(np.linalg.norm(t.wrench_ext_base[:3])) for t in before) > 1.0
    for t in after:
        assert float(np.linalg.norm(t.wrench_ext_base[:3])) < 1e-6
        assert float(np.max(np.abs(t.qd_rad_s))) < 1e-6
        assert float(np.max(np.abs(t.base_twist_base))) < 1e-6


def test_control_process_killed_calls_fail_and_part_file_remains(tmp_path: Path) -> None:
    """The control process dies (SIGKILL): calls raise :class:`RobotError` instead of hanging,
    :attr:`TeachSession.error` says it ended and by which signal, closing does not raise, and
    the recording it was writing stays as ``.part`` with the data of before the crash
    (``teachapp recover``)."""
    from teachapp.recording.recover import recover

    session = TeachSession(RobotDescription(), serve_default_params(), recordings_dir=tmp_path)
    session.start()
    try:
        path = session.start_recording("killed")
        session.mark_waypoint("kept")
        time.sleep(1.2)  # the writer flushes every 0.5 s
        os.kill(session.process.pid, signal.SIGKILL)
        wait_gone(session.process.pid)
        t_end = time.monotonic() + 30.0
        while session.error is None and time.monotonic() < t_end:
            time.sleep(0.01)
        assert session.error == "the control process ended (killed by SIGKILL)"
        with pytest.raises(RobotError):
            session.mark_waypoint("lost")
    finally:
        assert session.close() is None
    part = path.with_name(path.name + ".part")
    assert part.exists() and not path.exists()
    recovered = recover(part)
    rec = load_recording(recovered)
    assert [w.label for w in rec.waypoints] == ["kept"]


def test_errors_cross_the_boundary(tmp_path: Path) -> None:
    """A command's own exception reaches the caller with its type and message: a second
    recording (RecordingError) and zeroing with the hand on the tool (SafetyFault); what is not
    a command is refused by name (RobotError) and the process goes on answering."""
    session = TeachSession(RobotDescription(), serve_default_params(), recordings_dir=tmp_path)
    session.start()
    try:
        session.start_recording("one")
        with pytest.raises(RecordingError, match="already recording"):
            session.process.call(StartRecording(tmp_path / "two.mcap", "", ""))
        tick = wait_tick(session)
        session.set_hand_target(np.array(tick.tcp_position_world_m), None)
        with pytest.raises(SafetyFault, match="release the hand"):
            session.process.call(ZeroBias())
        with pytest.raises(RobotError, match="unknown control command 'self_destruct'"):
            session.process.call("self_destruct")  # type: ignore[arg-type]
        assert session.process.call(Waypoints()) == []  # and the process still answers
    finally:
        session.close()
    assert (tmp_path / "one.mcap").exists()


def wait_tick(session: TeachSession) -> Any:
    t_end = time.monotonic() + 10.0
    while session.view.latest is None:
        assert time.monotonic() < t_end, "no tick reached the view"
        time.sleep(0.01)
    return session.view.latest


def test_backend_built_in_the_control_process(tmp_path: Path) -> None:
    """``backend_factory`` is called in the control process: a simulator whose sensor has a bias
    shows it in the ticks that come back (the controller sees |b_f| minus the dead band)."""
    from teachapp.safety.config import SafetyConfig

    bias = (0.0, 0.0, 8.0, 0.0, 0.0, 0.0)  # [N, N·m]
    factory = functools.partial(SimulatedChimera, config=SimConfig(sensor_bias_sensor=bias))
    session = TeachSession(
        RobotDescription(), serve_default_params(), recordings_dir=tmp_path, backend_factory=factory
    )
    session.start()
    try:
        tick = session.last_tick()
        while tick is None:
            tick = session.last_tick()
        expected = 8.0 - SafetyConfig().dead_band_force_n
        assert float(np.linalg.norm(tick.wrench_ext_base[:3])) == pytest.approx(expected, abs=1e-6)
    finally:
        session.close()


def failing_factory(desc: RobotDescription) -> Any:
    raise RobotError("no robot answers at 192.0.2.10 (check the cable)")


def test_backend_failure_is_reported_at_start(tmp_path: Path) -> None:
    """A backend that cannot be built: :meth:`TeachSession.start` raises RobotError with the
    backend's own message, and no process is left behind."""
    session = TeachSession(
        RobotDescription(),
        serve_default_params(),
        recordings_dir=tmp_path,
        backend_factory=failing_factory,
    )
    with pytest.raises(RobotError, match="no robot answers"):
        session.start()
    assert not session.process.alive


def test_serve_exits_with_a_clear_line_when_control_dies(tmp_path: Path) -> None:
    """`teachapp serve` whose control process is killed does not go on serving a frozen robot:
    it exits with code 2 and one line that says control stopped, and no traceback."""
    import psutil

    cmd = [sys.executable, "-m", "teachapp", "serve", "--port", "0", "--recordings", str(tmp_path)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            if "Ctrl-C" in line:
                break
        me = psutil.Process(proc.pid)
        # The control process is forked by multiprocessing's fork server, a child of serve.
        control = [c for c in me.children(recursive=True) if c.ppid() != proc.pid]
        assert len(control) == 1, control
        control[0].kill()
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 2
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "control stopped" in lines[0], err
    assert "the control process ended (killed by SIGKILL)" in lines[0], err
    assert "Traceback" not in err
