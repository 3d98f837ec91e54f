"""A recording as a ``.viser`` scene file: the demonstration as a file anyone can play.

Example::

    teachapp export recordings/pick.mcap --format viser     # calls export_viser_scene

The scene (robot, base path, circles, arrows, waypoints) is drawn by the same
:class:`teachapp.webapp.scene.RobotScene` as the live and replay pages, frame by frame at
``fps`` of recorded time, into viser's scene serializer (``server.get_scene_serializer()``).
The file plays in viser's client without Python: ``web/player.html`` (open it, pick the file),
or any static web server hosting viser's client with ``?playbackPath=FILE.viser``.
"""

from __future__ import annotations

from pathlib import Path

import viser

from teachapp.errors import RecordingError
from teachapp.webapp.replay import draw_base_path, scene_for_recording, sync_waypoints

EXPORT_FPS = 20.0  # [Hz] frames per second of recorded time


def export_viser_scene(recording: Path, out: Path, *, fps: float = EXPORT_FPS) -> Path:
    """Write the ``.viser`` scene recording of ``recording`` to ``out``; returns ``out``.

    Raises :class:`RecordingError` for an unreadable recording or an unwritable ``out``.
    """
    from teachapp.recording.reader import load_recording

    if not fps > 0:
        raise RecordingError(f"fps must be positive, got {fps}")
    recording, out = Path(recording), Path(out)
    rec = load_recording(recording)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene, timeline = scene_for_recording(server, rec)
        draw_base_path(scene, timeline)
        serializer = server.get_scene_serializer()
        n_frames = int(timeline.duration_s * fps) + 1
        for k in range(n_frames):
            t_s = k / fps
            with server.atomic():
                scene.update(timeline.tick_at(t_s), trail=False)
                sync_waypoints(scene, timeline.waypoints_at(t_s))
            serializer.insert_sleep(1.0 / fps)
        data = serializer.serialize()
    finally:
        server.stop()
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(data)
    except OSError as exc:
        raise RecordingError(f"cannot write {out}: {exc}") from exc
    return out
