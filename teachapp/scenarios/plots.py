"""The signals of the paper's Figures 5–8 and 10, drawn from a recording (matplotlib, PNG).

Usage::

    from teachapp.scenarios.plots import plot_recording
    paths = plot_recording(Path("pull.mcap"), Path("plots"))   # reads via load_recording

Three figures per recording, each with the mode changes (green), guard events (dashed grey)
and protective stops (red) marked as vertical lines, as the paper marks its mode switches:

- ``STEM_zones.png`` (Fig. 5–7): (a) |f_ext|, |f̃_s|, F_mir [N] and τ_mir [N·m];
  (b) base ẋ [m/s], θ̇ [rad/s] and r with r_i, r_o [m].
- ``STEM_elbow.png`` (Fig. 8): |f_ext|, |f̃_q3| [N], |τ_ext|, |τ̃_q3| [N·m];
  q3 with t3 and the singular position 0, and q̇3 (measured, and commanded dotted).
- ``STEM_wrist.png`` (Fig. 10): |f_ext|, |f̃_q5| [N], |τ_ext|, |τ̃_q5| [N·m];
  q5 with its threshold and the singular position, and q̇4, q̇5, q̇6.

Thresholds come from the controller parameters stored in the recording (Table 1 if absent).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from teachapp.control.params import ControllerParams, zone_radii_m
from teachapp.errors import InvalidInputError, RecordingError
from teachapp.recording.records import EventRecord, TickRecord

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

Array = NDArray[np.float64]


@dataclass
class Signals:
    """The recorded signals as arrays over time."""

    t_s: Array
    f_ext_n: Array
    tau_ext_nm: Array
    f_spring_n: Array
    f_elbow_n: Array
    tau_elbow_nm: Array
    f_wrist_n: Array
    tau_wrist_nm: Array
    f_mir_n: Array
    tau_mir_nm: Array
    base_v_m_s: Array
    base_omega_rad_s: Array
    r_m: Array
    q_rad: Array
    qd_rad_s: Array
    qd_cmd_rad_s: Array

    @staticmethod
    def from_ticks(ticks: list[TickRecord]) -> Signals:
        if not ticks:
            raise RecordingError("the recording holds no control ticks to plot")

        def stack(name: str) -> Array:
            return np.array([getattr(t, name) for t in ticks], dtype=float)

        ext = stack("wrench_ext_base")
        spring = stack("wrench_spring_base")
        elbow = stack("wrench_elbow_base")
        wrist = stack("wrench_wrist_base")
        twist = stack("base_twist_base")
        t0 = ticks[0].t_ns

        def norm3(a: Array) -> Array:
            return np.asarray(np.linalg.norm(a, axis=1), dtype=float)

        return Signals(
            t_s=np.array([(t.t_ns - t0) * 1e-9 for t in ticks]),
            f_ext_n=norm3(ext[:, :3]),
            tau_ext_nm=norm3(ext[:, 3:]),
            f_spring_n=norm3(spring[:, :3]),
            f_elbow_n=norm3(elbow[:, :3]),
            tau_elbow_nm=norm3(elbow[:, 3:]),
            f_wrist_n=norm3(wrist[:, :3]),
            tau_wrist_nm=norm3(wrist[:, 3:]),
            f_mir_n=stack("f_mir_n"),
            tau_mir_nm=stack("tau_mir_nm"),
            base_v_m_s=twist[:, 0],
            base_omega_rad_s=twist[:, 1],
            r_m=stack("r_m"),
            q_rad=stack("q_rad"),
            qd_rad_s=stack("qd_rad_s"),
            qd_cmd_rad_s=stack("qd_cmd_rad_s"),
        )


def _param(params: dict[str, object], name: str) -> float:
    """A number of the recorded parameters; the :class:`ControllerParams` default without it."""
    default = float(ControllerParams.model_fields[name].default)
    value = params.get(name, default)
    return float(value) if isinstance(value, int | float) else default


def _mark_events(axes: list[Axes], events: list[EventRecord], t0_ns: int) -> None:
    styles: dict[str, tuple[str, str, float]] = {  # color, line style, width
        "mode": ("tab:green", "-", 1.2),
        "guard": ("0.5", "--", 0.8),
        "protective_stop": ("tab:red", "-", 1.5),
    }
    for event in events:
        style = styles.get(event.kind)
        if style is None or (event.kind == "mode" and "start" in event.text):
            continue
        t = (event.t_ns - t0_ns) * 1e-9
        color, linestyle, width = style
        for ax in axes:
            ax.axvline(t, color=color, linestyle=linestyle, linewidth=width)


def plot_recording(path: Path, out_dir: Path) -> list[Path]:
    """Draw the three figures of one recording into ``out_dir``; returns the PNG paths."""
    from teachapp.recording.reader import load_recording

    recording = load_recording(Path(path))
    return plot_loaded(
        recording.ticks, recording.events, recording.params_dict(), out_dir, Path(path).stem
    )


def plot_loaded(
    ticks: list[TickRecord],
    events: list[EventRecord],
    params: dict[str, object],
    out_dir: Path,
    stem: str,
    title: str | None = None,
) -> list[Path]:
    """Draw the three figures from decoded ticks/events (see :func:`plot_recording`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidInputError(f"cannot create the output directory {out_dir}: {exc}") from exc
    sig = Signals.from_ticks(ticks)
    t0_ns = ticks[0].t_ns
    title = title or stem
    r_i, r_o = zone_radii_m(params)
    t3 = _param(params, "t_elbow_rad")
    t5_lo = _param(params, "t_wrist_lo_rad")
    t5_hi = _param(params, "t_wrist_hi_rad")
    written: list[Path] = []

    # Fig. 5-7: forces and base motion.
    fig, (ax_a, ax_b) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax_a.plot(sig.t_s, sig.f_spring_n, color="black", label="|f̃_s| [N]")
    ax_a.plot(sig.t_s, sig.f_ext_n, color="tab:blue", label="|f_ext| [N]")
    ax_a.plot(sig.t_s, sig.f_mir_n, color="tab:red", label="F_mir [N]")
    ax_a.set_ylabel("force [N]")
    ax_a2 = ax_a.twinx()
    ax_a2.plot(sig.t_s, sig.tau_mir_nm, color="tab:pink", label="τ_mir [N·m]")
    ax_a2.set_ylabel("τ_mir [N·m]")
    _legend(ax_a, ax_a2)
    ax_a.set_title(f"{title}: (a) forces")
    ax_b.plot(sig.t_s, sig.base_v_m_s, color="tab:red", label="ẋ [m/s]")
    ax_b.plot(sig.t_s, sig.base_omega_rad_s, color="tab:pink", label="θ̇ [rad/s]")
    ax_b.set_ylabel("base velocity")
    ax_b2 = ax_b.twinx()
    ax_b2.plot(sig.t_s, sig.r_m, color="black", label="r [m]")
    ax_b2.axhline(r_i, color="0.4", linestyle=":", linewidth=1.0, label="r_i, r_o [m]")
    ax_b2.axhline(r_o, color="0.4", linestyle=":", linewidth=1.0)
    ax_b2.set_ylabel("r [m]")
    _legend(ax_b, ax_b2)
    ax_b.set_title("(b) base velocity and radius")
    ax_b.set_xlabel("t [s]")
    _mark_events([ax_a, ax_b], events, t0_ns)
    written.append(_save(fig, out_dir / f"{stem}_zones.png"))

    # Fig. 8: elbow.
    fig, (ax_u, ax_l) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    _operator_vs_guard(ax_u, sig, sig.f_elbow_n, sig.tau_elbow_nm, "q3")
    ax_u.set_title(f"{title}: elbow (joint 3)")
    q3 = sig.q_rad[:, 2]
    sign3 = 1.0 if float(np.median(q3)) >= 0.0 else -1.0
    ax_l.plot(sig.t_s, q3, color="tab:blue", label="q3 [rad]")
    ax_l.axhline(sign3 * t3, color="black", linestyle="--", label="t3")
    ax_l.axhline(0.0, color="tab:red", linestyle="--", label="singular")
    ax_l.set_ylabel("q3 [rad]")
    ax_l2 = ax_l.twinx()
    ax_l2.plot(sig.t_s, sig.qd_rad_s[:, 2], color="tab:pink", linestyle="-.", label="q̇3")
    ax_l2.plot(sig.t_s, sig.qd_cmd_rad_s[:, 2], color="tab:pink", linestyle=":", label="q̇3 cmd")
    ax_l2.set_ylabel("q̇3 [rad/s]")
    _legend(ax_l, ax_l2)
    ax_l.set_xlabel("t [s]")
    _mark_events([ax_u, ax_l], events, t0_ns)
    written.append(_save(fig, out_dir / f"{stem}_elbow.png"))

    # Fig. 10: wrist.
    fig, (ax_u, ax_l) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    _operator_vs_guard(ax_u, sig, sig.f_wrist_n, sig.tau_wrist_nm, "q5")
    ax_u.set_title(f"{title}: wrist (joint 5)")
    q5 = sig.q_rad[:, 4]
    negative = float(np.median(q5)) < 0.0
    hi = t5_hi if negative else -t5_hi
    lo = t5_lo if negative else -t5_lo
    ax_l.plot(sig.t_s, q5, color="tab:blue", label="q5 [rad]")
    ax_l.axhline(hi, color="black", linestyle="--", label="t5,hi")
    ax_l.axhline(lo, color="black", linestyle=":", label="t5,lo")
    ax_l.axhline(0.0, color="tab:red", linestyle="--", label="singular")
    ax_l.set_ylabel("q5 [rad]")
    ax_l2 = ax_l.twinx()
    for k, color in ((3, "tab:red"), (4, "tab:pink"), (5, "tab:blue")):
        ax_l2.plot(sig.t_s, sig.qd_rad_s[:, k], color=color, linestyle="-.", label=f"q̇{k + 1}")
    ax_l2.set_ylabel("q̇ [rad/s]")
    _legend(ax_l, ax_l2)
    ax_l.set_xlabel("t [s]")
    _mark_events([ax_u, ax_l], events, t0_ns)
    written.append(_save(fig, out_dir / f"{stem}_wrist.png"))
    return written


def _operator_vs_guard(ax: Any, sig: Any, f_guard_n: Any, tau_guard_nm: Any, joint: str) -> None:
    """Upper panel of Fig. 8 / 10: |f_ext|, |τ_ext| against the guard's |f̃|, |τ̃|."""
    ax.plot(sig.t_s, sig.f_ext_n, color="tab:blue", label="|f_ext| [N]")
    ax.plot(sig.t_s, f_guard_n, color="tab:blue", linestyle="-.", label=f"|f̃_{joint}| [N]")
    ax.set_ylabel("force [N]")
    ax2 = ax.twinx()
    ax2.plot(sig.t_s, sig.tau_ext_nm, color="tab:red", label="|τ_ext| [N·m]")
    ax2.plot(sig.t_s, tau_guard_nm, color="tab:red", linestyle="-.", label=f"|τ̃_{joint}| [N·m]")
    ax2.set_ylabel("torque [N·m]")
    _legend(ax, ax2)


def _legend(ax: Axes, ax2: Axes) -> None:
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper right", fontsize=7, ncol=2)


def _save(fig: Figure, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    try:
        fig.savefig(path, dpi=110)
    except OSError as exc:
        raise InvalidInputError(f"cannot write {path}: {exc}") from exc
    finally:
        plt.close(fig)
    return path
