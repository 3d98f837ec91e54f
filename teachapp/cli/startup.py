"""A command's start-up with the garbage collector paused, and its end.

Example (what :func:`teachapp.cli.main.main` and ``simulate`` do)::

    pause_collector()        # main(), the process's own command line, before the app is built
    ...                      # imports, models, the recorder: objects that live as long as the run
    startup_done()           # the command's long work begins: freeze what exists, collect again
    ...
    resume_collector()       # main() returns: on again, also after a failed start-up

Loading a command's modules and libraries (numpy, pinocchio, pydantic, mcap, teachapp's own)
creates some 80 000 objects that live as long as the process, and hardly any garbage (a few
hundred unreachable objects at the first tick of ``simulate``). With the collector on, the way
to the first tick runs some hundred collections that walk those objects and find almost
nothing (≈ 40 ms of CPU, most of it in the young generations). Paused instead, the set-up runs
without them, and :func:`startup_done` moves everything built so far into the collector's
permanent generation (:func:`gc.freeze`, as ``serve`` and ``run`` do after their set-up) before
it turns the collector on again: nothing it skipped is walked later, and the few hundred
unreachable objects of the start-up stay in memory until the process exits.

Only the commands in :data:`teachapp.cli.main.PAUSES_COLLECTOR` start paused; each calls
:func:`startup_done` before its long work, so a long command never runs without collections.
"""

from __future__ import annotations

import gc

_paused = False
"""This module turned the collector off and has not turned it on again."""


def pause_collector() -> None:
    """Turn the collector off for the start-up (nothing if it is off already)."""
    global _paused
    if gc.isenabled():
        gc.disable()
        _paused = True


def startup_done() -> None:
    """The set-up is over: freeze the objects built so far and turn the collector on again.

    Nothing happens unless :func:`pause_collector` turned it off (a command run from another
    program's process keeps that process's collector as it is).
    """
    global _paused
    if _paused:
        _paused = False
        gc.freeze()
        gc.enable()


def resume_collector() -> None:
    """Turn the collector on again if the start-up paused it (a command that failed early)."""
    global _paused
    if _paused:
        _paused = False
        gc.enable()
