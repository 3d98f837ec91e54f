"""``teachapp serve``: the simulated robot under the controller, and the teaching page.

Example::

    teachapp serve                      # http://127.0.0.1:8080, recordings into recordings/
    teachapp serve --model ur10 --port 8090 --recordings demos/ --params my_params.toml

:func:`start_teach_server` builds everything and returns a running :class:`TeachServer`
(used by the CLI, the tests and the benchmark); :func:`serve` runs it until Ctrl-C.
"""

from __future__ import annotations

import gc
import socket
import threading
from dataclasses import dataclass
from pathlib import Path

import viser

from teachapp.control.params import ControllerParams, load_params
from teachapp.errors import InvalidInputError
from teachapp.kinematics.mobile_manipulator import RobotDescription
from teachapp.safety.access import bind_warning, is_loopback_host
from teachapp.webapp.access import TokenLike, generate_token, token_text
from teachapp.webapp.app import TeachApp
from teachapp.webapp.session import DEFAULT_RATE_HZ, TeachSession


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
    """A running teaching page: server, session (control thread), app (view thread)."""

    server: viser.ViserServer
    session: TeachSession
    app: TeachApp
    token: TokenLike | None

    @property
    def url(self) -> str:
        host = self.server.get_host()
        shown = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
        if ":" in shown:
            shown = f"[{shown}]"
        return f"http://{shown}:{self.server.get_port()}"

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
) -> TeachServer:
    """Start control, the viser server and the view. ``token=True``: generate one; ``None`` or
    ``False``: no token (the first browser that asks holds control; tests only)."""
    desc = desc or RobotDescription()
    params = params or ControllerParams()
    if token is True:
        tok: TokenLike | None = generate_token()
    elif token is False:
        tok = None
    else:
        tok = token
    recordings_dir = Path(recordings_dir)
    recordings_dir.mkdir(parents=True, exist_ok=True)
    session = TeachSession(desc, params, recordings_dir=recordings_dir, rate_hz=rate_hz)
    if port != 0 and not _port_free(host, port):
        raise InvalidInputError(f"port {port} on {host} is in use; pick another with --port")
    server = viser.ViserServer(host=host, port=port, verbose=verbose)
    try:
        app = TeachApp(server, session, token=tok, replay_host=host)
        # Everything loaded so far (meshes, models) lives as long as the app: move it out of
        # the garbage collector's sight so that full collections stay short (control jitter).
        gc.collect()
        gc.freeze()
        session.start()
        app.start()
    except BaseException:
        session.close()
        server.stop()
        raise
    return TeachServer(server, session, app, tok)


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
) -> None:
    """Run the teaching page until Ctrl-C (``teachapp serve``)."""
    warning = check_host(host, allow_remote=allow_remote)
    if not 0 <= port <= 65535:
        raise InvalidInputError(f"--port must be in 0..65535, got {port}")
    desc = RobotDescription.named(model)
    params = load_params(params_path) if params_path is not None else ControllerParams()
    print(f"teachapp: starting the simulated {desc.arm.name} under the controller …", flush=True)
    ts = start_teach_server(
        desc=desc, params=params, host=host, port=port, recordings_dir=recordings_dir
    )
    if warning:
        print(warning, flush=True)
    leftovers = ts.app.recordings.leftovers()
    print(f"teachapp: open {ts.url}", flush=True)
    if ts.token is not None:
        print(f"teachapp: control token: {token_text(ts.token)}", flush=True)
    print(f"teachapp: recordings go to {recordings_dir}/", flush=True)
    print(f"teachapp: control loop at {ts.session.rate_hz:g} Hz, {ts.session.realtime_priority}")
    for part in leftovers:
        print(f"teachapp: unfinished recording {part.name}: recover it from the page", flush=True)
    print("teachapp: Ctrl-C to stop", flush=True)
    stop = threading.Event()
    try:
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        path = ts.close()
        if path is not None:
            print(f"teachapp: recording saved: {path}", flush=True)
