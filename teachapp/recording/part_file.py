"""The ``NAME.mcap.part`` file of a recording: created, locked, fsynced, watched, published.

- :meth:`PartFile.create` makes the file exclusively (nothing is ever overwritten) and takes
  an advisory lock on it (:func:`~teachapp.recording.paths.lock_exclusive`: a live recording
  is not offered for recovery).
- :meth:`PartFile.request_sync` asks a helper thread to ``fsync`` (for a power loss), so a
  slow disk never delays the writer thread.
- :meth:`PartFile.still_there` says whether the name still leads to this file: a folder that
  was removed (or a file renamed away) while recording is a storage failure like a full disk,
  although every write still succeeds (into a file nobody can open any more).
- :meth:`PartFile.rescue` then makes the folder again and copies what was written into a new
  ``NAME.mcap.part``, so ``teachapp recover`` finds it.
- :meth:`PartFile.publish` renames the finished file to ``NAME.mcap``
  (:func:`~teachapp.recording.paths.finish_part`: ``NAME-1.mcap`` if the name was taken).

:class:`StorageFailure` says what went wrong, for the event the control process emits
(:data:`RECORDING_FAILED`).
"""

from __future__ import annotations

import contextlib
import os
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from teachapp.errors import RecordingError
from teachapp.recording.paths import finish_part, lock_exclusive, part_path_of

RECORDING_FAILED = "recording_failed"
"""Kind of the event of a recording stopped by its storage (a full disk, a vanished folder)."""
_COPY_BYTES = 1 << 20  # [B] read size of a rescue copy


@dataclass(frozen=True, slots=True)
class StorageFailure:
    """Why a recording stopped writing, and whether its ``.part`` holds what was written."""

    part_path: Path
    reason: str
    """What the operating system said (``No space left on device``, …)."""
    kept: bool
    """The ``.part`` holds everything written before the failure (``teachapp recover`` it)."""

    @property
    def text(self) -> str:
        """One line for the operator."""
        if self.kept:
            return (
                f"recording stopped: {self.reason}; robot halted; what was recorded is kept in "
                f"{self.part_path.name} (run `teachapp recover {self.part_path}`)"
            )
        return f"recording stopped: {self.reason}; robot halted; the recording could not be kept"


class PartVanished(OSError):
    """The ``.part`` file is no longer at its name (its folder was removed or renamed)."""


class PartFile:
    """An open ``NAME.mcap.part`` (module docstring). ``stream`` is what the MCAP writer writes."""

    def __init__(self, final_path: Path, fd: int, stream: IO[bytes], fsync: bool) -> None:
        self.final_path = final_path
        self.part_path = part_path_of(final_path)
        self.stream = stream
        self._fd = fd
        st = os.fstat(fd)
        self._identity = (st.st_dev, st.st_ino)
        self._fsync = fsync
        self._sync_wanted = threading.Event()
        self._sync_stop = False
        self._sync_thread: threading.Thread | None = None
        if fsync:
            self._sync_thread = threading.Thread(
                target=self._sync_loop, name=f"recorder-fsync:{final_path.name}", daemon=True
            )
            self._sync_thread.start()

    @classmethod
    def create(cls, final_path: Path, *, fsync: bool) -> PartFile:
        """Create ``final_path``'s ``.part`` (and its folder); RecordingError if it exists or
        cannot be made."""
        part = part_path_of(final_path)
        try:
            final_path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(part, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)
        except FileExistsError:
            raise RecordingError(f"{part} exists; a recording never overwrites a file") from None
        except OSError as exc:
            raise RecordingError(f"cannot create the recording {part}: {exc.strerror}") from None
        lock_exclusive(fd)
        try:
            stream = open(fd, "wb")  # read back only by rescue(), through the descriptor
        except BaseException:
            os.close(fd)
            raise
        return cls(final_path, fd, stream, fsync)

    # --- while writing (writer thread) --------------------------------------------------------
    def request_sync(self) -> None:
        """fsync soon, on the helper thread (what was flushed survives a power loss then)."""
        self._sync_wanted.set()

    def _sync_loop(self) -> None:
        while True:
            self._sync_wanted.wait()
            self._sync_wanted.clear()
            if self._sync_stop:
                return
            with contextlib.suppress(OSError, ValueError):  # the data is written; only
                os.fsync(self._fd)  # durability is at stake, and the next write will tell

    def _stop_sync_thread(self) -> None:
        if self._sync_thread is not None:
            self._sync_stop = True
            self._sync_wanted.set()
            self._sync_thread.join()
            self._sync_thread = None

    def still_there(self) -> bool:
        """The name ``NAME.mcap.part`` still leads to this file."""
        try:
            st = os.stat(self.part_path)
        except OSError:
            return False
        return (st.st_dev, st.st_ino) == self._identity

    def check_still_there(self) -> None:
        """Raise :class:`PartVanished` if the name no longer leads to this file."""
        if self.still_there():
            return
        folder = self.part_path.parent
        if folder.is_dir():
            raise PartVanished(f"the recording file {self.part_path} vanished")
        raise PartVanished(f"the recordings folder {folder} vanished")

    def rescue(self) -> bool:
        """Make the folder again and copy the bytes written so far into a new ``.part`` at the
        old name (exclusively: an existing file is never replaced). True if the copy is whole."""
        with contextlib.suppress(OSError, ValueError):
            self.stream.flush()
        try:
            self.part_path.parent.mkdir(parents=True, exist_ok=True)
            out = os.open(self.part_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC)
        except OSError:
            return False
        try:
            offset = 0
            while data := os.pread(self._fd, _COPY_BYTES, offset):
                view = memoryview(data)
                while view:
                    view = view[os.write(out, view) :]
                offset += len(data)
            os.fsync(out)
        except OSError:
            return False
        finally:
            os.close(out)
        st = os.stat(self.part_path)
        self._identity = (st.st_dev, st.st_ino)
        return True

    # --- the end ------------------------------------------------------------------------------
    def abandon(self) -> None:
        """Stop writing after a failure: the helper thread stops, the file is closed (what the
        stream still holds is written if it can be), the lock released; the ``.part`` stays."""
        self._stop_sync_thread()
        with contextlib.suppress(OSError, ValueError):
            self.stream.close()  # closes the descriptor even when its last write fails

    def finish_writing(self) -> None:
        """Flush, fsync and close the finished file; a vanished one is rescued first. OSError
        if the disk refuses, :class:`PartVanished` if the rescue fails."""
        self._stop_sync_thread()
        try:
            self.stream.flush()
            if self._fsync:
                os.fsync(self._fd)
            if not self.still_there() and not self.rescue():
                raise PartVanished(f"{self.part_path} vanished and could not be written again")
        finally:
            with contextlib.suppress(OSError, ValueError):
                self.stream.close()

    def publish(self) -> Path:
        """Rename the closed, finished ``.part`` to ``NAME.mcap`` (never overwriting)."""
        return finish_part(self.part_path, self.final_path)
