"""The browser teaching app (viser): the live page of ``teachapp serve``, replay, ``.viser`` export.

- :mod:`~teachapp.webapp.serve` — ``teachapp serve``: builds and runs everything, bind policy.
- :mod:`~teachapp.webapp.session` — the control side: simulated robot, spring hand, control
  loop on its 500 Hz thread, recording. No web code.
- :mod:`~teachapp.webapp.app` — the page: view thread, callbacks, who holds control.
- :mod:`~teachapp.webapp.scene` — robot, base, zone circles, arrows, trail, waypoint frames.
- :mod:`~teachapp.webapp.gui` — status, singularity gauges, live plot, parameters panel.
- :mod:`~teachapp.webapp.commands` — keys W, R, U, Space, P as commands and buttons; debounce.
- :mod:`~teachapp.webapp.recordings_panel` — recordings list: replay, download, export, recover.
- :mod:`~teachapp.webapp.access` — the control gate (one holder, token from the safety area).
- :mod:`~teachapp.webapp.snapshot` — the view's sink: latest tick, plot history.
- :mod:`~teachapp.webapp.replay` — ``teachapp replay FILE``: the page on a recording.
- :mod:`~teachapp.webapp.scene_export` — a recording as a ``.viser`` scene file.
- :mod:`~teachapp.webapp.web_player` — builds ``web/player.html`` (plays ``.viser`` files).

User guide: ``docs/webapp.md``.
"""
