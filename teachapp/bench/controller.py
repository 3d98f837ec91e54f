"""``teachapp bench controller``: the controller step and the simulator's real-time factor.

Example::

    teachapp bench controller
    teachapp bench controller --quick

Prints (never asserts):

- the whole controller step (``Controller.step``: kinematics update, zones, guards, joint rates)
  over random poses and wrenches: median and p99 [µs], against two baselines measured in the
  same run: ``ArmKinematics.update`` alone and one ``np.linalg.solve`` of a 6×6;
- one ControlLoop tick on the simulator (read, step, command, integrate, TickRecord);
- the headless simulator's real-time factor at 500 Hz for the straight-pull scenario, without a
  sink and with recording on (``DemoRecorder``, every tick, into a temporary directory), runs
  interleaved, median of several; with the CPU time of the whole process per simulated tick
  (control and writer threads together: what bounds the factor, ≤ 100 µs for 20×);
- the user's path itself: ``teachapp simulate straight-pull --out X.mcap --timing`` run as a
  subprocess, several times, interleaved with its two baselines measured in the same run: the
  start-up to the first tick (from just before the spawn to the first tick's wall-clock time
  the command prints) against a bare ``python -c "import numpy, pinocchio"`` timed the same way
  (target ≤ 2×), and the command's own per-tick wall time with recording (median, p99) against
  one bare pinocchio FK + Jacobian call (``computeJointJacobians``, ``updateFramePlacements``,
  ``getFrameJacobian``; target ≤ 40×).
"""

from __future__ import annotations

import gc
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from teachapp.control.params import ControllerParams
from teachapp.control.step import Controller
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription
from teachapp.robot.sim import SimulatedChimera, start_pose_behind
from teachapp.runtime.loop import ControlLoop


def _stats_us(samples_ns: list[int]) -> tuple[float, float]:
    a = np.array(samples_ns, dtype=float) * 1e-3
    return float(np.median(a)), float(np.percentile(a, 99))


def _time_calls(
    fn: Callable[..., object],
    args: list[tuple[object, ...]],
    clock: Callable[[], int] = time.perf_counter_ns,
) -> list[int]:
    out = []
    for a in args:
        t0 = clock()
        fn(*a)
        out.append(clock() - t0)
    return out


def bench_step(n: int) -> None:
    """Median/p99 of the whole step vs kinematics alone and one 6×6 solve."""
    desc = RobotDescription.named("chimera-ur10")
    controller = Controller(desc, ControllerParams())
    kin = ArmKinematics(desc)
    rng = np.random.default_rng(1)
    q0 = start_pose_behind(desc)
    poses = [q0 + rng.normal(0.0, 0.3, 6) for _ in range(n)]
    wrenches = [np.concatenate((rng.normal(0, 20, 3), rng.normal(0, 1, 3))) for _ in range(n)]
    jac = kin.update(q0).jac_ee_base.copy()
    rhs = [rng.normal(0, 1, 6) for _ in range(n)]
    for q, w in zip(poses[:200], wrenches[:200], strict=True):  # warm up
        controller.step(q, w)
    gc.disable()
    try:
        step = _time_calls(controller.step, list(zip(poses, wrenches, strict=True)))
        step_cpu = _time_calls(
            controller.step, list(zip(poses, wrenches, strict=True)), time.thread_time_ns
        )
        kin_only = _time_calls(kin.update, [(q,) for q in poses])
        solve = _time_calls(np.linalg.solve, [(jac, b) for b in rhs])
    finally:
        gc.enable()
    s_med, s_p99 = _stats_us(step)
    c_med, c_p99 = _stats_us(step_cpu)
    k_med, k_p99 = _stats_us(kin_only)
    l_med, l_p99 = _stats_us(solve)
    print(f"controller step (kinematics + step), {n} calls:")
    print(f"  whole step           median {s_med:7.1f} µs   p99 {s_p99:7.1f} µs   (wall clock)")
    print(
        f"  whole step, CPU time median {c_med:7.1f} µs   p99 {c_p99:7.1f} µs   "
        "(thread CPU clock: time this thread was preempted does not count)"
    )
    print(f"  baseline kinematics  median {k_med:7.1f} µs   p99 {k_p99:7.1f} µs")
    print(f"  baseline 6x6 solve   median {l_med:7.1f} µs   p99 {l_p99:7.1f} µs")
    print(
        f"  ratio step / kinematics {s_med / k_med:.1f}x; step / solve {s_med / l_med:.1f}x; "
        f"step median = {s_med / 2000.0 * 100:.1f} % of a 2 ms UR e-series cycle"
    )


def _run_pull(record_dir: Path | None, seconds: float) -> tuple[float, float, str, float]:
    """Headless straight-pull for ``seconds`` of simulated time; (sim s, wall s, note, process
    CPU time per simulated tick [µs], all threads, set-up excluded)."""
    from teachapp.scenarios.definitions import SCENARIOS

    desc = RobotDescription.named("chimera-ur10")
    setup = SCENARIOS["straight-pull"].build(desc)
    sim = SimulatedChimera(desc, q0_rad=setup.q0_rad)
    sim.set_operator(setup.operator)
    params = ControllerParams()
    sinks: list[object] = []
    recorder = None
    note = "no sink"
    if record_dir is not None:
        try:
            from teachapp.recording.writer import DemoRecorder
        except ModuleNotFoundError:
            return math.nan, math.nan, "DemoRecorder not available", math.nan
        recorder = DemoRecorder.create(
            record_dir / "bench.mcap", description=desc, params=params, task="bench"
        )
        sinks.append(recorder)
        note = "DemoRecorder, every tick"
    loop = ControlLoop(desc, params, sim, sinks=sinks)  # type: ignore[arg-type]
    loop.start()
    n = round(seconds / sim.period_s)
    cpu0 = time.process_time()
    t0 = time.perf_counter()
    for _ in range(n):
        loop.tick()
    if recorder is not None:
        recorder.close()  # the writer thread's backlog belongs to the cost
    wall = time.perf_counter() - t0
    cpu_us = (time.process_time() - cpu0) / n * 1e6
    loop.close()
    return n * sim.period_s, wall, note, cpu_us


def bench_tick(n: int) -> None:
    """One ControlLoop tick on the simulator, no sink."""
    desc = RobotDescription.named("chimera-ur10")
    from teachapp.scenarios.definitions import SCENARIOS

    setup = SCENARIOS["straight-pull"].build(desc)
    sim = SimulatedChimera(desc, q0_rad=setup.q0_rad)
    sim.set_operator(setup.operator)
    loop = ControlLoop(desc, ControllerParams(), sim)
    loop.start()
    clock = time.perf_counter_ns
    samples = []
    gc.disable()
    try:
        for _ in range(n):
            t0 = clock()
            loop.tick()
            samples.append(clock() - t0)
    finally:
        gc.enable()
    med, p99 = _stats_us(samples)
    print(f"control-loop tick on the simulator (read, step, command, integrate, record), {n}:")
    print(f"  median {med:7.1f} µs   p99 {p99:7.1f} µs")


def _child_env() -> dict[str, str]:
    """The environment of a child ``python``: this teachapp first on its path, and Python's
    bytecode cache allowed as on a user's machine (PYTHONDONTWRITEBYTECODE dropped: without
    the cache every start compiles teachapp's sources again, ≈ 0.2–0.4 s here)."""
    import teachapp

    root = str(Path(teachapp.__file__).resolve().parent.parent)
    path = os.environ.get("PYTHONPATH", "")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, "PYTHONPATH": root + (os.pathsep + path if path else "")}


def _spawn_until(argv: list[str], pattern: str) -> tuple[float, re.Match[str]]:
    """Run ``argv``; (seconds from just before the spawn to the Unix time the child printed,
    the match of ``pattern`` in its stdout; group "unix" is that time)."""
    t_spawn = time.time()
    done = subprocess.run(
        argv, capture_output=True, text=True, env=_child_env(), timeout=600, check=False
    )
    found = re.search(pattern, done.stdout)
    if done.returncode != 0 or found is None:
        raise RuntimeError(f"{' '.join(argv[:4])} …: {done.stderr.strip()[-300:]}")
    return float(found.group("unix")) - t_spawn, found


def _bare_fk_jacobian_ns(n: int) -> list[int]:
    """Each of ``n`` bare pinocchio FK + Jacobian calls (TCP, LOCAL_WORLD_ALIGNED) timed alone."""
    import pinocchio as pin

    kin = ArmKinematics(RobotDescription.named("chimera-ur10"))
    model, data, tcp_id = kin.model, kin.data, kin.tcp_id
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    poses = np.random.default_rng(0).uniform(-np.pi, np.pi, size=(n, 6))

    def bare(q: np.ndarray) -> object:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        return pin.getFrameJacobian(model, data, tcp_id, lwa)

    for q in poses[:200]:
        bare(q)
    gc.disable()
    try:
        return _time_calls(bare, [(q,) for q in poses])
    finally:
        gc.enable()


_LIBRARIES = """\
import gc; gc.disable()
import time, numpy, pinocchio, pydantic, typer, mcap.writer
class _Model(pydantic.BaseModel):
    x: float = 0.0
_Model(); print(repr(time.time()))
"""
"""The floor under the start-up: the libraries ``simulate`` needs before its first tick, imported
as the command does (collector paused), and pydantic's one-off cost of a first model class."""

_TIMING = (
    r"first tick at unix (?P<unix>[0-9.]+) s; tick median (?P<median>[0-9.]+) µs, "
    r"p99 (?P<p99>[0-9.]+) µs"
)


def bench_cli_path(repeats: int, n_bare: int) -> None:
    """The figures of ``teachapp simulate straight-pull`` itself against its baselines."""
    base_s: list[float] = []
    startup_s: list[float] = []
    tick_med: list[float] = []
    tick_p99: list[float] = []
    bare_med: list[float] = []
    bare_p99: list[float] = []
    imports = [sys.executable, "-c", "import time, numpy, pinocchio; print(repr(time.time()))"]
    libraries = [sys.executable, "-c", _LIBRARIES]
    libs_s: list[float] = []
    simulate = [sys.executable, "-m", "teachapp", "simulate", "straight-pull", "--timing"]
    with tempfile.TemporaryDirectory() as tmp:  # warm-up: bytecode cache, file-system cache
        _spawn_until(imports, r"(?P<unix>[0-9.]+)")
        _spawn_until([*simulate, "--out", str(Path(tmp) / "x.mcap")], _TIMING)
    for _ in range(repeats):  # interleaved: baseline, the command, the bare call
        base_s.append(_spawn_until(imports, r"(?P<unix>[0-9.]+)")[0])
        libs_s.append(_spawn_until(libraries, r"(?P<unix>[0-9.]+)")[0])
        with tempfile.TemporaryDirectory() as tmp:
            seconds, found = _spawn_until([*simulate, "--out", str(Path(tmp) / "x.mcap")], _TIMING)
        startup_s.append(seconds)
        tick_med.append(float(found.group("median")))
        tick_p99.append(float(found.group("p99")))
        med, p99 = _stats_us(_bare_fk_jacobian_ns(n_bare))
        bare_med.append(med)
        bare_p99.append(p99)

    def m(values: list[float]) -> float:
        return float(np.median(values))

    def runs(values: list[float], fmt: str) -> str:
        return f"runs {min(values):{fmt}}–{max(values):{fmt}}"

    print(
        f"the user's path: `teachapp simulate straight-pull --out X.mcap --timing` as a "
        f"subprocess, {repeats} run(s) after one warm-up (bytecode cache on, as on a user's "
        "machine), interleaved with its baselines:"
    )
    print(
        f"  start-up to the first tick     median {m(startup_s):6.3f} s   "
        f"({runs(startup_s, '.3f')}; spawn → first tick)"
    )
    print(
        f"  baseline `import numpy, pinocchio` median {m(base_s):6.3f} s   "
        f"({runs(base_s, '.3f')}; spawn → after the imports)"
    )
    print(
        f"  the libraries alone            median {m(libs_s):6.3f} s   "
        f"({runs(libs_s, '.3f')}; spawn → numpy, pinocchio, pydantic, typer, mcap imported, "
        "one model class built)"
    )
    ratio = m(startup_s) / m(base_s)
    verdict = "met" if ratio <= 2 else "NOT met"
    print(
        f"  ratio start-up / imports {ratio:.2f}x (target ≤ 2x: {verdict}); "
        f"the libraries alone {m(libs_s) / m(base_s):.2f}x"
    )
    print(
        f"  tick with recording            median {m(tick_med):6.1f} µs   p99 {m(tick_p99):7.1f} µs"
        f"   (medians of the runs; {runs(tick_med, '.1f')})"
    )
    print(
        f"  baseline bare FK + Jacobian    median {m(bare_med):6.2f} µs   p99 {m(bare_p99):7.2f} µs"
    )
    ratio = m(tick_med) / m(bare_med)
    verdict = "met" if ratio <= 40 else "NOT met"
    print(f"  ratio tick / bare call {ratio:.1f}x (target ≤ 40x: {verdict})")


def run(quick: bool) -> None:
    """Print the controller and simulator figures."""
    load1, _, _ = os.getloadavg()
    print(f"load average (1 min) at start: {load1:.2f} on {os.cpu_count()} cores")
    bench_cli_path(1 if quick else 5, 2_000 if quick else 20_000)
    bench_step(2_000 if quick else 20_000)
    bench_tick(1_000 if quick else 5_000)
    seconds = 2.0 if quick else 10.0
    repeats = 1 if quick else 5
    print(
        f"headless simulation at 500 Hz, straight-pull, {seconds:g} s simulated, "
        f"{repeats} run(s) each, interleaved (wall time incl. closing the file):"
    )
    runs: dict[str, list[tuple[float, float]]] = {}
    for _ in range(repeats):
        for record in (False, True):
            with tempfile.TemporaryDirectory() as tmp:
                sim_s, wall, note, cpu_us = _run_pull(Path(tmp) if record else None, seconds)
            if math.isnan(wall):
                print(f"  recording: {note}")
                continue
            runs.setdefault(note, []).append((sim_s / wall, cpu_us))
    for note, values in runs.items():
        factors = [f for f, _ in values]
        cpus = [c for _, c in values]
        print(
            f"  {note:26s} median {float(np.median(factors)):6.1f}x real time "
            f"(runs {min(factors):.1f}–{max(factors):.1f}x); process CPU per simulated tick "
            f"median {float(np.median(cpus)):5.0f} µs (runs {min(cpus):.0f}–{max(cpus):.0f})"
        )
    print("  (20x real time = 100 µs of wall time per 2 ms tick)")
