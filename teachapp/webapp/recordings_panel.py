"""The list of recordings on the page: replay, download (.mcap), export (.viser), recover.

Each finished recording in the recordings directory gets a row with three buttons:

- *Replay* starts a replay page for it (:class:`teachapp.webapp.replay.ReplayApp`, on a free
  port of the same host) and shows its address;
- *.mcap* sends the file to the browser (a download);
- *.viser* exports the demonstration as a ``.viser`` scene file and sends that.

Unfinished ``NAME.mcap.part`` files left by a crash are listed with a *Recover* button
(:func:`teachapp.recording.recover.recover`).
"""

from __future__ import annotations

import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import viser

from teachapp.errors import TeachappError
from teachapp.webapp.gui import notify

MAX_LISTED = 10


TOAST_S = 6.0  # [s] how long a toast of this panel stays


class RecordingsPanel:
    """Rows of recordings; rebuilt by :meth:`refresh` after a recording is saved."""

    def __init__(
        self,
        server: viser.ViserServer,
        gui: viser.GuiApi,
        directory: Path,
        *,
        may_act: Callable[[int | None, Any], bool],
        replay_host: str = "127.0.0.1",
    ) -> None:
        self.server = server
        self.gui = gui
        self.directory = Path(directory)
        self.may_act = may_act
        self.replay_host = replay_host
        self.replays: list[Any] = []
        self._lock = threading.Lock()
        self._container = gui.add_folder(None)
        self._rows: list[Any] = []
        self.refresh()

    def recordings(self) -> list[Path]:
        """Finished recordings, newest first."""
        if not self.directory.is_dir():
            return []
        files = [p for p in self.directory.glob("*.mcap") if p.is_file()]
        return sorted(files, key=lambda p: p.stat().st_mtime, reverse=True)

    def leftovers(self) -> list[Path]:
        try:
            from teachapp.recording.paths import find_leftover_parts
        except ImportError:
            return sorted(self.directory.glob("*.mcap.part")) if self.directory.is_dir() else []
        return list(find_leftover_parts(self.directory)) if self.directory.is_dir() else []

    def refresh(self) -> None:
        """Rebuild the rows from the directory."""
        with self._lock:
            for handle in self._rows:
                handle.remove()
            self._rows = []
            with self._container:
                files = self.recordings()
                if not files:
                    self._rows.append(
                        self.gui.add_markdown(f"No recordings in `{self.directory}` yet.")
                    )
                for path in files[:MAX_LISTED]:
                    size_kb = path.stat().st_size / 1024
                    group = self.gui.add_button_group(
                        f"{path.stem} ({size_kb:.0f} kB)", ("Replay", ".mcap", ".viser")
                    )
                    group.on_click(self._row_callback(path))
                    self._rows.append(group)
                for part in self.leftovers():
                    button = self.gui.add_button(
                        f"Recover {part.name}", icon=viser.Icon.FIRST_AID_KIT, color="orange"
                    )
                    button.on_click(self._recover_callback(part))
                    self._rows.append(button)

    def _row_callback(self, path: Path) -> Callable[[Any], None]:
        def callback(event: Any) -> None:
            choice = event.target.value
            client = event.client
            try:
                if choice == "Replay":
                    self.open_replay(path, client)
                elif choice == ".mcap":
                    if client is not None:
                        client.send_file_download(path.name, path.read_bytes())
                elif choice == ".viser":
                    data = export_bytes(path)
                    if client is not None:
                        client.send_file_download(path.with_suffix(".viser").name, data)
            except (TeachappError, OSError) as exc:
                notify(client, f"{choice} failed", str(exc), "red", TOAST_S)

        return callback

    def _recover_callback(self, part: Path) -> Callable[[Any], None]:
        def callback(event: Any) -> None:
            if not self.may_act(event.client_id, event.client):
                return
            try:
                from teachapp.recording.recover import recover

                out = recover(part)
            except (TeachappError, OSError, ImportError) as exc:
                notify(event.client, "Recovery failed", str(exc), "red", TOAST_S)
                return
            notify(event.client, "Recovered", Path(out).name, "green", TOAST_S)
            self.refresh()

        return callback

    def open_replay(self, path: Path, client: Any) -> str:
        """Start a replay page for ``path``; returns (and shows) its URL."""
        from teachapp.webapp.replay import ReplayApp

        replay = ReplayApp(path, host=self.replay_host, port=0)
        replay.start()
        self.replays.append(replay)
        url = replay.url
        notify(client, "Replay ready", f"Open {url}", "blue", TOAST_S)
        return url

    def close(self) -> None:
        for replay in self.replays:
            replay.stop()
        self.replays = []


def export_bytes(recording: Path) -> bytes:
    """The ``.viser`` scene file of a recording, as bytes."""
    from teachapp.webapp.scene_export import export_viser_scene

    with tempfile.TemporaryDirectory() as tmp:
        out = export_viser_scene(recording, Path(tmp) / recording.with_suffix(".viser").name)
        return out.read_bytes()
