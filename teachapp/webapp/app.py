"""The live teaching page: a viser view and the buttons, keys and gizmo of the worker.

Threads::

    control thread (RealtimeRunner, 500 Hz)  ──▶ ViewSink.latest ──▶ view thread (≥ 30 Hz)
                                                                        └─ server.atomic(): scene,
                                                                           gizmo, panels
    viser's event loop / thread pool ──▶ callbacks (keys, buttons, gizmo, connect/disconnect)
                                           └─▶ TeachSession (hand target, waypoints, recording)

Viser is a view: it never sees every tick and never logs data; a slow or closed browser only
makes viser drop intermediate states. One client holds control (it entered the token printed
in the terminal, or opened the terminal's link that carries it); it alone moves the hand, marks
waypoints, records, changes parameters. Every
client may press STOP. When the holder disconnects, the hand is released and the robot halted;
so too when its connection goes silent (:mod:`teachapp.webapp.liveness`: a ping every 25 ms,
the pong due within 60 ms) — then the holder must take control again.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import viser

from teachapp.control.params import ControllerParams
from teachapp.errors import TeachappError
from teachapp.geometry.rotation import xyzw_to_wxyz
from teachapp.recording.records import ActionKind, EventRecord, WaypointAction
from teachapp.runtime.loop import ENABLE_EVENT_KIND, MAX_PART_MASS_KG
from teachapp.webapp.access import ControlGate, TokenLike
from teachapp.webapp.camera import frame_box, set_initial_camera
from teachapp.webapp.commands import KeyCommands
from teachapp.webapp.ghost import GhostRobot
from teachapp.webapp.gui import (
    LivePlot,
    ParamsPanel,
    SingularityGauges,
    StatusPanel,
    legend_markdown,
    notify,
)
from teachapp.webapp.label_panel import LabelPanel
from teachapp.webapp.liveness import PING_PERIOD_S, PONG_DEADLINE_S, LivenessWatchdog
from teachapp.webapp.program_panel import ProgramPanel
from teachapp.webapp.recordings_panel import RecordingsPanel
from teachapp.webapp.robot_model import view_urdf
from teachapp.webapp.scene import RobotScene
from teachapp.webapp.session import TeachSession, serve_default_params
from teachapp.webapp.url_token import token_from_url

VIEW_RATE_HZ = 40.0  # [Hz] 3D updates (viser sends at most ~60 batches/s)
PANEL_EVERY = 8  # status and gauges every 8th view frame (5 Hz)
PLOT_EVERY = 16  # the plot every 16th view frame (2.5 Hz)
GIZMO_SCALE = 0.3  # [m]
CAMERA_RESTORE_S = 0.3  # [s] after the last W trigger, the camera goes back (see _on_key)
CAMERA_RESTORE_RETRIES = 8  # waits of CAMERA_RESTORE_S for the browser to report its camera


@dataclass
class ClientPanel:
    """The per-browser panels: role, token input, take/release buttons; the page's shadows."""

    role: viser.GuiMarkdownHandle
    token: viser.GuiInputHandle[str] | None
    take: viser.GuiButtonHandle
    release: viser.GuiButtonHandle
    shadows: viser.GuiCheckboxHandle


@dataclass
class CameraPin:
    """A client's camera when W went down (see :meth:`TeachApp._on_key`)."""

    position: np.ndarray
    look_at: np.ndarray
    timer: threading.Timer | None = None
    retries: int = 0


@dataclass
class ViewStats:
    """Counters of the view thread (for the benchmark and tests)."""

    frames: int = 0
    started_s: float = field(default_factory=time.perf_counter)
    last_frame_s: float = 0.0

    def rate_hz(self) -> float:
        dt = self.last_frame_s - self.started_s
        return self.frames / dt if dt > 0 else 0.0


class TeachApp:
    """Everything on the page of ``teachapp serve``, on a running :class:`TeachSession`."""

    def __init__(
        self,
        server: viser.ViserServer,
        session: TeachSession,
        *,
        token: TokenLike | None,
        view_rate_hz: float = VIEW_RATE_HZ,
        replay_host: str = "127.0.0.1",
        liveness_period_s: float = PING_PERIOD_S,
        liveness_deadline_s: float = PONG_DEADLINE_S,
        robot_notice: str = "",
    ) -> None:
        """``robot_notice``: a line about the robot the page always shows (StatusPanel)."""
        self.robot_notice = robot_notice
        self.server = server
        self.session = session
        self.gate = ControlGate(token)
        self.needs_token = token is not None
        self.view_rate_hz = float(view_rate_hz)
        self.stats = ViewStats()
        self._dragging = False
        self._panels: dict[int, ClientPanel] = {}
        self._camera_pins: dict[int, CameraPin] = {}
        self._pins_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._replay_host = replay_host
        self._lost_why: dict[int, str] = {}
        self.liveness = LivenessWatchdog(
            server,
            holder=lambda: self.gate.holder,
            on_lost=self.operator_lost,
            period_s=liveness_period_s,
            deadline_s=liveness_deadline_s,
        )
        params = session.params
        server.gui.configure_theme(control_width="large", dark_mode=False)
        self._framed = False  # the first tick sets the first view (see draw)
        urdf = view_urdf(session.desc)
        self.scene = RobotScene(
            server,
            session.desc,
            urdf,
            r_inner_m=params.r_inner_m,
            r_outer_m=params.r_outer_m,
        )
        self.gizmo = server.scene.add_transform_controls(
            "/hand", scale=GIZMO_SCALE, depth_test=False, line_width=3.0
        )
        self.hand_target = server.scene.add_icosphere(
            "/hand_target", radius=0.025, color=(220, 30, 30), visible=False
        )
        self.hand_spring = server.scene.add_line_segments(
            "/hand_spring", np.zeros((1, 2, 3)), (220, 30, 30), thickness=0.006, visible=False
        )
        self.gizmo.on_update(self._on_gizmo)
        self.ghost = GhostRobot(server, session.desc, urdf)
        self._build_gui()
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)

    # --- GUI ------------------------------------------------------------------------------
    def _build_gui(self) -> None:
        gui = self.server.gui
        with gui.add_folder("Teach", order=1):
            self.task = gui.add_text("Task name", "", hint="Name of the recording (R)")
            self.status = StatusPanel(gui, notice=self.robot_notice)
            self.commands = KeyCommands(
                self.server,
                gui,
                {
                    "waypoint": self.on_waypoint,
                    "gripper": self.on_gripper,
                    "record": self.on_record,
                    "undo": self.on_undo,
                    "stop": self.on_stop,
                    "reset": self.on_reset,
                },
                on_key=self._on_key,
            )
            self.zero_ft_button = gui.add_button(
                "Zero FT sensor",
                icon=viser.Icon.SCALE,
                hint="Tare the force-torque sensor (hand released, nobody touching the tool).",
            )

            def on_zero_click(event: Any) -> None:
                self.on_zero_ft(event.client_id, event.client)

            self.zero_ft_button.on_click(on_zero_click)
        with gui.add_folder("Task actions", order=1):
            self._build_action_gui(gui)
        with gui.add_folder("Singularities", order=2):
            self.gauges = SingularityGauges(gui)
        with gui.add_folder("Live plot", order=3):
            self.plot = LivePlot(gui)
        with gui.add_folder("Arrows and colours", order=4):
            gui.add_markdown(legend_markdown())
        with gui.add_folder("Parameters (Table 1)", order=5, expand_by_default=False):
            self.params_panel = ParamsPanel(
                gui,
                self.session.params,
                on_apply=self._on_params,
                on_error=self._on_params_error,
                defaults=serve_default_params(),
            )
        self.label_panel = LabelPanel(gui, may_act=self._may_act, order=5.5)  # after a stop
        with gui.add_folder("Program", order=5.6, expand_by_default=False):
            self.program = ProgramPanel(
                gui,
                directory=self.session.recordings_dir,
                desc=self.session.desc,
                may_act=self._may_act,
                notify=notify,
                current_tick=self.session.last_tick,
                params=lambda: self.session.params,
                ghost=self.ghost,
                runner=self.session,
            )
        with gui.add_folder("Recordings", order=6):
            self.recordings = RecordingsPanel(
                self.server,
                gui,
                self.session.recordings_dir,
                may_act=self._may_act,
                replay_host=self._replay_host,
            )

    def _on_connect(self, client: viser.ClientHandle) -> None:
        with client.gui.add_folder("Control", order=0):
            role = client.gui.add_markdown(self._role_text(client.client_id))
            token = (
                client.gui.add_text("Token", "", hint="The token printed in the terminal")
                if self.needs_token
                else None
            )
            take = client.gui.add_button("Take control", icon=viser.Icon.LOCK_OPEN)
            release = client.gui.add_button("Release control", icon=viser.Icon.LOCK)
        with client.gui.add_folder("View", order=7, expand_by_default=False):
            shadows = client.gui.add_checkbox(
                "Shadows",
                False,
                hint="This page only: the robot casts shadows. Without a GPU the browser then "
                "draws about half as many frames and answers keys later.",
            )
        panel = ClientPanel(role, token, take, release, shadows)
        self._panels[client.client_id] = panel

        def on_take(_event: Any) -> None:
            self.take_control(client.client_id, panel_token(panel), client)

        take.on_click(on_take)
        release.on_click(lambda e: self.release_control(client.client_id))

        def on_shadows(_event: Any) -> None:
            client.scene.configure_default_lights(enabled=True, cast_shadow=shadows.value)

        shadows.on_update(on_shadows)
        if self.needs_token:  # the one-click link: the token in the page's URL
            threading.Thread(
                target=self.take_control_from_url,
                args=(client,),
                name="teachapp-url-token",
                daemon=True,
            ).start()

    def take_control_from_url(self, client: viser.ClientHandle) -> bool:
        """Take control with the token in the page's URL (``?token=…``,
        :mod:`teachapp.webapp.url_token`), if it carries one; a wrong one is told like a
        wrongly typed token. Blocks until the page answers (up to
        :data:`~teachapp.webapp.url_token.READ_TIMEOUT_S`): a thread of its own, so that
        neither viser's event loop nor its small thread pool waits."""
        text = token_from_url(client)
        if not text or client.client_id not in self._panels:
            return False
        return self.take_control(client.client_id, text, client)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        self._panels.pop(client.client_id, None)
        self._lost_why.pop(client.client_id, None)
        self.operator_lost(client.client_id, "")

    def operator_lost(self, client_id: int, why: str) -> bool:
        """The holder is gone: its page closed (``why=""``) or its connection went silent
        (``why`` says how; called by the liveness watchdog on viser's event loop). Release the
        gate, let go and halt now (the next tick commands zero); the others are told. True if
        ``client_id`` held control."""
        if not self.gate.release(client_id):
            return False
        self._dragging = False
        self.session.stop()
        if why:
            self._lost_why[client_id] = why
            print(
                f"teachapp: operator's browser ({client_id}) lost: {why}; "
                "hand released, robot halted",
                flush=True,
            )
            body = f"{why}. Hand released, robot halted; take control again to continue."
            for client in list(self.server.get_clients().values()):
                notify(client, "Operator connection lost", body, "red", 10.0)
        self._refresh_roles()
        what = f"operator's browser lost: {why}" if why else "operator's page closed"
        try:  # into the recording, if one runs: why the demonstration stopped here
            self.session.log_event("operator_lost", f"{what}; hand released, robot halted")
        except Exception:  # the control process is gone: nothing moves anyway
            pass
        return True

    def _role_text(self, client_id: int) -> str:
        holder = self.gate.holder
        if holder == client_id:
            return "**You hold control**: drag the gizmo at the tool, use the keys."
        how = "Enter the token shown in the terminal and " if self.needs_token else ""
        other = "Another browser holds control. " if holder is not None else ""
        why = self._lost_why.get(client_id)
        lost = f"Control was released: {why}. " if why else ""
        return f"**Watching.** {lost}{other}{how}press *Take control* to guide the robot."

    def _refresh_roles(self) -> None:
        for cid, panel in list(self._panels.items()):
            text = self._role_text(cid)
            if panel.role.content != text:
                panel.role.content = text

    # --- control gate ---------------------------------------------------------------------
    def take_control(self, client_id: int, text: str = "", client: Any = None) -> bool:
        """Give control to ``client_id`` if ``text`` is the token; the previous holder's hand
        is released."""
        previous = self.gate.holder
        if not self.gate.take(client_id, text):
            notify(client, "Wrong token", "Type the token printed in the terminal.", "red")
            return False
        if previous is not None and previous != client_id:
            self._dragging = False
            self.session.release_hand()
        self._lost_why.pop(client_id, None)
        self._refresh_roles()
        notify(client, "You hold control", "Drag the gizmo; W, R, U, Space, P.", "green")
        return True

    def release_control(self, client_id: int) -> None:
        if self.gate.release(client_id):
            self._dragging = False
            self.session.release_hand()
            self._refresh_roles()

    def _may_act(self, client_id: int | None, client: Any) -> bool:
        if self.gate.holds(client_id):
            return True
        notify(client, "Watching only", "Take control first (token in the terminal).", "yellow")
        return False

    # --- viser's own W key ----------------------------------------------------------------
    def _on_key(self, key: str, client: Any) -> None:
        """viser's client also moves the camera forward while W is held (its WASD camera keys);
        on this page W marks waypoints, so the camera is put back where it was when W went
        down, :data:`CAMERA_RESTORE_S` after the last trigger (key repeats keep postponing)."""
        if key != "waypoint" or client is None or not hasattr(client, "camera"):
            return
        with self._pins_lock:
            pin = self._camera_pins.get(client.client_id)
            if pin is None:
                cam = client.camera
                pin = CameraPin(np.array(cam.position), np.array(cam.look_at))
                self._camera_pins[client.client_id] = pin
            if pin.timer is not None:
                pin.timer.cancel()
            pin.timer = threading.Timer(CAMERA_RESTORE_S, self._restore_camera, (client,))
            pin.timer.daemon = True
            pin.timer.start()

    def _restore_camera(self, client: Any) -> None:
        with self._pins_lock:
            pin = self._camera_pins.get(client.client_id)
            if pin is None:
                return
            try:
                cam = client.camera
                unmoved = np.allclose(cam.position, pin.position) and np.allclose(
                    cam.look_at, pin.look_at
                )
            except Exception:
                unmoved = False
            if unmoved and pin.retries < CAMERA_RESTORE_RETRIES:
                # The browser has not reported the moved camera yet (slow frames): try again.
                pin.retries += 1
                pin.timer = threading.Timer(CAMERA_RESTORE_S, self._restore_camera, (client,))
                pin.timer.daemon = True
                pin.timer.start()
                return
            self._camera_pins.pop(client.client_id, None)
        if unmoved or client.client_id not in self.server.get_clients():
            return  # nothing to undo, or the client left meanwhile
        try:
            client.camera.position = tuple(float(v) for v in pin.position)
            client.camera.look_at = tuple(float(v) for v in pin.look_at)
        except Exception:  # the client left meanwhile
            pass

    def _build_action_gui(self, gui: Any) -> None:
        """Part mass, and the buttons that add a wait or a set-output waypoint."""
        self.part_mass_kg = 0.0
        """The part mass the control loop was given [kg] (0: none declared)."""
        self.part_mass = gui.add_number(
            "Part mass [kg]",
            0.0,
            min=0.0,
            max=MAX_PART_MASS_KG,
            step=0.1,
            hint="The payload while the gripper is closed (else: zero the FT sensor hands-off).",
        )
        self.wait_s = gui.add_number("Wait [s]", 1.0, min=0.0, max=3600.0, step=0.1)
        self.add_wait_button = gui.add_button("Add wait", icon=viser.Icon.CLOCK)
        self.output_target = gui.add_dropdown("Output", ("tool", "cabinet"), initial_value="tool")
        self.output_index = gui.add_number("Output index", 0, min=0, max=7, step=1)
        self.output_value = gui.add_checkbox("Output value", True)
        self.add_output_button = gui.add_button("Add set output", icon=viser.Icon.PLUG)

        def on_mass(event: Any) -> None:
            if event.client_id is None:  # the page showing the declared mass again
                return
            self.on_part_mass(event.client_id, event.client, self.part_mass.value)

        def on_wait(event: Any) -> None:
            action = WaypointAction(ActionKind.WAIT, wait_s=float(self.wait_s.value))
            self.on_action(event.client_id, event.client, action)

        def on_output(event: Any) -> None:
            action = WaypointAction(
                ActionKind.SET_OUTPUT,
                output_target=str(self.output_target.value),
                output_index=int(self.output_index.value),
                output_value=bool(self.output_value.value),
            )
            self.on_action(event.client_id, event.client, action)

        self.part_mass.on_update(on_mass)
        self.add_wait_button.on_click(on_wait)
        self.add_output_button.on_click(on_output)

    # --- actions (keys and buttons) -------------------------------------------------------
    def on_gripper(self, client_id: int | None, client: Any) -> None:
        """G: toggle the gripper at the current pose (a waypoint carrying the action)."""
        if not self._may_act(client_id, client):
            return
        try:
            wp = self.session.toggle_gripper()
        except TeachappError as exc:
            notify(client, "Gripper", str(exc), "red")
            return
        self.scene.add_waypoint(wp)
        what = wp.action.describe()
        if wp.action.kind is ActionKind.GRIPPER_CLOSE and self.part_mass_kg <= 0.0:
            notify(
                client,
                f"Waypoint #{wp.index + 1}: {what}",
                "No part mass declared: let go of the arm and zero the FT sensor (hands off).",
                "yellow",
                4.0,
            )
            return
        notify(client, f"Waypoint #{wp.index + 1}: {what}", "At the current pose.", "blue", 1.5)

    def on_action(self, client_id: int | None, client: Any, action: WaypointAction) -> None:
        """Add wait / Add set output: a waypoint carrying the action at the current pose."""
        if not self._may_act(client_id, client):
            return
        try:
            wp = self.session.mark_action(action)
        except (TeachappError, ValueError) as exc:
            notify(client, "Action refused", str(exc), "red")
            return
        self.scene.add_waypoint(wp)
        notify(client, f"Waypoint #{wp.index + 1}: {action.describe()}", "", "blue", 1.5)

    def on_part_mass(self, client_id: int | None, client: Any, mass_kg: Any) -> bool:
        """*Part mass [kg]* (holder only): declare the part's mass to the control loop (the
        payload while the gripper is closed; a recording started afterwards keeps it). A
        value that is not a number in [0, :data:`MAX_PART_MASS_KG`] kg, a watcher's input or
        a change while recording is refused with a toast; the input shows the declared mass
        again. True if the mass was declared."""
        try:
            mass = float(mass_kg)
        except (TypeError, ValueError):
            mass = math.nan
        if not self._may_act(client_id, client):
            self._show_part_mass()
            return False
        if not (math.isfinite(mass) and 0.0 <= mass <= MAX_PART_MASS_KG):
            notify(
                client,
                "Part mass refused",
                f"the part mass must be a number from 0 to {MAX_PART_MASS_KG:g} kg, "
                f"not {mass_kg!r}",
                "red",
            )
            self._show_part_mass()
            return False
        try:
            self.session.set_part_mass(mass)
        except (TeachappError, ValueError) as exc:
            notify(client, "Part mass refused", str(exc), "red")
            self._show_part_mass()
            return False
        self.part_mass_kg = mass
        notify(client, "Part mass declared", f"{mass:g} kg while the gripper is closed.", "blue")
        return True

    def _show_part_mass(self) -> None:
        """The input shows the mass the control loop has (after a refused input)."""
        if self.part_mass.value != self.part_mass_kg:
            self.part_mass.value = self.part_mass_kg

    def on_waypoint(self, client_id: int | None, client: Any) -> None:
        if not self._may_act(client_id, client):
            return
        wp = self.session.mark_waypoint()
        self.scene.add_waypoint(wp)
        notify(client, f"Waypoint #{wp.index + 1}", "Stored at the current pose.", "blue", 1.5)

    def on_undo(self, client_id: int | None, client: Any) -> None:
        if not self._may_act(client_id, client):
            return
        index = self.session.remove_last_waypoint()
        if index is None:
            notify(client, "No waypoint", "There is no waypoint to remove.", "yellow", 1.5)
            return
        self.scene.remove_waypoint(index)
        notify(client, f"Waypoint #{index + 1} removed", "Kept in the recording's history.")

    def on_record(self, client_id: int | None, client: Any) -> None:
        if not self._may_act(client_id, client):
            return
        try:
            if self.session.recording_path is None:
                path = self.session.start_recording(self.task.value)
                self.scene.clear_waypoints()
                notify(client, "Recording", f"→ {path.name}", "red", 2.0)
            else:
                final = self.session.stop_recording()
                self.recordings.refresh()
                if final is not None:
                    self.label_panel.show_for(final, self.task.value)
                self.program.refresh_sources()
                name = final.name if final is not None else "?"
                notify(client, "Recording saved", name, "green", 3.0)
        except TeachappError as exc:
            notify(client, "Recording failed", str(exc), "red")

    def on_stop(self, client_id: int | None, client: Any) -> None:
        """STOP is allowed from every browser."""
        self._dragging = False
        self.session.stop()  # also ends a program run
        self.program.stop_preview()
        notify(client, "Stopped", "Hand released, robot halted.", "red", 2.0)

    def on_reset(self, client_id: int | None, client: Any) -> None:
        if not self._may_act(client_id, client):
            return
        try:
            self.session.reset_protective_stop()
        except TeachappError as exc:
            notify(client, "Reset refused", str(exc), "red")
            return
        notify(client, "Protective stop reset", "The robot may move again.", "green", 2.0)

    def on_zero_ft(self, client_id: int | None, client: Any) -> EventRecord | None:
        """Zero FT sensor (holder only): the last raw reading becomes the bias; the ``bias``
        event goes to the recording; the toast shows the bias removed [N, N·m]."""
        if not self._may_act(client_id, client):
            return None
        try:
            event = self.session.zero_ft_bias()
        except TeachappError as exc:
            notify(client, "Zeroing refused", str(exc), "red")
            return None
        notify(client, "FT sensor zeroed", bias_text(self.session.bias_sensor), "green", 5.0)
        return event

    def _on_params(self, params: ControllerParams, event: Any) -> None:
        if not self._may_act(event.client_id, event.client):
            self.params_panel.show(self.session.params)
            return
        self.session.set_params(params)
        self.scene.set_radii(params.r_inner_m, params.r_outer_m)
        notify(event.client, "Parameters applied", "From the next control tick on.", "green", 2)

    def _on_params_error(self, message: str, event: Any) -> None:
        notify(event.client, "Invalid parameter", message, "red")

    # --- the hand -------------------------------------------------------------------------
    async def _on_gizmo(self, event: Any) -> None:
        """viser's gizmo callback (a ``TransformControlsEvent``): :meth:`drag_hand` with its
        fields, nothing else."""
        self.drag_hand(
            event.client_id, event.target.position, event.target.wxyz, event.phase, event.client
        )

    def drag_hand(
        self,
        client_id: int | None,
        position_world_m: Any,
        wxyz: Any | None,
        phase: str,
        client: Any = None,
    ) -> bool:
        """What a gizmo event does: the one code path of the page's gizmo and of scripts.

        ``phase``: viser's ``"start"``, ``"update"`` or ``"end"`` of a drag. The gizmo's
        position [m] and orientation ``wxyz`` (viser's order w, x, y, z; ``None``: a
        position-only target, no torque) in Σ_W become the spring hand's target, whose
        orientation the hand model takes as (x, y, z, w). Only the holder drags; anyone else
        gets a toast at the start of a drag. Returns whether the event was the holder's."""
        if not self.gate.holds(client_id):
            if phase == "start":
                notify(client, "Watching only", "Take control to guide the robot.", "yellow")
            return False
        if phase == "end":
            self._dragging = False
            self.session.release_hand()
            return True
        if phase == "start" or not self._dragging:
            self.session.grab_hand()
        self._dragging = True
        quat_xyzw = None
        if wxyz is not None:
            w, x, y, z = (float(v) for v in wxyz)
            quat_xyzw = np.array([x, y, z, w])
        self.session.set_hand_target(np.asarray(position_world_m, dtype=float), quat_xyzw)
        return True

    # --- the view thread ------------------------------------------------------------------
    def start(self) -> None:
        """Start the view thread and the liveness watchdog."""
        self.liveness.start()
        if self._thread is not None:
            return
        self._stop.clear()
        self.stats = ViewStats()
        self._thread = threading.Thread(target=self._view_loop, name="teachapp-view", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self.liveness.stop()
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def _view_loop(self) -> None:
        period = 1.0 / self.view_rate_hz
        next_t = time.perf_counter()
        last_tick: Any = None
        frame = 0
        told_error = False
        while not self._stop.is_set():
            if not told_error and self.session.error is not None:
                told_error = True  # every page says so: what it shows is frozen from here on
                for client in list(self.server.get_clients().values()):
                    notify(client, "Control stopped", str(self.session.error), "red", None)
            failure = self.session.take_recording_failure()
            if failure is not None:  # the disk is full or the folder gone: the robot halted
                print(f"teachapp: {failure.text}", flush=True)
                for client in list(self.server.get_clients().values()):
                    notify(client, "Recording stopped", failure.text, "red", None)
                try:  # its .part is listed, to recover
                    self.recordings.refresh()
                except Exception as exc:
                    print(f"teachapp: recordings list not refreshed: {exc!r}")
            tick = self.session.view.latest
            if tick is not None and tick is not last_tick:
                try:
                    self.draw(tick, panels=frame % PANEL_EVERY == 0, plot=frame % PLOT_EVERY == 0)
                except Exception as exc:  # the view must never die silently mid-demo
                    print(f"teachapp: view update failed: {exc!r}")
                last_tick = tick
                frame += 1
                self.stats.frames += 1
                self.stats.last_frame_s = time.perf_counter()
            next_t += period
            delay = next_t - time.perf_counter()
            if delay < -period:  # fell behind (machine busy): skip, do not catch up
                next_t = time.perf_counter()
                delay = 0.0
            self._stop.wait(max(delay, 0.0))

    def draw(self, tick: Any, *, panels: bool = True, plot: bool = True) -> None:
        """One view frame from one tick (called by the view thread)."""
        if not self._framed:  # pages that open from now on frame the robot where it is
            self._framed = True
            set_initial_camera(self.server, frame_box(*self.scene.extent_world(tick)))
        with self.server.atomic():
            self.scene.update(tick)
            self.scene.set_part(self.session.part_position_world_m)
            if not self._dragging:
                self.gizmo.position = np.asarray(tick.tcp_position_world_m, dtype=float)
                self.gizmo.wxyz = xyzw_to_wxyz(np.asarray(tick.tcp_quat_world_xyzw))
            target = self.session.hand.target(tick.t_ns * 1e-9)
            if target is not None:
                p = np.asarray(target[0], dtype=float)
                self.hand_target.position = p
                self.hand_spring.points = np.stack((tick.tcp_position_world_m, p))[None]
            if self.hand_target.visible != (target is not None):
                self.hand_target.visible = target is not None
                self.hand_spring.visible = target is not None
        if panels:
            rec = self.session.recording_path
            self.status.update(
                tick,
                recording=rec.name if rec is not None else "",
                n_waypoints=len(self.scene.waypoint_nodes),
                stop_text=self.session.last_event_text.get("protective_stop", ""),
                enable_text=self.session.last_event_text.get(ENABLE_EVENT_KIND, ""),
            )
            self.gauges.update(tick, self.session.params)
        if plot:
            self.plot.update(self.session.view.history())


def bias_text(bias_sensor: Any) -> str:
    """The bias removed, for a toast or the terminal: force [N] and torque [N·m] in Σ_S."""
    if bias_sensor is None:
        return "no bias"
    b = [float(v) for v in bias_sensor]
    f = ", ".join(f"{v:+.2f}" for v in b[:3])
    tau = ", ".join(f"{v:+.3f}" for v in b[3:])
    return f"removed f = ({f}) N, τ = ({tau}) N·m (sensor frame)"


def panel_token(panel: ClientPanel) -> str:
    return panel.token.value if panel.token is not None else ""


__all__ = ["TeachApp", "bias_text", "notify"]
