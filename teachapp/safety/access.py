"""Control access: the token (or PIN) a browser client enters to take control of the robot.

``teachapp serve`` prints the token in the terminal; only a client that typed it may move the
robot, mark waypoints or record; every other client watches (the gate itself is the web app's
``teachapp.webapp.access.ControlGate``). This module holds the secret and checks it:

- the secret comes from :mod:`secrets` (a CSPRNG): a URL-safe token of 8 characters (48 bits) by
  default, or a numeric PIN (6 digits, 20 bits) that is easier to type on a tablet;
- the check is constant-time (:func:`hmac.compare_digest` on UTF-8 bytes), ignores surrounding
  white space and accepts ``str`` only;
- after ``max_failures`` wrong attempts in a row every check fails for ``lockout_s`` seconds, so a
  PIN cannot be guessed by a script (10⁶ PINs at 5 tries per 10 s take about 23 days on average).

Example::

    token = AccessToken.generate()          # or AccessToken.generate(kind="pin")
    print(f"control token: {token}")
    if token.check(text_from_page): ...

:func:`bind_warning` says what to print when ``serve`` binds an address other than loopback.
"""

from __future__ import annotations

import hmac
import ipaddress
import secrets
import threading
import time
from collections.abc import Callable
from typing import Literal

from teachapp.errors import InvalidInputError

TokenKind = Literal["token", "pin"]

TOKEN_BYTES = 6
"""Random bytes of a default token (48 bits; 8 URL-safe characters)."""
PIN_DIGITS = 6


class AccessToken:
    """One control secret with a constant-time, rate-limited check. Thread-safe."""

    def __init__(
        self,
        value: str,
        *,
        max_failures: int = 5,
        lockout_s: float = 10.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not isinstance(value, str) or not value.strip():
            raise InvalidInputError("an access token must be a non-empty string")
        if max_failures < 1 or not lockout_s >= 0.0:
            raise InvalidInputError("max_failures must be ≥ 1 and lockout_s ≥ 0 [s]")
        self.value = value.strip()
        """The text a person types (printed in the terminal; never sent to a page)."""
        self.max_failures = int(max_failures)
        self.lockout_s = float(lockout_s)
        self._clock = clock
        self._failures = 0
        self._locked_until = -float("inf")
        self._lock = threading.Lock()

    @classmethod
    def generate(cls, kind: TokenKind = "token", **kwargs: object) -> AccessToken:
        """A fresh random secret: ``"token"`` (8 URL-safe characters) or ``"pin"`` (6 digits)."""
        if kind == "token":
            value = secrets.token_urlsafe(TOKEN_BYTES)
        elif kind == "pin":
            value = "".join(secrets.choice("0123456789") for _ in range(PIN_DIGITS))
        else:
            raise InvalidInputError(f"unknown token kind {kind!r}; valid: token, pin")
        return cls(value, **kwargs)  # type: ignore[arg-type]

    def check(self, text: object) -> bool:
        """True when ``text`` is the secret (constant-time compare, surrounding spaces ignored).

        False for anything that is not a ``str``, and for every attempt while locked out.
        """
        with self._lock:
            now = self._clock()
            if now < self._locked_until:
                return False
            ok = isinstance(text, str) and hmac.compare_digest(
                text.strip().encode("utf-8"), self.value.encode("utf-8")
            )
            if ok:
                self._failures = 0
                return True
            self._failures += 1
            if self._failures >= self.max_failures:
                self._failures = 0
                self._locked_until = now + self.lockout_s
            return False

    @property
    def locked(self) -> bool:
        """Checks are refused right now (too many wrong attempts)."""
        with self._lock:
            return self._clock() < self._locked_until

    def __str__(self) -> str:
        return self.value

    def __repr__(self) -> str:  # never leak the secret into logs
        return f"AccessToken(<{len(self.value)} characters>)"


def is_loopback_host(host: str) -> bool:
    """True for ``localhost`` and loopback addresses (127.0.0.0/8, ::1)."""
    name = host.strip().strip("[]").lower()
    if name == "localhost":
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def bind_warning(host: str) -> str | None:
    """The warning to print before binding ``host``; None for a loopback address."""
    if is_loopback_host(host):
        return None
    return (
        f"warning: serving on {host}: other machines on the network can open the page; only a "
        "client that enters the control token shown here can move the robot, others watch"
    )
