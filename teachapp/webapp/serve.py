"""``teachapp serve``: the simulated robot under the controller, and the teaching page.

Example::

    teachapp serve                      # http://127.0.0.1:8080, recordings into recordings/
    teachapp serve --model ur10 --port 8090 --recordings demos/ --params my_params.toml
    teachapp serve --no-zero-bias       # do not tare the force-torque sensor at start

The guards use the ``"barrier"`` profile unless ``--params`` sets ``guard_profile``
(:func:`teachapp.webapp.session.serve_params`); the sensor is tared at start (hand released).

:func:`start_teach_server` builds everything and returns a running :class:`TeachServer`
(used by the CLI, the tests and the benchmark); :func:`serve` runs it until Ctrl-C.
"""

from __future__ import annotations

import contextlib
import gc
import io
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import viser

from teachapp.control.params import ControllerParams
from teachapp.errors import InvalidInputError, RobotError, SafetyFault
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.recording.records import EventRecord
from teachapp.robot.backend import RobotBackend
from teachapp.safety.access import bind_warning, is_loopback_host
from teachapp.safety.config import SafetyConfig
from teachapp.webapp.access import TokenLike, generate_token, token_text
from teachapp.webapp.app import TeachApp, bias_text
from teachapp.webapp.liveness import PONG_DEADLINE_S
from teachapp.webapp.session import (
    DEFAULT_RATE_HZ,
    TeachSession,
    serve_default_params,
    serve_params,
)
from teachapp.webapp.url_token import control_link

if TYPE_CHECKING:
    from teachapp.live.foxglove_transport import FoxgloveOptions
    from teachapp.live.zenoh_transport import ZenohOptions

FIRST_READING_TIMEOUT_S = 2.0  # [s] longest wait for the first sensor reading (tare at start)


def check_host(host: str, *, allow_remote: bool) -> str | None:
    """Validate the bind address; returns a warning to print, or None.

    Binding anything but a loopback address exposes the robot to the network: it needs
    ``allow_remote`` (``--allow-remote``), and even then prints a warning
    (:func:`teachapp.safety.access.bind_warning`).
    """
    if is_loopback_host(host):
        return None
    if not allow_remote:
        raise InvalidInputError(
            f"--host {host} would let other machines reach the robot; the default is 127.0.0.1. "
            "Pass --allow-remote as well if you mean it (only the token holder can move the robot)"
        )
    return bind_warning(host)


@dataclass
class TeachServer:
    """A running teaching page: server, session (control process), app (view thread)."""

    server: viser.ViserServer
    session: TeachSession
    app: TeachApp
    token: TokenLike | None
    bias_event: EventRecord | None = None
    """The ``bias`` event of the tare at start (``zero_bias=True``), else None."""

    @property
    def url(self) -> str:
        host = self.server.get_host()
        shown = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
        if ":" in shown:
            shown = f"[{shown}]"
        return f"http://{shown}:{self.server.get_port()}"

    @property
    def control_url(self) -> str:
        """:attr:`url` with the token in it: control in one click (:mod:`~.url_token`)."""
        if self.token is None:
            return self.url
        return control_link(self.url, token_text(self.token))

    def close(self) -> Path | None:
        """Finish any recording, stop view, control and server; returns the last recording."""
        self.app.stop()
        self.app.recordings.close()
        path = self.session.close()
        self.server.stop()
        return path


def start_teach_server(
    *,
    desc: RobotDescription | None = None,
    params: ControllerParams | None = None,
    host: str = "127.0.0.1",
    port: int = 8080,
    recordings_dir: Path = Path("recordings"),
    rate_hz: float = DEFAULT_RATE_HZ,
    token: TokenLike | bool | None = True,
    verbose: bool = False,
    backend_factory: Callable[[RobotDescription], RobotBackend] | None = None,
    zero_bias: bool = False,
    liveness_deadline_s: float = PONG_DEADLINE_S,
    robot_notice: str = "",
    safety: SafetyConfig | None = None,
) -> TeachServer:
    """Start control, the viser server and the view. ``token=True``: generate one; ``None`` or
    ``False``: no token (the first browser that asks holds control; tests only).

    ``params`` default: :func:`~teachapp.webapp.session.serve_default_params` (Table 1, barrier
    guards). ``backend_factory(desc)`` builds the robot in the control process (picklable: a
    module-level function or ``functools.partial``); default: the simulated CHIMERA.
    ``zero_bias``: tare the force-torque sensor once the first reading is in (nobody holds the
    hand yet); the event is :attr:`TeachServer.bias_event`. ``liveness_deadline_s`` [s]: how
    long the holder's browser may take to answer a ping before its hold is dropped
    (:mod:`teachapp.webapp.liveness`). ``robot_notice``: a line about the robot the page
    always shows (e.g. the warning of a UR without an enabling input). ``safety``: the safety
    supervisor's configuration (default :class:`~teachapp.safety.config.SafetyConfig`)."""
    desc = desc or RobotDescription()
    params = params or serve_default_params()
    if token is True:
        tok: TokenLike | None = generate_token()
    elif token is False:
        tok = None
    else:
        tok = token
    recordings_dir = Path(recordings_dir)
    recordings_dir.mkdir(parents=True, exist_ok=True)
    session = TeachSession(
        desc,
        params,
        recordings_dir=recordings_dir,
        rate_hz=rate_hz,
        backend_factory=backend_factory,
        safety=safety,
    )
    if port != 0 and not _port_free(host, port):
        raise InvalidInputError(f"port {port} on {host} is in use; pick another with --port")
    # viser prints a banner with the bare address; serve prints the link with the token.
    quiet = contextlib.nullcontext() if verbose else contextlib.redirect_stdout(io.StringIO())
    with quiet:
        server = viser.ViserServer(host=host, port=port, verbose=verbose)
    try:
        app = TeachApp(
            server,
            session,
            token=tok,
            replay_host=host,
            liveness_deadline_s=liveness_deadline_s,
            robot_notice=robot_notice,
        )
        # Everything loaded so far (meshes, models) lives as long as the app: move it out of
        # the garbage collector's sight so that full collections stay short (view pauses).
        gc.collect()
        gc.freeze()
        session.start()
        app.start()
        bias_event = tare_at_start(session) if zero_bias else None
    except BaseException:
        app.stop()
        session.close()
        server.stop()
        raise
    return TeachServer(server, session, app, tok, bias_event)


def tare_at_start(session: TeachSession, timeout_s: float = FIRST_READING_TIMEOUT_S) -> EventRecord:
    """Zero the force-torque bias once the control loop has a reading (hand released).

    Raises :class:`SafetyFault` if no valid reading arrives within ``timeout_s`` [s] or the
    reading cannot be a bias (NaN, beyond the sensor range)."""
    session.release_hand()
    t_end = time.monotonic() + timeout_s
    start = session.n_ticks
    while session.n_ticks < start + 2:  # ticks after the release: a hands-off reading
        if time.monotonic() > t_end:
            raise SafetyFault(
                f"no force-torque reading within {timeout_s:g} s: cannot tare the sensor "
                "(start with --no-zero-bias to skip)"
            )
        time.sleep(0.002)
    return session.zero_ft_bias()


def guard_profile_text(params: ControllerParams, source: str, path: Path | None) -> str:
    """The line ``serve`` prints about the guard profile in use and where it comes from."""
    if source == "file":
        return f"guard profile {params.guard_profile!r} (set in {path})"
    return (
        f"guard profile {params.guard_profile!r} (the default of serve; "
        'guard_profile = "linear" in --params FILE for the paper\'s)'
    )


def _port_free(host: str, port: int) -> bool:
    """viser silently moves to the next port when one is taken; we say so instead."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def serve(
    *,
    model: str,
    host: str,
    port: int,
    recordings_dir: Path,
    params_path: Path | None,
    allow_remote: bool,
    zero_bias: bool = True,
    backend_factory: Callable[[RobotDescription], RobotBackend] | None = None,
    robot_text: str | None = None,
    ros2: ZenohOptions | None = None,
    foxglove: FoxgloveOptions | None = None,
    fixed_base: bool = False,
    record: str | None = None,
    robot_notice: str = "",
) -> None:
    """Run the teaching page until Ctrl-C or SIGINT (``teachapp serve``); ``backend_factory``
    and its ``robot_text`` (e.g. "UR at 192.168.1.10") for a real robot, default the simulator.
    ``fixed_base``: an arm without a mobile base (zones and springs off,
    :attr:`ControllerParams.fixed_base`). ``record``: start recording under that task name at
    once; Ctrl-C / SIGINT finishes it (the file is complete, not a ``.part``).
    ``robot_notice``: shown on the page and printed (e.g. no enabling input: a warning).
    ``ros2``: publish the live topics on ROS 2 over Zenoh, ``foxglove``: to the Foxglove app
    (:mod:`teachapp.live`)."""
    warning = check_host(host, allow_remote=allow_remote)
    if not 0 <= port <= 65535:
        raise InvalidInputError(f"--port must be in 0..65535, got {port}")
    desc = RobotDescription.named(model)
    params, profile_from = serve_params(params_path)
    if fixed_base and not params.fixed_base:
        params = params.model_copy(update={"fixed_base": True})
    robot = robot_text or f"the simulated {desc.arm.name}"
    print(f"teachapp: starting {robot} under the controller …", flush=True)
    print(f"teachapp: {guard_profile_text(params, profile_from, params_path)}", flush=True)
    transport = None
    if ros2 is not None:  # an unreachable router or a taken port stops here, before serving
        from teachapp.live.zenoh_transport import ZenohTransport, ros2_text

        transport = ZenohTransport(ros2)
    fox = None
    if foxglove is not None:  # a taken port stops here too
        from teachapp.live.foxglove_transport import FoxgloveTransport, foxglove_text

        try:
            fox = FoxgloveTransport(foxglove)
        except BaseException:
            if transport is not None:
                transport.close()
            raise
    try:
        ts = start_teach_server(
            desc=desc,
            params=params,
            host=host,
            port=port,
            recordings_dir=recordings_dir,
            zero_bias=zero_bias,
            backend_factory=backend_factory,
            robot_notice=robot_notice,
        )
    except BaseException:
        for live in (transport, fox):
            if live is not None:
                live.close()
        raise
    if transport is not None and ros2 is not None:
        ts.session.add_live_transport(transport)
        print(f"teachapp: {ros2_text(ros2, ts.session.forwarded_rate_hz)}", flush=True)
    if fox is not None:
        ts.session.add_live_transport(fox)
        print(f"teachapp: {foxglove_text(fox, ts.session.forwarded_rate_hz)}", flush=True)
    if robot_notice:
        print(f"teachapp: {robot_notice}", flush=True)
    if warning:
        print(warning, flush=True)
    if ts.bias_event is not None:
        tared = bias_text(ts.session.bias_sensor)
        print(f"teachapp: force-torque sensor tared: {tared}", flush=True)
    else:
        print("teachapp: force-torque sensor not tared (--no-zero-bias)", flush=True)
    leftovers = ts.app.recordings.leftovers()
    print(f"teachapp: open {ts.control_url}  (control in one click, on this machine)", flush=True)
    if ts.token is not None:
        text = token_text(ts.token)
        print(
            f"teachapp: control token: {text}  (other devices: type it into the page)", flush=True
        )
    print(f"teachapp: recordings go to {recordings_dir}/", flush=True)
    print(f"teachapp: control loop at {ts.session.rate_hz:g} Hz, {ts.session.realtime_priority}")
    for part in leftovers:
        print(f"teachapp: unfinished recording {part.name}: recover it from the page", flush=True)
    stop = threading.Event()
    try:
        if record is not None:
            started = ts.session.start_recording(task=record)
            print(f"teachapp: recording → {started}  (Ctrl-C finishes it)", flush=True)
        print("teachapp: Ctrl-C to stop", flush=True)
        while not stop.wait(0.5):
            if ts.session.error is not None:  # the robot is not under control any more
                raise RobotError(
                    f"control stopped: {ts.session.error}; an unfinished recording stays as "
                    "NAME.mcap.part (teachapp recover FILE)"
                )
    except KeyboardInterrupt:
        pass
    finally:
        path = ts.close()
        if path is not None:
            print(f"teachapp: recording saved: {path}", flush=True)
