"""The CLI boundary: what reaches the user when a command fails.

Example::

    >>> os_error_line(FileNotFoundError(2, "No such file or directory", "x.mcap"))
    'x.mcap: No such file or directory (ENOENT)'

Every error a user can cause ends as one readable line on stderr and exit code 2
(:func:`teachapp.cli.main.main` calls these): a :class:`teachapp.errors.TeachappError` by its
message, an :class:`OSError` (a name too long, permission denied, a directory where a file is
expected, a full disk, an I/O error on a special file) by the path and the system's reason. A
path is shortened to its two ends, so that a 5 000-character name still gives one short line.

A server command also keeps the websockets server's tracebacks of connections that never sent a
request (a port scan) out of the operator's terminal
(:func:`teachapp.cli.handshake_noise.quiet_websocket_noise`).
"""

from __future__ import annotations

import errno
import os

_PATH_CHARS = 100
"""Longest path shown whole; a longer one keeps its two ends and says how long it was."""


def short_path(path: object) -> str:
    """``path`` as text, cut in the middle when longer than :data:`_PATH_CHARS` characters."""
    text = os.fsdecode(path) if isinstance(path, (str, bytes, os.PathLike)) else str(path)
    text = text.replace("\n", "\\n")
    if len(text) <= _PATH_CHARS:
        return text
    return f"{text[:60]}…{text[-30:]} ({len(text)} characters)"


def os_error_line(exc: OSError) -> str:
    """One line for an :class:`OSError`: ``PATH: reason (ENAME)``, both paths of a rename.

    Without a path in the exception (a failed ``read`` or ``write`` on an open file) the line
    is the reason alone.
    """
    reason = exc.strerror or str(exc) or type(exc).__name__
    code = errno.errorcode.get(exc.errno, "") if exc.errno is not None else ""
    if code:
        reason = f"{reason} ({code})"
    if exc.filename is None:
        return reason
    where = short_path(exc.filename)
    if exc.filename2 is not None:
        where = f"{where} → {short_path(exc.filename2)}"
    return f"{where}: {reason}"


def one_line(text: str) -> str:
    """``text`` with its white space (newlines included) folded into single spaces, and each
    word longer than :data:`_PATH_CHARS` characters (a name a user pasted) cut in the middle."""
    return " ".join(short_path(word) for word in text.split())
