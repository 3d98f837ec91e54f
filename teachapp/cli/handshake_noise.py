"""The web server's noise in the operator's terminal: a port scan is no traceback, a page
closed while it loads is no warning.

Example (``serve`` and the browser ``replay`` call it before their server starts)::

    quiet_websocket_noise()

- A connection closed before it sent a request (a port scan, a load balancer's health check)
  makes the websockets server under viser log a traceback; :class:`HandshakeNoiseFilter` drops
  it, and turns any other failed handshake (bytes that are not HTTP) into one line.
- A browser that closes its page while the page's panel is still being built makes viser warn
  for each message queued to the closed connection ("Queued a GuiButtonMessage on a closed
  connection … it will never be delivered"): nothing is lost (that client is gone), so
  :data:`CLOSED_CONNECTION_WARNING` is ignored.

Apart from :mod:`teachapp.cli.boundary`, so that a command without a server does not load
``logging``.
"""

from __future__ import annotations

import logging
import warnings

from teachapp.cli.boundary import one_line

HANDSHAKE_LOGGER = "websockets.server"
"""The logger of the websockets server under viser (``serve`` and the browser ``replay``)."""
CLOSED_CONNECTION_WARNING = r"Queued a \w+ on a closed connection"
"""The start of viser's warning for a message queued to a client that has disconnected."""


class HandshakeNoiseFilter(logging.Filter):
    """Keeps a failed websocket opening handshake out of the operator's terminal as a
    traceback.

    A connection closed before it sent a request (a port scan, a load balancer's health
    check) is dropped; any other failed handshake (bytes that are not HTTP) becomes one line.
    Every other record of the logger passes unchanged.
    """

    def filter(self, record: logging.LogRecord) -> bool:
        if record.getMessage() != "opening handshake failed":
            return True
        exc = record.exc_info[1] if record.exc_info else None
        if _caused_by(exc, (EOFError, ConnectionError)):
            return False
        record.msg = f"websocket: opening handshake failed: {one_line(str(exc) or repr(exc))}"
        record.args = ()
        record.exc_info = None
        record.exc_text = None
        return True


def _caused_by(exc: BaseException | None, kinds: tuple[type[BaseException], ...]) -> bool:
    """``exc`` or an exception in its cause/context chain is one of ``kinds``."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, kinds):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def quiet_websocket_noise() -> None:
    """Install :class:`HandshakeNoiseFilter` on the websockets server logger (once) and ignore
    viser's warning for messages to a closed connection."""
    logger = logging.getLogger(HANDSHAKE_LOGGER)
    if not any(isinstance(f, HandshakeNoiseFilter) for f in logger.filters):
        logger.addFilter(HandshakeNoiseFilter())
    warnings.filterwarnings("ignore", message=CLOSED_CONNECTION_WARNING, category=UserWarning)
