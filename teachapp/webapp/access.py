"""Who holds the robot: one client holds control (moves the hand, marks waypoints, records);
every other client watches.

A client takes control by entering the token that ``teachapp serve`` prints in the terminal.
The token is :class:`teachapp.safety.access.AccessToken` (constant-time, rate-limited check).
"""

from __future__ import annotations

import threading
from typing import Protocol

from teachapp.safety.access import AccessToken


class TokenLike(Protocol):
    """What the gate needs from a token: its text (to print) and a constant-time check."""

    def check(self, text: str) -> bool: ...


def generate_token() -> AccessToken:
    """A fresh control token (:class:`teachapp.safety.access.AccessToken`)."""
    return AccessToken.generate()


def token_text(token: TokenLike) -> str:
    """The text a person types (``.value`` or ``str(token)``)."""
    value = getattr(token, "value", None)
    return value if isinstance(value, str) else str(token)


class ControlGate:
    """At most one client id holds control; changes are thread-safe.

    ``token=None`` means no token is asked for (tests, replay); the first client that asks holds.
    """

    def __init__(self, token: TokenLike | None) -> None:
        self._token = token
        self._holder: int | None = None
        self._lock = threading.Lock()

    @property
    def holder(self) -> int | None:
        return self._holder

    def holds(self, client_id: int | None) -> bool:
        return client_id is not None and client_id == self._holder

    def take(self, client_id: int, text: str = "") -> bool:
        """Give control to ``client_id`` if ``text`` matches the token; False otherwise.

        A correct token takes control over from a previous holder (the person at the robot
        decides; the previous holder's hand is released by the caller)."""
        if self._token is not None and not self._token.check(text):
            return False
        with self._lock:
            self._holder = client_id
        return True

    def release(self, client_id: int | None) -> bool:
        """Drop control if ``client_id`` holds it; True when it did."""
        with self._lock:
            if client_id is not None and client_id == self._holder:
                self._holder = None
                return True
        return False
