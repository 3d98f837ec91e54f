"""``teachapp bench safety``: supervisor cost, workspace given back, and the soak run.

Example::

    teachapp bench safety --quick     # smoke: 1 simulated minute of soak (~1 min wall)
    teachapp bench safety             # the full figures: 30 simulated minutes of soak (~8 min)

Prints, never asserts:

1. the soak (:mod:`teachapp.bench.soak`): NaN, protective stops, memory, lost messages;
2. the cost of one ``check_input`` + ``limit_command`` pair per tick (median, p99 over states of
   a real simulated run) against the controller step on the same states (kinematics +
   ``controller_step``), measured in the same run, and the share of the 2 ms period it uses;
3. whether the guards hold: elbow pulls and wrist twists, linear vs barrier, closed form vs
   simulation (:mod:`teachapp.bench.holding`);
4. the EE workspace the paper's inner circle leaves vs the shoulder guard on S
   (:mod:`teachapp.safety.workspace`).
"""

from __future__ import annotations

import time

import numpy as np

from teachapp.robot.backend import RobotCommand, RobotState

SOAK_RSS_BOUND_MB = 20.0
"""What may grow in a leak-free soak [MB]: the recorder's queue (≤ 5000 ticks, ~10 MB) and the
MCAP chunk index kept until the file is finished (~1 kB per chunk, ~5 MB for 30 min)."""


def _percentiles_us(samples_ns: list[int]) -> tuple[float, float]:
    arr = np.array(samples_ns, dtype=float) / 1e3
    return float(np.median(arr)), float(np.percentile(arr, 99))


def _supervisor_cost(n_ticks: int) -> None:
    from teachapp.bench.soak import RandomHand
    from teachapp.control.params import ControllerParams
    from teachapp.control.step import Controller
    from teachapp.kinematics.mobile_manipulator import RobotDescription
    from teachapp.robot.sim import SimulatedChimera
    from teachapp.runtime.loop import ControlLoop
    from teachapp.safety.config import SafetyConfig
    from teachapp.safety.supervisor import SafetySupervisor

    desc = RobotDescription.named()
    sim = SimulatedChimera(desc)
    sim.set_operator(RandomHand(1))
    loop = ControlLoop(
        desc, ControllerParams(), sim, supervisor=SafetySupervisor(desc, SafetyConfig(), 0.002)
    )
    loop.start()
    states: list[RobotState] = []
    for _ in range(n_ticks):  # realistic states: a random hand-guided run
        states.append(sim.read_state())
        loop.tick()
    controller = Controller(desc, ControllerParams())
    commands: list[RobotCommand] = []
    ctrl_ns: list[int] = []
    for s in states:
        t0 = time.perf_counter_ns()
        command, _ = controller.step(s.q_rad, s.wrench_sensor)
        ctrl_ns.append(time.perf_counter_ns() - t0)
        commands.append(command)
    sup = SafetySupervisor(desc, SafetyConfig(), 0.002)
    check_ns: list[int] = []
    limit_ns: list[int] = []
    for s, c in zip(states, commands, strict=True):
        t0 = time.perf_counter_ns()
        sup.check_input(s, s.t_ns)
        t1 = time.perf_counter_ns()
        sup.limit_command(c, s)
        t2 = time.perf_counter_ns()
        check_ns.append(t1 - t0)
        limit_ns.append(t2 - t1)
    both = [a + b for a, b in zip(check_ns, limit_ns, strict=True)]
    c_med, c_p99 = _percentiles_us(ctrl_ns)
    for name, data in (("check_input", check_ns), ("limit_command", limit_ns), ("both", both)):
        med, p99 = _percentiles_us(data)
        print(f"  supervisor {name:<13} median {med:6.1f} µs   p99 {p99:6.1f} µs")
    med, p99 = _percentiles_us(both)
    print(f"  controller step (baseline) median {c_med:6.1f} µs   p99 {c_p99:6.1f} µs")
    print(
        f"  supervisor / controller step: {med / c_med:.2f} (median); "
        f"supervisor share of the 2 ms period: {med / 20.0:.2f} % (median), "
        f"{p99 / 20.0:.2f} % (p99)   [{n_ticks} ticks]"
    )


def _guards(quick: bool) -> None:
    from teachapp.bench import holding
    from teachapp.control.barrier import (
        BARRIER_MIN_FRACTION,
        barrier_equilibrium_distance,
        linear_equilibrium_distance,
    )
    from teachapp.control.params import ControllerParams, GuardProfileName
    from teachapp.safety.config import SafetyConfig

    p = ControllerParams()
    t3, k3 = p.t_elbow_rad, p.k_elbow_n_rad
    band = SafetyConfig().dead_band_force_n
    no_keepout = SafetyConfig(elbow_keepout_rad=0.0, wrist_keepout_rad=0.0)
    seconds = 4.0 if quick else 10.0
    print(
        f"  elbow pull along e_OE, {seconds:g} s, supervisor keep-outs off "
        f"(linear defeat force k3·t3 = {k3 * t3:g} N + {band:g} N dead band; "
        f"barrier d_min = {BARRIER_MIN_FRACTION * t3:.3f} rad):"
    )
    print("    profile   F [N]   closed form |q3|* [rad]   sim final   sim min   protective stop")
    cases: list[tuple[GuardProfileName, float]] = [
        ("linear", f) for f in (20.0, 30.0, 37.0, 39.0, 150.0)
    ]
    cases += [("barrier", f) for f in (39.0, 150.0, 300.0, 500.0)]
    for profile, force in cases:
        res = holding.elbow_pull(profile, force, seconds, no_keepout)
        fn = linear_equilibrium_distance if profile == "linear" else barrier_equilibrium_distance
        expected = fn(force - band, t3, k3)
        stop = res.stop_reason if res.protective_stop else "no"
        print(
            f"    {profile:<8} {force:6.0f}   {expected:23.4f}   {res.final_distance:9.4f}   "
            f"{res.min_distance:7.4f}   {stop}"
        )
    print(
        f"  wrist twist about the joint-5 axis from q5 = −1 rad, {seconds:g} s, wrist keep-out off:"
    )
    print("    profile   T [N·m]   sim min dist [rad]   sim final   protective stop")
    wrist_safety = SafetyConfig(wrist_keepout_rad=0.0)
    wrist_cases: list[tuple[GuardProfileName, float]] = [
        ("linear", 1.0),
        ("linear", 3.0),
        ("linear", 20.0),
        ("barrier", 5.0),
        ("barrier", 20.0),
        ("barrier", 50.0),
    ]
    for profile, torque in wrist_cases:
        res = holding.wrist_twist(profile, torque, seconds, wrist_safety)
        stop = res.stop_reason if res.protective_stop else "no"
        print(
            f"    {profile:<8} {torque:7.0f}   {res.min_distance:18.4f}   "
            f"{res.final_distance:9.4f}   {stop}"
        )
    _shoulder(seconds)
    if quick:
        return
    print(
        "  barrier, 150 N elbow pull, keep-outs off: closest |q3| [rad] vs joint acceleration limit"
    )
    for accel in (5.0, 10.0, 20.0, 40.0, 80.0):
        cfg = no_keepout.model_copy(update={"joint_accel_max_rad_s2": (accel,) * 6})
        res = holding.elbow_pull("barrier", 150.0, 4.0, cfg)
        stop = res.stop_reason if res.protective_stop else "no"
        print(f"    a = {accel:4.0f} rad/s²: min {res.min_distance:.4f}, stop: {stop}")


def _shoulder(seconds: float) -> None:
    from teachapp.bench import holding
    from teachapp.control.barrier import (
        SHOULDER_GAIN_N_M,
        SHOULDER_THRESHOLD_M,
        barrier_equilibrium_distance,
        barrier_profile,
        linear_equilibrium_distance,
    )
    from teachapp.control.guards import linear_profile

    t_s, k_s = SHOULDER_THRESHOLD_M, SHOULDER_GAIN_N_M
    print(
        f"  shoulder push toward axis 1, no inner circle, {seconds:g} s "
        f"(t_S = {t_s} m, k_S = {k_s:g} N/m; linear defeat force {t_s * k_s:g} N):"
    )
    print("    profile   F [N]   closed form |S|* [m]   sim final   sim min")
    cases = (
        ("linear", linear_profile, 30.0),
        ("linear", linear_profile, 100.0),
        ("barrier", barrier_profile, 100.0),
        ("barrier", barrier_profile, 300.0),
    )
    for name, profile, force in cases:
        s_min, s_final = holding.shoulder_push(profile, force, seconds)
        fn = linear_equilibrium_distance if name == "linear" else barrier_equilibrium_distance
        print(
            f"    {name:<8} {force:6.0f}   {fn(force, t_s, k_s):20.4f}   {s_final:9.4f}   "
            f"{s_min:7.4f}"
        )


def _workspace(quick: bool) -> None:
    from teachapp.kinematics.mobile_manipulator import RobotDescription
    from teachapp.safety.workspace import shoulder_workspace

    samples = 100_000 if quick else 400_000
    desc = RobotDescription.named()
    res = shoulder_workspace(desc, samples=samples, r_inner_small_m=(0.0, 0.25, 0.35))
    print(
        f"  workspace (chimera-ur10, one posture branch, {res.samples} samples, "
        f"{res.cell_m * 100:.1f} cm cells): reachable {res.reachable_m3:.2f} m³"
    )
    print(
        f"    inner circle alone (r ≥ {res.r_inner_m} m):          {res.inner_circle_m3:.2f} m³ "
        f"({100 * res.inner_circle_m3 / res.reachable_m3:.0f} %)"
    )
    for ri, vol in res.shoulder_guard_m3.items():
        gain = vol - res.inner_circle_m3
        print(
            f"    shoulder guard |S| ≥ {res.s_min_m} m, r ≥ {ri:.2f} m: {vol:.2f} m³ "
            f"({100 * vol / res.reachable_m3:.0f} %), gives back {gain:+.2f} m³ "
            f"({100 * gain / res.reachable_m3:+.0f} % of reachable)"
        )


def _soak(quick: bool) -> None:
    from teachapp.bench.soak import run_soak

    sim_s = 60.0 if quick else 1800.0
    res = run_soak(sim_s)
    p = res.probe
    print(
        f"  soak: {res.sim_s / 60:.1f} simulated min at 500 Hz in {res.wall_s:.0f} s wall "
        f"({res.sim_s / res.wall_s:.2f}× real time, recorder in blocking mode), "
        f"guard profile {res.guard_profile!r}"
    )
    print(
        f"    unflagged NaN ticks {p.nonfinite_ticks} (flagged, as measured: "
        f"{p.nonfinite_flagged_ticks}), protective stops {p.protective_stops}, "
        f"faults injected {res.faults_injected} (fault ticks {p.fault_ticks}), non-finite "
        f"commands reaching the robot {res.nonfinite_sent}, "
        f"max |q̇| {np.round(p.max_abs_qd, 2).tolist()} rad/s"
    )
    print(
        f"    closest to singularities: |sin q3| {p.min_elbow:.3f}, |sin q5| {p.min_wrist:.3f}, "
        f"|S| {p.min_shoulder_m:.3f} m"
    )
    after_warm = p.ticks - res.warm_ticks
    per_tick = (
        f"{res.rss_growth_mb * 2**20 / after_warm:.0f} B per tick" if after_warm >= 1000 else "n/a"
    )
    print(
        f"    RSS start {res.rss_start_mb:.1f} MB, after {res.warm_ticks / 30_000:g} min "
        f"{res.rss_warm_mb:.1f} MB, "
        f"end {res.rss_end_mb:.1f} MB: growth {res.rss_growth_mb:+.1f} MB "
        f"({per_tick} after the warm-up; bound for a leak-free run: {SOAK_RSS_BOUND_MB:g} MB)"
    )
    rb = res.read_back
    print(
        f"    written ticks {p.ticks} / read back /joint_states {rb.get('/joint_states', 0)}; "
        f"events {p.events} / {rb.get('/teach/events', 0)} ({res.events_missing} missing, "
        f"recorder's own: {res.events_extra}); "
        f"waypoints {p.waypoints} / {rb.get('/teach/waypoints', 0)}; "
        f"file {res.file_mb:.1f} MB; recorder error: {res.recorder_error or 'none'}"
    )
    print(f"    event kinds: {dict(sorted(p.event_kinds.items()))}")


def run(quick: bool) -> None:
    # The soak first: its RSS figure must not be hidden by memory that the larger runs below
    # free back to the allocator (a leak would first refill it).
    print("soak")
    _soak(quick)
    print("supervisor cost per tick")
    _supervisor_cost(2_000 if quick else 20_000)
    print("guards: do they hold?")
    _guards(quick)
    print("shoulder guard workspace")
    _workspace(quick)
