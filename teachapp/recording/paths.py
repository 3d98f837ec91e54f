"""Where recordings go: sanitised, unique names that never overwrite, and leftover ``.part`` files.

A recording is written as ``NAME.mcap.part`` and renamed to ``NAME.mcap`` when it closes
cleanly; a ``.part`` left behind by a crash is recovered with
:func:`teachapp.recording.recover.recover`.
"""

from __future__ import annotations

import os
import re
import unicodedata
from pathlib import Path

try:
    import fcntl
except ImportError:  # not POSIX: every .part counts as left over
    fcntl = None  # type: ignore[assignment]

from teachapp.errors import InvalidInputError, RecordingError

SUFFIX = ".mcap"
PART_SUFFIX = ".mcap.part"
MAX_STEM_CHARS = 80
DEFAULT_STEM = "demo"
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
_WINDOWS_RESERVED = frozenset(
    ["con", "prn", "aux", "nul"]
    + [f"com{i}" for i in range(1, 10)]
    + [f"lpt{i}" for i in range(1, 10)]
)


def part_path_of(path: Path) -> Path:
    """``NAME.mcap`` → ``NAME.mcap.part``."""
    return path.with_name(path.name + ".part")


def final_path_of(part: Path) -> Path:
    """``NAME.mcap.part`` → ``NAME.mcap`` (any other name: ``NAME`` + ``.mcap``)."""
    if part.name.endswith(PART_SUFFIX):
        return part.with_name(part.name[: -len(".part")])
    if part.name.endswith(SUFFIX):
        return part
    return part.with_name(part.name + SUFFIX)


def sanitize_stem(name: str) -> str:
    """A file stem of ASCII letters, digits, ``.``, ``_``, ``-``; no separators, never hidden.

    Accents are folded (``é`` → ``e``), runs of anything else become one ``_``, a ``.mcap`` or
    ``.mcap.part`` suffix is dropped, leading dots, dashes and underscores are stripped, the
    length is capped at 80 characters; an empty result is ``demo``.
    """
    stem = name.strip()
    for suffix in (PART_SUFFIX, SUFFIX):
        if stem.lower().endswith(suffix):
            stem = stem[: -len(suffix)]
    folded = unicodedata.normalize("NFKD", stem).encode("ascii", "ignore").decode("ascii")
    stem = _UNSAFE.sub("_", folded)
    stem = re.sub(r"\.{2,}", ".", stem).strip("._- ")
    stem = stem[:MAX_STEM_CHARS].rstrip("._- ")
    if not stem or stem.lower().split(".")[0] in _WINDOWS_RESERVED:
        stem = f"{DEFAULT_STEM}_{stem}" if stem else DEFAULT_STEM
    return stem


def is_taken(path: Path) -> bool:
    """True if ``NAME.mcap`` or ``NAME.mcap.part`` exists (also as a broken link)."""
    return (
        path.exists()
        or path.is_symlink()
        or part_path_of(path).exists()
        or part_path_of(path).is_symlink()
    )


def unique_path(directory: Path, stem: str) -> Path:
    """``directory/stem.mcap``, or ``stem-1.mcap``, ``stem-2.mcap`` … whichever is free."""
    candidate = directory / f"{stem}{SUFFIX}"
    n = 0
    while is_taken(candidate):
        n += 1
        candidate = directory / f"{stem}-{n}{SUFFIX}"
    return candidate


def safe_recording_path(directory: Path, name: str) -> Path:
    """A path for a new recording called ``name`` in ``directory``: sanitised, unique, inside it.

    The name is reduced to a safe stem (:func:`sanitize_stem`: no path separators, no ``..``,
    no hidden files); if ``NAME.mcap`` or ``NAME.mcap.part`` exists, ``-1``, ``-2`` … is
    appended. The directory must exist. The result never names an existing file.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise InvalidInputError(
            f"recording directory {directory} does not exist or is not a directory"
        )
    root = directory.resolve()
    path = unique_path(root, sanitize_stem(name))
    if path.parent != root:  # cannot happen after sanitising; checked all the same
        raise InvalidInputError(f"recording name {name!r} leaves the directory {directory}")
    return path


def lock_exclusive(fd: int) -> None:
    """Mark an open ``.part`` file as being written (an advisory lock, released at exit/kill)."""
    if fcntl is not None:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            pass


def is_being_written(path: Path) -> bool:
    """True if a live recorder holds the lock of this ``.part`` file."""
    if fcntl is None:
        return False
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return True
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    finally:
        os.close(fd)


def find_leftover_parts(directory: Path) -> list[Path]:
    """The ``*.mcap.part`` files in ``directory`` that no live recorder is writing, oldest first.

    These are what a crash (or a kill) left behind: offer
    :func:`teachapp.recording.recover.recover`.
    """
    directory = Path(directory)
    if not directory.is_dir():
        return []
    parts = [
        p
        for p in directory.iterdir()
        if p.name.endswith(PART_SUFFIX) and p.is_file() and not is_being_written(p)
    ]
    return sorted(parts, key=lambda p: (p.stat().st_mtime, p.name))


def finish_part(part: Path, final: Path | None = None) -> Path:
    """Rename a finished ``NAME.mcap.part`` to ``NAME.mcap`` without ever overwriting.

    If ``NAME.mcap`` exists, ``NAME-1.mcap`` (…) is used. Returns the new path.
    """
    target = final or final_path_of(part)
    stem = target.name[: -len(SUFFIX)] if target.name.endswith(SUFFIX) else target.name
    for _ in range(1000):
        try:
            os.link(part, target)  # fails if target exists: never overwrites
        except FileExistsError:
            target = unique_path(target.parent, stem)
            continue
        except OSError:  # no hard links on this file system
            if target.exists():
                target = unique_path(target.parent, stem)
                continue
            os.replace(part, target)
            return target
        os.unlink(part)
        _fsync_dir(target.parent)
        return target
    raise RecordingError(f"cannot find a free name for {target}")


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
