"""The side panel of the teaching page: status, gauges, live plot, legend, parameters.

Each panel is a small class holding its viser handles and an ``update`` that the view thread calls
(at a lower rate than the 3D scene). Nothing here touches the robot: user actions go through
callbacks that the app (:mod:`teachapp.webapp.app`) passes in.
"""

from __future__ import annotations

import math
import typing
from collections.abc import Callable
from typing import Any

import numpy as np
import viser
import viser.uplot
from pydantic import BaseModel, ValidationError

from teachapp.control.params import ControllerParams
from teachapp.recording.records import TickRecord
from teachapp.webapp.scene import ARROWS, FORCE_SCALE_M_PER_N, MODE_COLOURS, MODE_LABELS
from teachapp.webapp.snapshot import History

SHOULDER_GAUGE_FULL_M = 0.5  # [m]: |S| at which the shoulder gauge is full


def notify(
    client: Any, title: str, body: str, color: Any = None, auto_close_s: float | None = 3.0
) -> None:
    """A toast on one client's page (no-op without a client, e.g. in tests)."""
    if client is None:
        return
    try:
        client.add_notification(title, body, auto_close_seconds=auto_close_s, color=color)
    except Exception:  # a client that just disconnected: nothing to show
        pass


def _hex(rgb: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def legend_markdown() -> str:
    """The arrow legend: colour swatch, meaning, scale."""
    rows = [f'<span style="color:{_hex(k.colour)}">■</span> {k.label}' for k in ARROWS]
    scale = (
        f"Scale: 1 cm per {1 / (100 * FORCE_SCALE_M_PER_N):g} N (forces), "
        "1 cm per 0.1 N·m (torques)."
    )
    modes = " · ".join(
        f'<span style="color:{_hex(MODE_COLOURS[m])}">●</span> {MODE_LABELS[m]}'
        for m in ("ur", "pull", "push")
    )
    return "<br/>".join(rows) + f"<br/>{scale}<br/>Circles r_i, r_o: {modes}"


class StatusPanel:
    """Mode badge, robot state, recording state, waypoint count."""

    def __init__(self, gui: viser.GuiApi, notice: str = "") -> None:
        """``notice``: what the page always shows about the robot (e.g. a real UR without an
        enabling input: a warning)."""
        self.badge = gui.add_html(self._badge_html("ur"))
        self.notice = gui.add_markdown(notice) if notice else None
        self.text = gui.add_markdown("starting…")
        self._last = ("", "")

    @staticmethod
    def _badge_html(mode: str) -> str:
        colour = _hex(MODE_COLOURS.get(mode, (120, 120, 120)))
        label = MODE_LABELS.get(mode, mode)
        return (
            f'<div id="teachapp-mode" style="display:inline-block;padding:2px 10px;'
            f'border-radius:10px;background:{colour};color:white;font-weight:600">{label}</div>'
        )

    def update(
        self,
        tick: TickRecord | None,
        *,
        recording: str,
        n_waypoints: int,
        stop_text: str = "",
        enable_text: str = "",
    ) -> None:
        """``stop_text``: the robot's last protective-stop event (what stopped it, e.g. which
        connection was lost); ``enable_text``: the enabling input's last event."""
        if tick is None:
            return
        if tick.protective_stop:
            state = "PROTECTIVE STOP — press P to reset"
            if stop_text:
                state += f"  \n{stop_text}"
        else:
            state = "running"
        if enable_text:
            state += f"  \n{enable_text}"
        if tick.fault:
            state += f" · fault: {tick.fault}"
        rec = f"● recording → {recording}" if recording else "not recording (R to start)"
        grip = "closed" if tick.gripper_closed else "open"
        text = (
            f"**Robot:** {state}  \n**Recording:** {rec}  \n**Waypoints:** {n_waypoints}  \n"
            f"**Gripper:** {grip} (G)  \n"
            f"r = {tick.r_m:.3f} m · |f_ext| = "
            f"{float(np.linalg.norm(tick.wrench_ext_base[:3])):.1f} N"
        )
        key = (tick.mode, text)
        if key == self._last:
            return
        if key[0] != self._last[0]:
            self.badge.content = self._badge_html(tick.mode)
        self.text.content = text
        self._last = key


class SingularityGauges:
    """A bar and a line of text per singularity: elbow |sin q3|, wrist |sin q5|, shoulder |S|."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.rows: dict[str, tuple[viser.GuiMarkdownHandle, Any]] = {}
        for key in ("elbow", "wrist", "shoulder"):
            text = gui.add_markdown(key)
            bar = gui.add_progress_bar(100.0, color="green")
            self.rows[key] = (text, bar)

    def update(self, tick: TickRecord | None, params: ControllerParams) -> None:
        if tick is None:
            return
        q3, q5 = abs(float(tick.q_rad[2])), abs(float(tick.q_rad[4]))
        lo, hi = -params.t_wrist_hi_rad, -params.t_wrist_lo_rad  # mirrored band on |q5|
        elbow_on = "on" if params.elbow_guard else "off"
        wrist_on = "on" if params.wrist_guard else "off"
        rows = {
            "elbow": (
                tick.elbow,
                f"**Elbow** |sin q3| = {tick.elbow:.2f} · |q3| = {q3:.2f} rad · guard ({elbow_on}) "
                f"when |q3| < {params.t_elbow_rad:.2f} rad",
                tick.elbow_guard_active,
            ),
            "wrist": (
                tick.wrist,
                f"**Wrist** |sin q5| = {tick.wrist:.2f} · |q5| = {q5:.2f} rad · guard ({wrist_on}) "
                f"outside {lo:.2f}–{hi:.2f} rad",
                tick.wrist_guard_active,
            ),
            "shoulder": (
                min(abs(tick.shoulder_m) / SHOULDER_GAUGE_FULL_M, 1.0),
                f"**Shoulder** |S| = {abs(tick.shoulder_m):.3f} m (r_i = "
                f"{params.r_inner_m:.2f} m keeps it away)",
                tick.shoulder_guard_active,
            ),
        }
        for key, (fraction, text, active) in rows.items():
            md, bar = self.rows[key]
            if active:
                text += " · **ACTIVE**"
            if md.content != text:
                md.content = text
            value = round(100.0 * max(0.0, min(1.0, float(fraction))), 1)
            colour = "red" if active or fraction < 0.1 else "orange" if fraction < 0.3 else "green"
            if bar.value != value:
                bar.value = value
            if bar.color != colour:
                bar.color = colour


class LivePlot:
    """uPlot of |f_ext|, mode and the three singularity distances over the last seconds."""

    def __init__(self, gui: viser.GuiApi) -> None:
        empty = tuple(np.zeros(1) for _ in range(6))
        series: tuple[viser.uplot.Series, ...] = (
            {"label": "t [s]"},
            {"label": "|f_ext| [N]", "stroke": "#dc1e1e", "scale": "N", "width": 2},
            {"label": "mode (push −1, UR 0, pull 1)", "stroke": "#1e6ee6", "scale": "u"},
            {"label": "|sin q3|", "stroke": "#f58c14", "scale": "u"},
            {"label": "|sin q5|", "stroke": "#00bed2", "scale": "u"},
            {"label": "|S| [m]", "stroke": "#8c46d2", "scale": "u"},
        )
        self.plot = gui.add_uplot(
            empty,
            series,
            title="last 10 s",
            scales={"x": {"time": False}, "N": {"auto": True}, "u": {"range": (-1.1, 1.1)}},
            axes=(
                {},
                {"scale": "N", "label": "N"},
                {"scale": "u", "side": 1, "label": "mode / distance"},
            ),
            aspect=1.6,
        )

    def update(self, history: History) -> None:
        if len(history.t_s) < 2:
            return
        self.plot.data = (
            history.t_s,
            history.f_ext_n,
            history.mode,
            history.elbow,
            history.wrist,
            history.shoulder_m,
        )


def _is_vec3(annotation: Any) -> bool:
    return typing.get_origin(annotation) is tuple and len(typing.get_args(annotation)) == 3


class ParamsPanel:
    """Inputs generated from the fields of :class:`ControllerParams`; Apply validates them.

    The defaults button puts ``defaults`` into the inputs (Table 1; ``teachapp serve`` passes
    them with its ``"barrier"`` guard profile, so that it is not lost by going back to Table 1).

    ``on_apply(params, event)`` is called with validated parameters; an invalid set is not applied
    and ``on_error(message, event)`` says which field is wrong and why.
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        params: ControllerParams,
        *,
        on_apply: Callable[[ControllerParams, Any], None],
        on_error: Callable[[str, Any], None],
        defaults: ControllerParams | None = None,
    ) -> None:
        self._inputs: dict[str, Any] = {}
        self.defaults = defaults or ControllerParams()
        """What the defaults button shows: Table 1 (with the serve's guard profile)."""
        self._on_apply = on_apply
        self._on_error = on_error
        for name, field in ControllerParams.model_fields.items():
            value = getattr(params, name)
            label = name
            hint = field.description
            ann = field.annotation
            handle: Any
            if ann is bool:
                handle = gui.add_checkbox(label, bool(value), hint=hint)
            elif ann is float:
                handle = gui.add_number(label, float(value), step=0.001, hint=hint)
            elif _is_vec3(ann):
                handle = gui.add_vector3(
                    label, (float(value[0]), float(value[1]), float(value[2])), step=0.1, hint=hint
                )
            elif typing.get_origin(ann) is typing.Literal:
                options = [str(a) for a in typing.get_args(ann)]
                handle = gui.add_dropdown(label, options, initial_value=str(value), hint=hint)
            else:  # pragma: no cover - a new field type needs a widget here
                continue
            self._inputs[name] = handle
        self.apply_button = gui.add_button("Apply parameters", icon=viser.Icon.CHECK)
        self.defaults_button = gui.add_button("Table 1 defaults")
        self.apply_button.on_click(self._apply)
        self.defaults_button.on_click(lambda _e: self.show(self.defaults))

    def values(self) -> dict[str, Any]:
        """The raw values in the inputs, by field name."""
        return {name: h.value for name, h in self._inputs.items()}

    def show(self, params: BaseModel) -> None:
        """Put ``params`` into the inputs (does not apply them)."""
        for name, handle in self._inputs.items():
            handle.value = getattr(params, name)

    def validate(self) -> ControllerParams:
        """The inputs as :class:`ControllerParams`; raises ``ValueError`` with a readable text."""
        raw = self.values()
        for name, v in raw.items():
            if isinstance(v, float) and not math.isfinite(v):
                raise ValueError(f"{name}: must be a finite number")
        try:
            return ControllerParams.model_validate(raw)
        except ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(p) for p in first["loc"]) or "parameters"
            raise ValueError(f"{where}: {first['msg']}") from exc

    def _apply(self, event: Any) -> None:
        try:
            params = self.validate()
        except ValueError as exc:
            self._on_error(str(exc), event)
            return
        self._on_apply(params, event)
