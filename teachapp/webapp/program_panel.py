"""The program editor of the teaching page: a task program's steps, edited, saved, previewed.

A thin layer over :mod:`teachapp.program.editing` (the edits and the undo history, pure
functions on the immutable :class:`~teachapp.program.model.Program`) and
:mod:`teachapp.program.validate` (the findings shown at each step)::

    Recording ▾  [Open] [Save]          NAME.program.json beside NAME.mcap
    1 ▶ move "approach" · joint 1.05 rad/s …      the steps, the selected one marked,
    2   gripper close                              each with its findings
    Step ▾ · Label · Motion ▾ · Speed · Acceleration · Blend      the selected step
    Gripper action ▾ | Wait time | Output target ▾ · number · on   (an action's, its kind's)
    [Up] [Down] [Delete] · [Re-teach from current pose] · Action ▾ [Insert after]
    [Undo] [Redo]
    [Preview] [Run] [Step] [Stop] · Run speed [%]

*Open* reads ``NAME.program.json`` when it exists, else makes a program from the recording's
waypoints. *Save* writes it there (the file the editor opened: a file changed on disk since is
not overwritten). Only the holder of control edits; every page sees the same program. A change
of a move to *linear* whose line passes a singularity or goes deeper into a singularity guard's
zone is refused with the finding's message; every other edit is made and its findings are shown
at the step. Selecting a move shows the ghost robot (:mod:`teachapp.webapp.ghost`) at its pose.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import viser

from teachapp.control.params import ControllerParams
from teachapp.errors import InvalidInputError, TeachappError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.program import editing
from teachapp.program.drive import program_drive_factory
from teachapp.program.editing import EditHistory
from teachapp.program.from_recording import program_of_recording
from teachapp.program.model import (
    PROGRAM_SUFFIX,
    GripperStep,
    MoveStep,
    Program,
    SetOutputStep,
    Step,
    WaitStep,
    effective_blend_m,
    load_program,
    save_program,
)
from teachapp.program.run import FINISHED_STATES, ProgramRun, RunOptions
from teachapp.program.validate import (
    Finding,
    FindingCode,
    Severity,
    require_valid,
    validate_program,
)
from teachapp.recording.records import TickRecord
from teachapp.runtime.drive import DriveFactory, DriveState
from teachapp.webapp.ghost import GhostRobot

NO_PROGRAM = "(none)"

ACTIONS: dict[str, Callable[[], Step]] = {
    "gripper close": lambda: GripperStep(action="close"),
    "gripper open": lambda: GripperStep(action="open"),
    "wait 1 s": lambda: WaitStep(seconds=1.0),
    "tool output 0 on": lambda: SetOutputStep(target="tool", index=0, value=True),
    "tool output 0 off": lambda: SetOutputStep(target="tool", index=0, value=False),
}
"""The actions *Insert after* offers, by their name in the dropdown."""

REFUSED_ON_LINEAR = (FindingCode.SINGULAR_PATH, FindingCode.GUARD_ZONE)
"""Findings that refuse a change to a linear move (the executor would drive the arm there)."""

UNITS = {"joint": ("rad/s", "rad/s²"), "linear": ("m/s", "m/s²")}
_COLOURS = {Severity.ERROR: "#c62828", Severity.WARNING: "#b26a00"}

MayAct = Callable[[int | None, Any], bool]
Notify = Callable[[Any, str, str, Any], None]

RUN_POLL_S = 0.25  # [s] the run's state on the page is refreshed this often while it runs
PREVIEW_RATE_HZ = 25.0  # [Hz] ghost poses per second of the preview
PREVIEW_MAX_S = 600.0  # [s] a preview longer than this is cut (a program of ten minutes)


class ProgramRunner(Protocol):
    """What the page runs a program on (:class:`teachapp.webapp.session.TeachSession`)."""

    def start_drive(self, factory: DriveFactory) -> DriveState: ...
    def drive_next_step(self) -> DriveState | None: ...
    def stop_drive(self) -> DriveState | None: ...
    def set_drive_speed(self, fraction: float) -> DriveState | None: ...
    def drive_state(self) -> DriveState | None: ...


def run_text(state: DriveState | None) -> str:
    """The run's state for the panel."""
    if state is None:
        return "Not run yet."
    step = f" · step {state.step_index + 1}" if state.step_index is not None else ""
    return (
        f"**Run:** {state.status.replace('_', ' ')}{step} · {100 * state.speed:.0f} %  \n"
        f"{_escape(state.text)}"
    )


def preview_poses(
    program: Program,
    desc: RobotDescription,
    q_start_rad: Any,
    base_start_world: Any,
    options: RunOptions,
    params: ControllerParams,
    *,
    rate_hz: float = PREVIEW_RATE_HZ,
    max_s: float = PREVIEW_MAX_S,
) -> list[tuple[Any, Any]]:
    """(q [rad], base pose (x, y, θ)) at ``rate_hz`` of ``program`` run by the executor
    (:class:`~teachapp.program.run.ProgramRun`, as ``teachapp run`` runs it) on a simulated
    robot that starts where the real one is: what the ghost shows before the run."""
    from teachapp.robot.sim import SimulatedChimera

    sim = SimulatedChimera(
        desc,
        q0_rad=np.asarray(q_start_rad, dtype=float),
        base_pose0_world=np.asarray(base_start_world, dtype=float),
    )
    sim.connect()
    try:
        run = ProgramRun(
            program, sim, replace(options, single_step=False), params=params, validate=False
        )
        run.start()
        every = max(1, round(1.0 / (rate_hz * sim.period_s)))
        poses: list[tuple[Any, Any]] = []
        for k in range(int(max_s / sim.period_s)):
            if run.tick() in FINISHED_STATES:
                break
            if k % every == 0:
                state = sim.read_state()
                poses.append((np.array(state.q_rad), np.array(state.base_pose_world)))
        state = sim.read_state()
        poses.append((np.array(state.q_rad), np.array(state.base_pose_world)))
        return poses
    finally:
        sim.disconnect()


def step_summary(steps: list[Step], index: int) -> str:
    """One line for step ``index``: kind, label, and for a move its motion, speed,
    acceleration and blend (with "stop point" where the next step makes the robot stop)."""
    step = steps[index]
    label = f' "{step.label}"' if step.label else ""
    if isinstance(step, MoveStep):
        v_unit, a_unit = UNITS[step.motion]
        text = (
            f"move{label} · {step.motion} {step.speed:g} {v_unit} · a {step.acceleration:g} "
            f"{a_unit}"
        )
        if step.blend_m > 0.0:
            used = effective_blend_m(steps, index)
            text += f" · blend {step.blend_m:g} m" + ("" if used > 0.0 else " → stop point")
        return text
    if isinstance(step, GripperStep):
        return f"gripper {step.action}{label}"
    if isinstance(step, WaitStep):
        return f"wait {step.seconds:g} s{label}"
    return f"set {step.target} output {step.index} {'on' if step.value else 'off'}{label}"


def step_choice(steps: list[Step], index: int) -> str:
    """The dropdown entry of step ``index`` (``"3 · move approach"``)."""
    step = steps[index]
    return f"{index + 1} · {step.kind}" + (f" {step.label}" if step.label else "")


def steps_html(program: Program, findings: list[Finding], selected: int) -> str:
    """The step list: one line per step (the selected one marked ▶), its findings under it."""
    if not program.steps:
        return "<em>The program has no steps.</em>"
    by_step: dict[int, list[Finding]] = {}
    for f in findings:
        by_step.setdefault(f.step_index, []).append(f)
    rows = []
    for i in range(len(program.steps)):
        mark = "▶" if i == selected else "&nbsp;&nbsp;"
        line = f"{mark} <b>{i + 1}</b> {_escape(step_summary(program.steps, i))}"
        if i == selected:
            line = f"<span style='background:#e3f2fd'>{line}</span>"
        for f in by_step.get(i, []):
            line += (
                f"<br/>&nbsp;&nbsp;&nbsp;&nbsp;<span style='color:{_COLOURS[f.severity]}'>"
                f"{'✖' if f.severity is Severity.ERROR else '⚠'} {_escape(f.message)}</span>"
            )
        rows.append(f"<div data-step='{i + 1}'>{line}</div>")
    return "<div id='teachapp-program' style='font-size:0.85em'>" + "".join(rows) + "</div>"


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


class ProgramPanel:
    """The *Program* folder of the teaching page (module docstring)."""

    def __init__(
        self,
        gui: viser.GuiApi,
        *,
        directory: Path,
        desc: RobotDescription,
        may_act: MayAct,
        notify: Notify,
        current_tick: Callable[[], TickRecord | None],
        params: Callable[[], ControllerParams],
        ghost: GhostRobot | None = None,
        runner: ProgramRunner | None = None,
    ) -> None:
        self.directory = Path(directory)
        self.desc = desc
        self.may_act = may_act
        self.notify = notify
        self.current_tick = current_tick
        self.params = params
        self.ghost = ghost
        self.runner = runner
        self.history: EditHistory | None = None
        self.path: Path | None = None
        """The program file the editor reads and writes (``NAME.program.json``)."""
        self.findings: list[Finding] = []
        self.selected = 0
        self._disk_mtime_ns: int | None = None
        self._lock = threading.RLock()
        self._showing = False
        self._poll: threading.Thread | None = None
        self._preview_stop = threading.Event()
        self._preview: threading.Thread | None = None

        self.source = gui.add_dropdown(
            "Recording", self.sources(), hint="The recording whose program to edit."
        )
        self.file_buttons = gui.add_button_group("File", ("Open", "Save"))
        self.steps_view = gui.add_html(steps_html(Program(name="empty"), [], 0))
        self.step: Any = gui.add_dropdown("Step", (NO_PROGRAM,), hint="The step the fields edit.")
        self.label: Any = gui.add_text("Label", "", hint="The step's name.")
        self.motion: Any = gui.add_dropdown("Motion", ("joint", "linear"), hint="movej or movel")
        self.speed: Any = gui.add_number("Speed [rad/s]", 1.05, min=1e-3, step=0.01)
        self.acceleration: Any = gui.add_number("Acceleration [rad/s²]", 1.4, min=1e-3, step=0.01)
        self.blend: Any = gui.add_number("Blend [m]", 0.0, min=0.0, max=2.0, step=0.005)
        # The selected action's parameters (each shown for its kind of step only).
        self.gripper_action: Any = gui.add_dropdown(
            "Gripper action", ("close", "open"), hint="The selected gripper step's action."
        )
        self.wait_seconds: Any = gui.add_number(
            "Wait time [s]", 1.0, min=0.0, max=3600.0, step=0.1, hint="The selected wait."
        )
        self.output_target: Any = gui.add_dropdown(
            "Output target", ("tool", "cabinet"), hint="Tool flange (0–1) or cabinet (0–7)."
        )
        self.output_index: Any = gui.add_number("Output number", 0, min=0, max=7, step=1)
        self.output_value: Any = gui.add_checkbox("Output on", True, hint="The value set.")
        self.action_fields: dict[str, dict[str, Any]] = {
            "gripper": {"action": self.gripper_action},
            "wait": {"seconds": self.wait_seconds},
            "set_output": {
                "target": self.output_target,
                "index": self.output_index,
                "value": self.output_value,
            },
        }
        """Kind of action step → its parameter (:data:`editing.ACTION_FIELDS`) → its input."""
        self.order_buttons = gui.add_button_group("Order", ("Up", "Down", "Delete"))
        self.reteach_button = gui.add_button(
            "Re-teach from current pose", hint="The selected move goes to where the robot is now."
        )
        self.action = gui.add_dropdown("Action", tuple(ACTIONS))
        self.insert_button = gui.add_button("Insert action after step")
        self.history_buttons = gui.add_button_group("Edit", ("Undo", "Redo"))
        self.run_buttons = gui.add_button_group("Run", ("Preview", "Run", "Step", "Stop"))
        self.run_speed: Any = gui.add_slider(
            "Run speed [%]", 5, 100, 5, 25, hint="Of each step's own speed and acceleration."
        )
        self.run_status = gui.add_markdown(run_text(None))

        self.file_buttons.on_click(self._on_file)
        self.step.on_update(self._on_select)
        self.label.on_update(self._on_label)
        self.motion.on_update(self._on_motion)
        self.speed.on_update(self._on_number("speed"))
        self.acceleration.on_update(self._on_number("acceleration"))
        self.blend.on_update(self._on_number("blend_m"))
        for kind, fields in self.action_fields.items():
            for name, handle in fields.items():
                handle.on_update(self._on_action_field(kind, name))
        self.order_buttons.on_click(self._on_order)
        self.reteach_button.on_click(self._on_reteach)
        self.insert_button.on_click(self._on_insert)
        self.history_buttons.on_click(self._on_history)
        self.run_buttons.on_click(self._on_run)
        self.run_speed.on_update(self._on_speed)
        self._show()

    # --- what there is to open ----------------------------------------------------------------
    def sources(self) -> tuple[str, ...]:
        """The names (``NAME``) of the recordings and program files in the directory, newest
        first, or :data:`NO_PROGRAM`."""
        if not self.directory.is_dir():
            return (NO_PROGRAM,)
        files = [*self.directory.glob("*.mcap"), *self.directory.glob(f"*{PROGRAM_SUFFIX}")]
        files.sort(key=lambda p: p.stat().st_mtime, reverse=True)
        names: list[str] = []
        for p in files:
            name = p.name.removesuffix(PROGRAM_SUFFIX).removesuffix(".mcap")
            if name not in names:
                names.append(name)
        return tuple(names) or (NO_PROGRAM,)

    def refresh_sources(self) -> None:
        """List the directory again (after a recording was saved)."""
        with self._lock:
            self._showing = True
            try:
                self.source.options = self.sources()
            finally:
                self._showing = False

    @property
    def program(self) -> Program | None:
        return self.history.present if self.history is not None else None

    # --- file -----------------------------------------------------------------------------------
    def open(self, name: str, client_id: int | None = None, client: Any = None) -> bool:
        """Open ``NAME.program.json`` (or, without one, make a program from ``NAME.mcap``)."""
        if not self.may_act(client_id, client):
            return False
        path = self.directory / f"{name}{PROGRAM_SUFFIX}"
        recording = self.directory / f"{name}.mcap"
        try:
            if path.is_file():
                program = load_program(path)
                how = f"read {path.name}"
            elif recording.is_file():
                program = program_of_recording(recording)
                how = f"made from {recording.name} (not saved yet)"
            else:
                raise InvalidInputError(f"there is neither {path.name} nor {recording.name}")
        except TeachappError as exc:
            self.notify(client, "Program not opened", str(exc), "red")
            return False
        with self._lock:
            self.history = EditHistory.start(program)
            self.path = path
            self._disk_mtime_ns = path.stat().st_mtime_ns if path.is_file() else None
            self.selected = 0
            self._validate()
            self._show()
        self.notify(client, "Program opened", f"{len(program.steps)} steps, {how}", "blue")
        return True

    def save(self, client_id: int | None = None, client: Any = None) -> Path | None:
        """Write the program to the file it came from (``NAME.program.json``)."""
        if not self.may_act(client_id, client):
            return None
        with self._lock:
            if self.history is None or self.path is None:
                self.notify(client, "Nothing to save", "Open a program first.", "yellow")
                return None
            path = self.path
            now = path.stat().st_mtime_ns if path.is_file() else None
            if now != self._disk_mtime_ns:
                self.notify(
                    client,
                    "Not saved",
                    f"{path.name} changed on disk since it was opened; open it again first.",
                    "red",
                )
                return None
            try:
                save_program(self.history.present, path, force=True)
            except TeachappError as exc:
                self.notify(client, "Not saved", str(exc), "red")
                return None
            self._disk_mtime_ns = path.stat().st_mtime_ns
        self.notify(client, "Program saved", path.name, "green")
        return path

    # --- edits ----------------------------------------------------------------------------------
    def _edit(
        self,
        client_id: int | None,
        client: Any,
        edit: Callable[[Program], Program],
        *,
        select: Callable[[int], int] | None = None,
        coalesce: Any = None,
        refuse: Callable[[Program, list[Finding]], str | None] | None = None,
    ) -> bool:
        """Apply ``edit`` to the program (holder only); a refused or invalid edit is told in a
        toast and changes nothing."""
        if not self.may_act(client_id, client):
            self._show()  # the field a watcher typed into shows the program again
            return False
        with self._lock:
            if self.history is None:
                self.notify(client, "No program", "Open a program first.", "yellow")
                return False
            try:
                new = edit(self.history.present)
            except InvalidInputError as exc:
                self.notify(client, "Edit refused", str(exc), "red")
                self._show()
                return False
            findings = self._findings_of(new)
            why = refuse(new, findings) if refuse is not None else None
            if why is not None:
                self.notify(client, "Edit refused", why, "red")
                self._show()
                return False
            self.history = self.history.apply(new, coalesce)
            self.findings = findings
            if select is not None:
                self.selected = select(self.selected)
            self._clamp_selection()
            self._show()
        return True

    def rename(self, index: int, label: str, client_id: int | None, client: Any = None) -> bool:
        return self._edit(
            client_id,
            client,
            lambda p: editing.rename_step(p, index, label),
            coalesce=("label", index),
        )

    def delete(self, index: int, client_id: int | None, client: Any = None) -> bool:
        return self._edit(client_id, client, lambda p: editing.delete_step(p, index))

    def move(self, index: int, offset: int, client_id: int | None, client: Any = None) -> bool:
        """Step ``index`` up (−1) or down (+1); the selection goes with it."""
        return self._edit(
            client_id,
            client,
            lambda p: editing.move_step(p, index, offset),
            select=lambda _: index + offset,
        )

    def insert_action(
        self, index: int, action: str, client_id: int | None, client: Any = None
    ) -> bool:
        """The action named ``action`` (:data:`ACTIONS`) after step ``index``; it is selected."""
        make = ACTIONS.get(action)
        if make is None:
            self.notify(client, "Edit refused", f"unknown action {action!r}", "red")
            return False
        n = len(self.program.steps) if self.program is not None else 0
        at = min(index + 1, n)
        return self._edit(
            client_id, client, lambda p: editing.insert_step(p, at, make()), select=lambda _: at
        )

    def set_motion(
        self, index: int, motion: str, client_id: int | None, client: Any = None
    ) -> bool:
        """Move ``index`` made a joint or a linear move (speed and acceleration: that type's
        defaults). Refused for a linear move through a singularity or a guard's zone."""

        def refuse(program: Program, findings: list[Finding]) -> str | None:
            if motion != "linear":
                return None
            for f in findings:
                if f.step_index == index and f.code in REFUSED_ON_LINEAR:
                    return f"step {index + 1} cannot be linear: {f.message}"
            return None

        return self._edit(
            client_id, client, lambda p: editing.set_move(p, index, motion=motion), refuse=refuse
        )

    def set_value(
        self, index: int, field: str, value: float, client_id: int | None, client: Any = None
    ) -> bool:
        """``field`` ("speed", "acceleration", "blend_m") of move ``index`` set to ``value``."""
        return self._edit(
            client_id,
            client,
            lambda p: _set_move_field(p, index, field, value),
            coalesce=(field, index),
        )

    def set_action(
        self, index: int, field: str, value: Any, client_id: int | None, client: Any = None
    ) -> bool:
        """Parameter ``field`` of action step ``index`` set to ``value`` (a gripper's
        ``action``, a wait's ``seconds``, an output's ``target``, ``index``, ``value``),
        validated by the step's model; a bad value is refused and changes nothing."""
        return self._edit(
            client_id,
            client,
            lambda p: editing.set_action(p, index, **{field: value}),
            coalesce=(field, index),
        )

    def reteach(self, index: int, client_id: int | None, client: Any = None) -> bool:
        """Move ``index`` taught again at the robot's current pose."""
        tick = self.current_tick()
        if tick is None:
            if self.may_act(client_id, client):
                self.notify(client, "No pose", "The robot has not reported a pose yet.", "red")
            return False

        def edit(program: Program) -> Program:
            tcp, base = editing.taught_pose(self.desc, tick.q_rad, tick.base_pose_world)
            return editing.reteach_move(
                program, index, q_rad=tick.q_rad, tcp_pose=tcp, base_pose_world=base
            )

        done = self._edit(client_id, client, edit)
        if done:
            self.notify(client, f"Step {index + 1} re-taught", "At the current pose.", "green")
        return done

    def undo(self, client_id: int | None, client: Any = None) -> bool:
        return self._step_history(client_id, client, redo=False)

    def redo(self, client_id: int | None, client: Any = None) -> bool:
        return self._step_history(client_id, client, redo=True)

    def _step_history(self, client_id: int | None, client: Any, *, redo: bool) -> bool:
        if not self.may_act(client_id, client):
            return False
        with self._lock:
            if self.history is None:
                return False
            try:
                self.history = self.history.redo() if redo else self.history.undo()
            except InvalidInputError as exc:
                self.notify(client, "Nothing to do", str(exc), "yellow")
                return False
            self._validate()
            self._clamp_selection()
            self._show()
        return True

    def select(self, index: int) -> None:
        """Show step ``index`` in the fields (and the ghost at its pose, for a move)."""
        with self._lock:
            self.selected = index
            self._clamp_selection()
            self._show()

    # --- running --------------------------------------------------------------------------------
    def _options(self, *, single_step: bool) -> RunOptions:
        return RunOptions(speed=float(self.run_speed.value) / 100.0, single_step=single_step)

    def _checked_program(self, client: Any) -> tuple[Program, TickRecord] | None:
        """The program, valid from the robot's pose (``teachapp run``'s check), and that pose."""
        program = self.program
        if program is None:
            self.notify(client, "No program", "Open a program first.", "yellow")
            return None
        tick = self.current_tick()
        if tick is None:
            self.notify(client, "Not run", "The robot has not reported a pose yet.", "red")
            return None
        try:
            require_valid(
                program, params=self.params(), q_start_rad=np.asarray(tick.q_rad, dtype=float)
            )
        except InvalidInputError as exc:
            self.notify(client, "Not run", str(exc), "red")
            return None
        return program, tick

    def run(
        self, client_id: int | None, client: Any = None, *, single_step: bool = False
    ) -> DriveState | None:
        """Run the program on the robot from where it is, as ``teachapp run`` does (holder
        only): validated first; the first move slowly. STOP, grabbing the hand or *Stop* end it.
        """
        if not self.may_act(client_id, client):
            return None
        if self.runner is None:
            self.notify(client, "Not run", "This page has no robot to run on.", "red")
            return None
        checked = self._checked_program(client)
        if checked is None:
            return None
        self.stop_preview()
        program, _ = checked
        factory = program_drive_factory(
            program, self._options(single_step=single_step), self.params()
        )
        try:
            state = self.runner.start_drive(factory)
        except TeachappError as exc:
            self.notify(client, "Not run", str(exc), "red")
            return None
        self._show_run(state)
        self._start_polling()
        self.notify(client, "Program running", "STOP (Space) halts it.", "blue")
        return state

    def step_run(self, client_id: int | None, client: Any = None) -> DriveState | None:
        """Single-step: start a run that waits after every step, or go on with the next."""
        if self.runner is None or not self.may_act(client_id, client):
            return None
        state = self.runner.drive_state()
        if state is not None and not state.finished:
            state = self.runner.drive_next_step()
            self._show_run(state)
            return state
        return self.run(client_id, client, single_step=True)

    def stop(self, client_id: int | None = None, client: Any = None) -> DriveState | None:
        """Stop the run and the preview (every page may)."""
        self.stop_preview()
        if self.runner is None:
            return None
        try:
            state = self.runner.stop_drive()
        except TeachappError as exc:
            self.notify(client, "Stop failed", str(exc), "red")
            return None
        self._show_run(state if state is not None else self.runner.drive_state())
        return state

    def set_speed(self, percent: float, client_id: int | None, client: Any = None) -> None:
        if self.runner is None or not self.may_act(client_id, client):
            return
        state = self.runner.drive_state()
        if state is not None and not state.finished:
            self._show_run(self.runner.set_drive_speed(float(percent) / 100.0))

    def _show_run(self, state: DriveState | None) -> None:
        text = run_text(state)
        if self.run_status.content != text:
            self.run_status.content = text

    def _start_polling(self) -> None:
        if self._poll is not None and self._poll.is_alive():
            return
        self._poll = threading.Thread(target=self._poll_run, name="teachapp-run", daemon=True)
        self._poll.start()

    def _poll_run(self) -> None:
        while self.runner is not None:
            try:
                state = self.runner.drive_state()
            except TeachappError:
                return
            self._show_run(state)
            if state is None or state.finished:
                return
            time.sleep(RUN_POLL_S)

    # --- preview ----------------------------------------------------------------------------------
    def preview(self, client_id: int | None, client: Any = None) -> list[Any] | None:
        """Show the run on the ghost robot first: the executor on a simulated robot from the
        robot's pose, its poses played at the run speed (holder only). Returns the poses."""
        if self.ghost is None or not self.may_act(client_id, client):
            return None
        checked = self._checked_program(client)
        if checked is None:
            return None
        program, tick = checked
        self.stop_preview()
        try:
            poses = preview_poses(
                program,
                self.desc,
                tick.q_rad,
                tick.base_pose_world,
                self._options(single_step=False),
                self.params(),
            )
        except TeachappError as exc:
            self.notify(client, "No preview", str(exc), "red")
            return None
        self._preview_stop.clear()
        self._preview = threading.Thread(
            target=self._play, args=(poses,), name="teachapp-preview", daemon=True
        )
        self._preview.start()
        seconds = len(poses) / PREVIEW_RATE_HZ
        self.notify(client, "Preview", f"The ghost runs the program: {seconds:.1f} s.", "blue")
        return poses

    def _play(self, poses: list[tuple[Any, Any]]) -> None:
        assert self.ghost is not None
        t0 = time.monotonic()
        for k, (q, base) in enumerate(poses):
            if self._preview_stop.wait(max(0.0, t0 + k / PREVIEW_RATE_HZ - time.monotonic())):
                return
            self.ghost.show(q, base)
        self._preview_stop.wait(1.0)  # the end pose for a moment, then the selected step again
        if not self._preview_stop.is_set():
            self._show()

    def stop_preview(self) -> None:
        self._preview_stop.set()
        if self._preview is not None:
            self._preview.join(timeout=1.0)
            self._preview = None

    # --- findings and view ----------------------------------------------------------------------
    def _findings_of(self, program: Program) -> list[Finding]:
        return validate_program(program, params=self.params())

    def _validate(self) -> None:
        program = self.program
        self.findings = self._findings_of(program) if program is not None else []

    def findings_at(self, index: int) -> list[Finding]:
        return [f for f in self.findings if f.step_index == index]

    def _clamp_selection(self) -> None:
        n = len(self.program.steps) if self.program is not None else 0
        self.selected = max(0, min(self.selected, n - 1))

    def _show(self) -> None:
        """Every field from the program (callbacks of these assignments are ignored)."""
        with self._lock:
            self._showing = True
            try:
                self._show_fields()
            finally:
                self._showing = False

    def _show_fields(self) -> None:
        program = self.program
        if program is None or not program.steps:
            self.steps_view.content = steps_html(program or Program(name="empty"), [], 0)
            self.step.options = (NO_PROGRAM,)
            for handle in (self.label, self.motion, self.speed, self.acceleration, self.blend):
                handle.disabled = True
            self._show_action(None)
            if self.ghost is not None:
                self.ghost.hide()
            return
        steps = program.steps
        self.steps_view.content = steps_html(program, self.findings, self.selected)
        self.step.options = tuple(step_choice(steps, i) for i in range(len(steps)))
        self.step.value = step_choice(steps, self.selected)
        step = steps[self.selected]
        self.label.disabled = False
        self.label.value = step.label
        is_move = isinstance(step, MoveStep)
        for handle in (self.motion, self.speed, self.acceleration, self.blend):
            handle.disabled = not is_move
        self._show_action(None if is_move else step)
        if isinstance(step, MoveStep):
            v_unit, a_unit = UNITS[step.motion]
            self.speed.label = f"Speed [{v_unit}]"
            self.acceleration.label = f"Acceleration [{a_unit}]"
            self.motion.value = step.motion
            self.speed.value = step.speed
            self.acceleration.value = step.acceleration
            self.blend.value = step.blend_m
            if self.ghost is not None:
                self.ghost.show(step.q_rad, step.base_tuple())  # type: ignore[arg-type]
        elif self.ghost is not None:
            self.ghost.hide()

    def _show_action(self, step: Step | None) -> None:
        """The action parameter inputs: those of ``step``'s kind shown with its values, the
        others hidden (all hidden for a move or no step)."""
        for kind, fields in self.action_fields.items():
            mine = step is not None and step.kind == kind
            for name, handle in fields.items():
                if mine:
                    handle.value = getattr(step, name)
                if handle.visible != mine:
                    handle.visible = mine

    # --- callbacks (viser events) ---------------------------------------------------------------
    def _ignored(self, event: Any) -> bool:
        """An assignment of :meth:`_show` (no client), not a user's input."""
        return self._showing or event.client_id is None

    def _on_file(self, event: Any) -> None:
        if event.target.value == "Open":
            self.open(self.source.value, event.client_id, event.client)
        else:
            self.save(event.client_id, event.client)

    def _on_select(self, event: Any) -> None:
        if self._ignored(event) or self.program is None:
            return
        choice = str(self.step.value)
        index = int(choice.split(" ", 1)[0]) - 1 if choice[:1].isdigit() else 0
        self.select(index)

    def _on_label(self, event: Any) -> None:
        if not self._ignored(event):
            self.rename(self.selected, str(self.label.value), event.client_id, event.client)

    def _on_motion(self, event: Any) -> None:
        if not self._ignored(event):
            self.set_motion(self.selected, str(self.motion.value), event.client_id, event.client)

    def _on_number(self, field: str) -> Callable[[Any], None]:
        handles = {"speed": self.speed, "acceleration": self.acceleration, "blend_m": self.blend}

        def callback(event: Any) -> None:
            if not self._ignored(event):
                value = float(handles[field].value)
                self.set_value(self.selected, field, value, event.client_id, event.client)

        return callback

    def _on_action_field(self, kind: str, field: str) -> Callable[[Any], None]:
        handle = self.action_fields[kind][field]

        def callback(event: Any) -> None:
            if not self._ignored(event):
                self.set_action(self.selected, field, handle.value, event.client_id, event.client)

        return callback

    def _on_reteach(self, event: Any) -> None:
        self.reteach(self.selected, event.client_id, event.client)

    def _on_insert(self, event: Any) -> None:
        self.insert_action(self.selected, str(self.action.value), event.client_id, event.client)

    def _on_order(self, event: Any) -> None:
        choice = event.target.value
        if choice == "Delete":
            self.delete(self.selected, event.client_id, event.client)
        else:
            self.move(self.selected, -1 if choice == "Up" else 1, event.client_id, event.client)

    def _on_run(self, event: Any) -> None:
        choice = event.target.value
        if choice == "Preview":
            self.preview(event.client_id, event.client)
        elif choice == "Run":
            self.run(event.client_id, event.client)
        elif choice == "Step":
            self.step_run(event.client_id, event.client)
        else:
            self.stop(event.client_id, event.client)

    def _on_speed(self, event: Any) -> None:
        if not self._ignored(event):
            self.set_speed(float(self.run_speed.value), event.client_id, event.client)

    def _on_history(self, event: Any) -> None:
        if event.target.value == "Undo":
            self.undo(event.client_id, event.client)
        else:
            self.redo(event.client_id, event.client)


def _set_move_field(program: Program, index: int, field: str, value: float) -> Program:
    if field == "speed":
        return editing.set_move(program, index, speed=value)
    if field == "acceleration":
        return editing.set_move(program, index, acceleration=value)
    if field == "blend_m":
        return editing.set_move(program, index, blend_m=value)
    raise InvalidInputError(f"a move has no field {field!r} to set here")


__all__ = ["ACTIONS", "ProgramPanel", "step_summary", "steps_html"]
