"""Keys and buttons of the teaching page: each action is a viser command with a hotkey *and* a
visible button, both calling the same handler.

| key   | action                                                  |
|-------|---------------------------------------------------------|
| W     | mark a waypoint at the current pose                     |
| G     | gripper: close when open, open when closed (a waypoint) |
| R     | start / stop recording                                  |
| U     | remove the last waypoint (an event; history is kept)    |
| Space | stop: release the hand and halt the robot               |
| P     | reset a protective stop                                 |

A held key repeats in the browser; :class:`Debounce` turns a train of repeats into one action:
a trigger counts only if the previous trigger of the same key is at least ``window_s`` old
(every trigger, counted or not, restarts the window).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import viser

DEBOUNCE_S = 0.3  # [s]: repeats of a held key (every ~30 ms after ~0.5 s) fall inside this


class Debounce:
    """Per-key debouncing of repeated triggers (thread-safe)."""

    def __init__(self, window_s: float = DEBOUNCE_S, clock: Callable[[], float] = time.monotonic):
        if window_s < 0:
            raise ValueError("window_s must be ≥ 0 [s]")
        self.window_s = window_s
        self._clock = clock
        self._last: dict[str, float] = {}
        self._lock = threading.Lock()

    def accept(self, key: str) -> bool:
        """True if this trigger of ``key`` is a new press, False for a repeat."""
        now = self._clock()
        with self._lock:
            last = self._last.get(key)
            self._last[key] = now
        return last is None or now - last >= self.window_s


Handler = Callable[[int | None, Any], None]
"""(client id, client handle or None) → None."""


@dataclass(frozen=True, slots=True)
class Action:
    key: str
    """Name of the action (also the debounce key)."""
    label: str
    hotkey: Any
    """viser hotkey name ("W", "space", …)."""
    description: str
    debounce: bool = True


ACTIONS: tuple[Action, ...] = (
    Action("waypoint", "Mark waypoint", "W", "Store the current pose as the next waypoint."),
    Action(
        "gripper",
        "Gripper open/close",
        "G",
        "Close the gripper when open, open it when closed: a waypoint that carries the action.",
    ),
    Action("record", "Start/stop recording", "R", "Record the demonstration to an MCAP file."),
    Action("undo", "Remove last waypoint", "U", "Remove the last waypoint (kept in history)."),
    Action("stop", "STOP", "space", "Release the hand and halt the robot.", debounce=False),
    Action("reset", "Reset protective stop", "P", "Clear a protective stop.", debounce=False),
)

ICONS: dict[str, Any] = {
    "waypoint": viser.Icon.MAP_PIN,
    "gripper": viser.Icon.HAND_GRAB,
    "record": viser.Icon.PLAYER_RECORD,
    "undo": viser.Icon.ARROW_BACK_UP,
    "stop": viser.Icon.HAND_STOP,
    "reset": viser.Icon.REFRESH,
}


class KeyCommands:
    """Registers the actions as commands (with hotkeys) and as buttons in ``gui``."""

    def __init__(
        self,
        server: viser.ViserServer,
        gui: viser.GuiApi,
        handlers: dict[str, Handler],
        *,
        debounce: Debounce | None = None,
        on_key: Callable[[str, Any], None] | None = None,
    ) -> None:
        self.debounce = debounce or Debounce()
        self.on_key = on_key
        """Called with (action key, client) on every hotkey trigger, repeats included."""
        self.handlers = handlers
        self.commands: dict[str, viser.CommandHandle] = {}
        self.buttons: dict[str, viser.GuiButtonHandle] = {}
        for action in ACTIONS:
            cmd = server.gui.add_command(
                action.label,
                description=action.description,
                hotkey=action.hotkey,
                icon=ICONS[action.key],
            )
            button = gui.add_button(
                f"{action.label} [{action.hotkey.capitalize()}]",
                icon=ICONS[action.key],
                color="red" if action.key == "stop" else None,
            )
            cmd.on_trigger(self._from_event(action))
            button.on_click(self._from_event(action, from_button=True))
            self.commands[action.key] = cmd
            self.buttons[action.key] = button

    def _from_event(self, action: Action, *, from_button: bool = False) -> Callable[[Any], None]:
        def callback(event: Any) -> None:
            if not from_button and self.on_key is not None:
                self.on_key(action.key, event.client)
            # A click is one press; only key repeats need debouncing.
            if action.debounce and not from_button and not self.debounce.accept(action.key):
                return
            self.handlers[action.key](event.client_id, event.client)

        return callback

    def trigger(self, key: str, client_id: int | None = None, client: Any = None) -> None:
        """Run an action as if its key was pressed (debounced like a key)."""
        action = next(a for a in ACTIONS if a.key == key)
        if action.debounce and not self.debounce.accept(key):
            return
        self.handlers[key](client_id, client)
