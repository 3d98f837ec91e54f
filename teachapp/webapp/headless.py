"""Headless Chromium for the benchmark, the README screenshot and the browser tests.

Debian's ``chromium`` (``apt-get install chromium``) driven by playwright with
``executable_path``; playwright's own browser download is not used. The flags keep a headless
browser quiet on a machine with no outside network (no background connections, no updates).
"""

from __future__ import annotations

import shutil

CHROMIUM_FLAGS: tuple[str, ...] = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


def find_chromium() -> str | None:
    """Path of the system Chromium, or None when it is not installed."""
    return shutil.which("chromium") or shutil.which("chromium-browser")
