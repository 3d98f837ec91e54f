"""``teachapp bench kinematics``: one full kinematics update against the bare pinocchio call.

Example::

    teachapp bench kinematics
    teachapp bench kinematics --quick

Measured in the same run, interleaved call by call over the same random poses (chimera-ur10,
default mount):

- baseline: ``computeJointJacobians`` + ``updateFramePlacements`` + ``getFrameJacobian``
  (TCP, LOCAL_WORLD_ALIGNED) — the bare pinocchio call;
- ``ArmKinematics.update``: the above plus every frame the controller reads and the closed-form
  distances |sin q3|, |sin q5|, S;
- ``ArmKinematics.update_full``: the above plus det J, √det(JJᵀ) and σ_min (an SVD) and the
  nearest singularity — the "full kinematics update" of the issue (target: ≤ 20× the baseline,
  median);
- ``singularity_report``: the slow numpy reference form the CLI uses (for scale).

Each call is timed on its own with ``perf_counter_ns`` (the timer's own cost, printed, is
included in every figure). Prints median, p99 and the ratio of medians; asserts nothing.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription
from teachapp.kinematics.singularity import singularity_report


def _stats_us(samples_ns: list[int]) -> tuple[float, float]:
    arr = np.asarray(samples_ns, dtype=float) / 1e3
    return float(np.median(arr)), float(np.percentile(arr, 99))


def run(quick: bool) -> None:
    """Print median and p99 [µs] of each variant and its ratio to the bare pinocchio call."""
    n = 2_000 if quick else 20_000
    desc = RobotDescription.named("chimera-ur10")
    kin = ArmKinematics(desc)
    model, data = kin.model, kin.data
    tcp_id, lwa = kin.tcp_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    poses = np.random.default_rng(0).uniform(-np.pi, np.pi, size=(n, 6))

    def bare(q: np.ndarray) -> object:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        return pin.getFrameJacobian(model, data, tcp_id, lwa)

    def nothing(q: np.ndarray) -> object:
        return q

    variants: dict[str, Callable[[np.ndarray], object]] = {
        "timer only": nothing,
        "bare pinocchio": bare,
        "ArmKinematics.update": kin.update,
        "ArmKinematics.update_full": kin.update_full,
        "singularity_report (numpy)": lambda q: singularity_report(desc.arm, q),
    }
    times: dict[str, list[int]] = {name: [] for name in variants}
    clock = time.perf_counter_ns
    for q in poses[: min(n, 200)]:  # warm-up
        for f in variants.values():
            f(q)
    print(f"kinematics: {n} random poses of {desc.arm.name}, each call timed alone …", flush=True)
    report_every = max(n // 4, 1)
    for i, q in enumerate(poses):
        for name, f in variants.items():
            if name.startswith("singularity_report") and i % 10:
                continue  # the slow reference: every 10th pose is plenty
            t0 = clock()
            f(q)
            times[name].append(clock() - t0)
        if (i + 1) % report_every == 0:
            print(f"  {i + 1}/{n}", flush=True)
    base_median, _ = _stats_us(times["bare pinocchio"])
    print(f"{'variant':<28}{'median [µs]':>12}{'p99 [µs]':>10}{'× bare':>8}")
    for name, samples in times.items():
        median, p99 = _stats_us(samples)
        print(f"{name:<28}{median:>12.2f}{p99:>10.2f}{median / base_median:>8.1f}")
    full_ratio = _stats_us(times["ArmKinematics.update_full"])[0] / base_median
    verdict = "within" if full_ratio <= 20.0 else "ABOVE"
    print(f"full update / bare call = {full_ratio:.1f}× (target ≤ 20×: {verdict})")
