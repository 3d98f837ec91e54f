"""The page on a recording: play, pause, seek on a timeline, speed.

Example::

    teachapp replay recordings/pick.mcap          # calls serve_replay(path)

The robot, the zone circles, the arrows and the waypoints are drawn exactly as recorded, by the
same :class:`teachapp.webapp.scene.RobotScene` as the live page, from the recording's own URDF
(``/robot_description``) and parameters. Waypoints appear when they were marked and disappear
when they were withdrawn (:func:`teachapp.recording.standing.standing_waypoints`).
"""

from __future__ import annotations

import bisect
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import viser

from teachapp.control.params import zone_radii_m
from teachapp.errors import RecordingError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.records import EventRecord, TickRecord, WaypointRecord
from teachapp.recording.standing import WaypointRemoval, standing_waypoints
from teachapp.webapp.camera import frame_box, set_initial_camera
from teachapp.webapp.gui import legend_markdown
from teachapp.webapp.robot_model import urdf_from_text, view_urdf
from teachapp.webapp.scene import MODE_LABELS, RobotScene

PLAY_RATE_HZ = 30.0  # [Hz] frames drawn while playing
SPEEDS = ("0.25", "0.5", "1", "2", "4")


class Timeline:
    """A recording as a function of playback time t [s] (0 = first tick)."""

    def __init__(
        self,
        ticks: list[TickRecord],
        waypoints: list[WaypointRecord],
        events: list[EventRecord],
        removals: Sequence[WaypointRemoval],
    ) -> None:
        if not ticks:
            raise RecordingError("the recording has no ticks: nothing to replay")
        self.ticks = ticks
        self.t0_ns = ticks[0].t_ns
        self._t_ns = [t.t_ns for t in ticks]
        self.waypoints = sorted(waypoints, key=lambda w: w.t_ns)
        self.events = sorted(events, key=lambda e: e.t_ns)
        self.removals = list(removals)
        """The withdrawals (``LoadedRecording.removals``)."""

    @property
    def duration_s(self) -> float:
        return (self._t_ns[-1] - self.t0_ns) * 1e-9

    def tick_at(self, t_s: float) -> TickRecord:
        """The last tick at or before playback time ``t_s`` (clamped to the recording)."""
        t_ns = self.t0_ns + round(t_s * 1e9)
        i = bisect.bisect_right(self._t_ns, t_ns) - 1
        return self.ticks[min(max(i, 0), len(self.ticks) - 1)]

    def waypoints_at(self, t_s: float) -> list[WaypointRecord]:
        """Waypoints marked at or before ``t_s`` and not withdrawn by then."""
        t_ns = self.t0_ns + round(t_s * 1e9)
        return standing_waypoints(self.waypoints, self.removals, until_t_ns=t_ns)

    def events_at(self, t_s: float, n: int = 5) -> list[EventRecord]:
        """The last ``n`` events at or before ``t_s``."""
        t_ns = self.t0_ns + round(t_s * 1e9)
        return [e for e in self.events if e.t_ns <= t_ns][-n:]


def scene_for_recording(server: viser.ViserServer, rec: object) -> tuple[RobotScene, Timeline]:
    """The scene (recorded URDF and radii) and the timeline of a loaded recording."""
    from teachapp.recording.reader import LoadedRecording

    if not isinstance(rec, LoadedRecording):  # pragma: no cover - defensive
        raise TypeError("expected a LoadedRecording")
    timeline = Timeline(rec.ticks, rec.waypoints, rec.events, rec.removals)
    try:
        desc = rec.description()
    except RecordingError:
        desc = RobotDescription()
    urdf = urdf_from_text(rec.urdf) if rec.urdf else view_urdf(desc)
    r_inner_m, r_outer_m = zone_radii_m(rec.params_dict())
    scene = RobotScene(server, desc, urdf, r_inner_m=r_inner_m, r_outer_m=r_outer_m)
    return scene, timeline


def draw_base_path(scene: RobotScene, timeline: Timeline) -> None:
    """The base's whole recorded path on the floor (at most ~2000 points)."""
    step = max(1, len(timeline.ticks) // 2000)
    pts = np.array(
        [[t.base_pose_world[0], t.base_pose_world[1], 0.005] for t in timeline.ticks[::step]]
    )
    scene.set_path(pts)


def sync_waypoints(scene: RobotScene, wanted: list[WaypointRecord]) -> None:
    """Show exactly the waypoints ``wanted`` (add the missing, remove the others)."""
    want = {w.index: w for w in wanted}
    for index in list(scene.waypoint_nodes):
        if index not in want:
            scene.remove_waypoint(index)
    for index, wp in want.items():
        if index not in scene.waypoint_nodes:
            scene.add_waypoint(wp)


class ReplayApp:
    """A viser page that plays one recording."""

    def __init__(
        self, path: Path, *, host: str = "127.0.0.1", port: int = 8080, verbose: bool = False
    ) -> None:
        from teachapp.recording.reader import load_recording

        self.path = Path(path)
        rec = load_recording(self.path)
        self.server = viser.ViserServer(host=host, port=port, verbose=verbose)
        try:
            self.scene, self.timeline = scene_for_recording(self.server, rec)
        except BaseException:
            self.server.stop()
            raise
        draw_base_path(self.scene, self.timeline)
        self.t_s = 0.0
        self.playing = False
        self.speed = 1.0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._setting = False
        self._build_gui()
        self.draw()

    def _build_gui(self) -> None:
        gui = self.server.gui
        gui.configure_theme(control_width="large", dark_mode=False)
        if self.timeline.ticks:
            set_initial_camera(
                self.server, frame_box(*self.scene.extent_world(self.timeline.ticks[0]))
            )
        with gui.add_folder("Replay"):
            gui.add_markdown(f"**{self.path.name}** · {self.timeline.duration_s:.1f} s")
            self.play_button = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY)
            self.pause_button = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
            self.slider = gui.add_slider(
                "Time [s]",
                min=0.0,
                max=max(self.timeline.duration_s, 0.01),
                step=0.01,
                initial_value=0.0,
            )
            self.speed_input = gui.add_dropdown("Speed", SPEEDS, initial_value="1")
            self.info = gui.add_markdown("")
        with gui.add_folder("Arrows and colours"):
            gui.add_markdown(legend_markdown())
        self.play_button.on_click(lambda _e: self.play())
        self.pause_button.on_click(lambda _e: self.pause())
        self.speed_input.on_update(lambda _e: self.set_speed(float(self.speed_input.value)))

        @self.slider.on_update
        def _(_event: object) -> None:
            if not self._setting:
                self.seek(float(self.slider.value))

    @property
    def url(self) -> str:
        host = self.server.get_host()
        return f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{self.server.get_port()}"

    def play(self) -> None:
        if self.t_s >= self.timeline.duration_s:
            self.t_s = 0.0
        self.playing = True

    def pause(self) -> None:
        self.playing = False

    def set_speed(self, speed: float) -> None:
        if not speed > 0:
            raise RecordingError("replay speed must be positive")
        self.speed = speed

    def seek(self, t_s: float) -> None:
        """Jump to playback time ``t_s`` [s] (clamped) and draw it."""
        with self._lock:
            self.t_s = min(max(t_s, 0.0), self.timeline.duration_s)
        self.draw()

    def draw(self) -> None:
        """Draw the recording at :attr:`t_s`."""
        tick = self.timeline.tick_at(self.t_s)
        with self.server.atomic():
            self.scene.update(tick, trail=False)
            sync_waypoints(self.scene, self.timeline.waypoints_at(self.t_s))
            self._setting = True
            try:
                self.slider.value = round(self.t_s, 2)  # type: ignore[misc]
            finally:
                self._setting = False
            events = "  \n".join(e.text for e in self.timeline.events_at(self.t_s, 4))
            self.info.content = (
                f"t = {self.t_s:.2f} s · {MODE_LABELS.get(tick.mode, tick.mode)} · "
                f"|f_ext| = {float(np.linalg.norm(tick.wrench_ext_base[:3])):.1f} N  \n{events}"
            )

    def start(self) -> None:
        """Start the playback thread (the page is served from construction on)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="teachapp-replay", daemon=True)
            self._thread.start()

    def _run(self) -> None:
        period = 1.0 / PLAY_RATE_HZ
        last = time.perf_counter()
        while not self._stop.wait(period):
            now = time.perf_counter()
            dt, last = now - last, now
            if not self.playing:
                continue
            with self._lock:
                self.t_s = min(self.t_s + dt * self.speed, self.timeline.duration_s)
                if self.t_s >= self.timeline.duration_s:
                    self.playing = False
            self.draw()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self.server.stop()


def serve_replay(path: Path, *, host: str = "127.0.0.1", port: int = 8080) -> None:
    """Serve the replay page of ``path`` until Ctrl-C (``teachapp replay FILE``)."""
    from teachapp.safety.access import is_loopback_host

    if not is_loopback_host(host):
        print(f"warning: the replay of {Path(path).name} is open to the network on {host}")
    app = ReplayApp(Path(path), host=host, port=port)
    app.start()
    print(f"teachapp: replay of {Path(path).name} at {app.url} (Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        app.stop()
