"""Who holds the robot: one client holds control (moves the hand, marks waypoints, records);
every other client watches.

A client takes control by entering the token that ``teachapp serve`` prints in the terminal.
The token helper is the safety area's :class:`teachapp.safety.access.AccessToken` when it is
installed, else the minimal :class:`_LocalToken` below (same ``generate()`` / ``check(text)``).
"""

from __future__ import annotations

import hmac
import secrets
import threading
from typing import Protocol


class TokenLike(Protocol):
    """What the gate needs from a token: its text (to print) and a constant-time check."""

    def check(self, text: str) -> bool: ...


class _LocalToken:
    """A random URL-safe token compared in constant time (fallback for the safety helper)."""

    def __init__(self, value: str) -> None:
        self.value = value

    @classmethod
    def generate(cls) -> _LocalToken:
        return cls(secrets.token_urlsafe(6))

    def check(self, text: str) -> bool:
        return hmac.compare_digest(text.strip().encode(), self.value.encode())

    def __str__(self) -> str:
        return self.value


def generate_token() -> TokenLike:
    """A fresh token: the safety area's :class:`AccessToken` if present, else a local one."""
    try:
        from teachapp.safety.access import AccessToken
    except ImportError:  # pragma: no cover - the safety package is part of teachapp
        return _LocalToken.generate()
    token: TokenLike = AccessToken.generate()
    return token


def token_text(token: TokenLike) -> str:
    """The text a person types (``.value``/``.text`` attribute or ``str(token)``)."""
    for attr in ("value", "text", "token"):
        v = getattr(token, attr, None)
        if isinstance(v, str):
            return v
    return str(token)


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
