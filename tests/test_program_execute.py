"""`replay --execute`: the waypoint program runs on the simulator within the joint speed and
acceleration and base limits, and ends within 1 mm / 0.01 rad of every waypoint."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from teachapp.cli.main import main
from teachapp.control.params import ControllerParams
from teachapp.kinematics.mobile_manipulator import (
    FRAME_ARM_BASE,
    FRAME_TCP,
    RobotDescription,
    build_arm_model,
)
from teachapp.program.execute import execute_recording, run_waypoints
from teachapp.program.trajectory import DEFAULT_JOINT_ACCEL_RAD_S2
from teachapp.recording.reader import load_recording
from teachapp.recording.records import EventRecord, TickRecord, WaypointRecord
from teachapp.recording.writer import DemoRecorder
from teachapp.robot.backend import RobotCommand, WrappedBackend
from teachapp.robot.sim import SimulatedChimera, start_pose_behind

DESC = RobotDescription.named("chimera-ur10")
MOTIONS = [  # (joint velocities [rad/s], base v [m/s], base ω [rad/s], duration [s]) while teaching
    (np.array([0.3, 0.1, -0.2, 0.1, 0.2, 0.5]), 0.3, 0.2, 1.5),
    (np.array([-0.2, 0.05, 0.1, -0.1, -0.1, -0.8]), -0.2, -0.4, 2.0),
    (np.array([0.1, -0.05, 0.05, 0.2, 0.1, 0.3]), 0.0, 0.6, 1.0),
]


def tcp_arm(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """TCP position and rotation vector in the arm base frame, from pinocchio directly."""
    model = build_arm_model(DESC)
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, float))
    T = data.oMf[model.getFrameId(FRAME_ARM_BASE)].inverse() * data.oMf[model.getFrameId(FRAME_TCP)]
    return np.array(T.translation), np.array(pin.log3(T.rotation))


def _teach(
    path: Path, motions: list[tuple[np.ndarray, float, float, float]] = MOTIONS
) -> list[WaypointRecord]:
    """A 'teaching' recording: the simulator moved by hand-written commands (``motions``), a
    waypoint after each motion (as a worker marks one after settling)."""
    sim = SimulatedChimera(DESC, q0_rad=start_pose_behind(DESC))
    sim.connect()
    waypoints = []
    with DemoRecorder.create(
        path, description=DESC, params=ControllerParams(), fsync=False, blocking=True
    ) as rec:
        for qd, v, w, duration in motions:
            for _ in range(int(duration / sim.period_s)):
                s = sim.read_state()
                rec.log_tick(
                    TickRecord(t_ns=s.t_ns, q_rad=s.q_rad, base_pose_world=s.base_pose_world)
                )
                sim.send_command(RobotCommand(qd, v, w))
            s = sim.read_state()
            p, rv = tcp_arm(s.q_rad)
            wp = WaypointRecord(
                len(waypoints), f"wp{len(waypoints)}", s.t_ns, s.q_rad, p, rv, s.base_pose_world
            )
            rec.log_waypoint(wp)
            waypoints.append(wp)
            for _ in range(50):  # the worker lets go; the robot rests
                s = sim.read_state()
                rec.log_tick(
                    TickRecord(t_ns=s.t_ns, q_rad=s.q_rad, base_pose_world=s.base_pose_world)
                )
                sim.send_command(RobotCommand())
    return waypoints


@pytest.fixture(scope="module")
def taught(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[WaypointRecord]]:
    path = tmp_path_factory.mktemp("teach") / "taught.mcap"
    return path, _teach(path)


@pytest.fixture(scope="module")
def taught_short(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A recording of the first motion only: for the tests of files, not of motion."""
    path = tmp_path_factory.mktemp("teach-short") / "short.mcap"
    _teach(path, MOTIONS[:1])
    return path


def tcp_world(q: np.ndarray, base: np.ndarray) -> np.ndarray:
    """TCP position in the world: the base pose, the mount (anchor, yaw), the arm's TCP."""
    p_arm, _ = tcp_arm(q)
    yaw = DESC.mount.mount_yaw_rad
    p_base = pin.utils.rotate("z", yaw) @ p_arm + np.array(DESC.mount.anchor_base_m)
    return pin.utils.rotate("z", float(base[2])) @ p_base + np.array([base[0], base[1], 0.0])


def _check_arrivals(
    replay_wps: list[WaypointRecord], taught_wps: list[WaypointRecord], base_tol_m: float = 1e-3
) -> None:
    """Every arrival: the TCP within 1 mm of the taught one in the world (the arm target is
    re-based on the base pose reached), the base within ``base_tol_m`` and 0.01 rad."""
    assert len(replay_wps) == len(taught_wps)
    for got, want in zip(replay_wps, taught_wps, strict=True):
        assert np.max(np.abs(got.q_rad - want.q_rad)) < 0.01
        p_got = tcp_world(got.q_rad, got.base_pose_world)
        assert np.linalg.norm(p_got - tcp_world(want.q_rad, want.base_pose_world)) < 1e-3
        assert math.hypot(*(got.base_pose_world[:2] - want.base_pose_world[:2])) < base_tol_m
        assert (
            abs(math.remainder(got.base_pose_world[2] - want.base_pose_world[2], 2 * math.pi))
            < 0.01
        )


def test_execute_reaches_every_waypoint_within_limits(
    taught: tuple[Path, list[WaypointRecord]],
) -> None:
    """The replay recording's waypoints (measured at each arrival) are within 0.01 rad, 1 mm
    (TCP and base) and 0.01 rad (heading) of the taught ones; along the way the applied joint
    speeds stay within the arm's limits, joint accelerations within the planned 1.4 rad/s²
    (finite differences of the applied speeds), base speed within 0.5 m/s and 0.5 rad/s."""
    path, taught_wps = taught
    report = execute_recording(path)
    assert report.recording is not None and report.recording.name == "taught-replay.mcap"
    replay = load_recording(report.recording)
    _check_arrivals(replay.waypoints, taught_wps)
    qd = np.array([t.qd_rad_s for t in replay.ticks])
    assert np.all(np.abs(qd) <= np.array(DESC.arm.qd_max_rad_s))
    dt = (replay.ticks[1].t_ns - replay.ticks[0].t_ns) * 1e-9
    qdd = np.diff(qd, axis=0) / dt
    assert np.max(np.abs(qdd)) <= DEFAULT_JOINT_ACCEL_RAD_S2 * 1.01
    twist = np.array([t.base_twist_base for t in replay.ticks])
    assert np.max(np.abs(twist[:, 0])) <= 0.5 * 1.01 and np.max(np.abs(twist[:, 1])) <= 0.5 * 1.01
    assert replay.metadata["teachapp.user"]["replay_of"] == "taught.mcap"
    assert any(e.kind == "program" for e in replay.events)


class ActuatorGainError(WrappedBackend):
    """The simulator, but every applied velocity is off by a factor (an imperfect actuator)."""

    def __init__(self, inner: SimulatedChimera, gain: float) -> None:
        super().__init__(inner)
        self.gain = gain

    def send_command(self, command: RobotCommand) -> RobotCommand:
        g = self.gain
        return self.inner.send_command(
            RobotCommand(command.qd_rad_s * g, command.base_v_m_s * g, command.base_omega_rad_s * g)
        )


@pytest.mark.parametrize("gain", [0.9, 1.08])
def test_feedback_corrects_actuator_errors(
    taught: tuple[Path, list[WaypointRecord]], gain: float
) -> None:
    """With every velocity applied 10 % short (or 8 % long) and the robot starting off the
    recorded start pose, the position feedback still ends within tolerance at every waypoint:
    the TCP within 1 mm in the world, the base within 1 cm (a unicycle cannot correct a
    sideways error at rest: the arm's re-based target takes it up)."""
    _, taught_wps = taught
    sim = SimulatedChimera(
        DESC, q0_rad=start_pose_behind(DESC) + 0.02, base_pose0_world=np.array([0.05, -0.03, 0.1])
    )
    backend = ActuatorGainError(sim, gain)
    backend.connect()
    arrived: list[WaypointRecord] = []

    class Probe:
        def log_tick(self, tick: TickRecord) -> None:
            pass

        def log_event(self, event: EventRecord) -> None:
            pass

        def log_waypoint(self, wp: WaypointRecord) -> None:
            arrived.append(wp)

    report = run_waypoints(backend, DESC, taught_wps, sink=Probe())
    _check_arrivals(arrived, taught_wps, base_tol_m=0.01)
    assert report.max_tcp_error_m < 1e-3


def test_cli_replay_execute_never_overwrites(taught_short: Path, tmp_path: Path) -> None:
    """`teachapp replay --execute --out X` writes X; again without --force it exits 2 and keeps
    X; with --force it replaces X (and leaves nothing else behind)."""
    path = taught_short
    out = tmp_path / "again.mcap"
    assert main(["replay", str(path), "--execute", "--out", str(out), "--speed-scale", "1"]) == 0
    assert out.exists()
    size = out.stat().st_size
    assert main(["replay", str(path), "--execute", "--out", str(out)]) == 2
    assert out.stat().st_size == size
    out.write_bytes(b"old")
    assert main(["replay", str(path), "--execute", "--out", str(out), "--force"]) == 0
    assert len(load_recording(out).waypoints) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["again.mcap"]
