"""Third-party readers of teachapp recordings, for the tests: Foxglove's decode path (node) and
``pymcap-cli doctor`` (a structural checker of MCAP files).

- :func:`foxglove_decode` runs ``tests/node/decode_recordings.mjs`` (``@mcap/core`` +
  ``@foxglove/rosmsg2-serialization``, the decode path of Foxglove's open-source app) and returns
  what it decoded. Without node or ``npm ci`` it skips, and fails under ``CI=true``.
- :func:`doctor_findings` runs pymcap-cli's doctor (its ``McapDoctor``, the function behind
  ``pymcap-cli doctor``) and returns the findings that are not allowed.

The one allowance, by name: ``SUMMARY_OFFSET_WITHOUT_GROUP`` for a SummaryOffset record whose
group is empty (``group_length == 0``). The writer of mcap 1.6.0 (``mcap.writer.Writer.finish``)
writes a SummaryOffset for every index type it was asked to keep, also when there are no
records of that type (a recording has no attachments, so the AttachmentIndex group is empty);
the MCAP specification does not forbid an empty group and every reader accepts it; pymcap-cli
0.34.0 reports it as an error. Any other SUMMARY_OFFSET_WITHOUT_GROUP (one that names a
non-empty range) is not allowed.

Speed: the doctor keeps every record it parsed in a pickled temporary file and unpickles it on
each of its ~30 passes (about 14 s of CPU for one 30 000-message scenario recording). The tests
keep those frames in a list instead (:class:`_ListFrameStore`; the checks are the same code);
one test also runs the real command line on a small recording to show the two agree.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parent.parent
DECODER = REPO / "tests" / "node" / "decode_recordings.mjs"
IN_CI = os.environ.get("CI") == "true"

ALLOWED_DOCTOR_CODE = "SUMMARY_OFFSET_WITHOUT_GROUP"
_SUMMARY_OFFSET_OPCODE = 0x0E
_SUMMARY_OFFSET = struct.Struct("<BQBQQ")  # opcode, length, group opcode, group start, length


def _missing(why: str) -> None:
    if IN_CI:
        pytest.fail(f"{why} (required under CI=true)")
    pytest.skip(why)


def start_foxglove_decode(paths: Sequence[Path]) -> subprocess.Popen[str]:
    """Start Foxglove's decode path on ``paths`` (node, in the background: the caller may do
    other work meanwhile); :func:`finish_foxglove_decode` collects it. Skips without node or
    the packages (fails under ``CI=true``)."""
    node = shutil.which("node")
    if node is None:
        _missing("node is not installed (node >= 20 runs Foxglove's decoder)")
    if not (REPO / "node_modules" / "@mcap" / "core").is_dir():
        _missing("node packages missing: run `npm ci` at the top of the repository")
    assert node is not None
    return subprocess.Popen(
        [node, str(DECODER), *map(str, paths)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )


def finish_foxglove_decode(proc: subprocess.Popen[str]) -> dict[str, Any]:
    """What Foxglove's decode path read from each recording: path → the JSON object of
    ``decode_recordings.mjs`` (per-topic counts, joint positions, modes, waypoints, events …).
    Fails the test with the decoder's own lines if any message failed to decode."""
    try:
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, f"Foxglove's decoder failed:\n{stderr}"
    result: dict[str, Any] = json.loads(stdout)
    return result


def foxglove_decode(paths: Sequence[Path]) -> dict[str, Any]:
    """:func:`start_foxglove_decode` and :func:`finish_foxglove_decode` in one call."""
    return finish_foxglove_decode(start_foxglove_decode(paths))


def _summary_offset_is_empty(path: Path, offset: int) -> bool:
    """True if the record at ``offset`` of ``path`` is a SummaryOffset of an empty group."""
    with open(path, "rb") as f:
        f.seek(offset)
        raw = f.read(_SUMMARY_OFFSET.size)
    if len(raw) != _SUMMARY_OFFSET.size:
        return False
    opcode, _, _, _, group_length = _SUMMARY_OFFSET.unpack(raw)
    return opcode == _SUMMARY_OFFSET_OPCODE and group_length == 0


def is_allowed(path: Path, code: str, severity: str, offset: int | None) -> bool:
    """The module docstring's one allowance; info findings (``NO_ATTACHMENTS``) are notes."""
    if severity == "info":
        return True
    return (
        code == ALLOWED_DOCTOR_CODE
        and offset is not None
        and _summary_offset_is_empty(path, offset)
    )


class _ListFrameStore:
    """pymcap-cli's ``_FrameStore`` (same methods), holding the frames in a list."""

    def __init__(self) -> None:
        self._frames: list[Any] = []
        self._section_for_frame: Any = None

    def append(self, frame: Any) -> None:
        frame.body = b""  # as the original: later checks use the parsed form only
        self._frames.append(frame)

    def __iter__(self) -> Iterator[Any]:
        for frame in self._frames:
            if self._section_for_frame is not None:
                frame.section = self._section_for_frame(frame)
            yield frame

    def __len__(self) -> int:
        return len(self._frames)

    def first(self) -> Any:
        return next(iter(self), None)

    def set_section_resolver(self, resolver: Any) -> None:
        self._section_for_frame = resolver

    def close(self) -> None:
        self._frames = []


def doctor_findings(path: Path, monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """pymcap-cli's doctor on ``path``: the findings not allowed, as readable lines."""
    doctor = pytest.importorskip("pymcap_cli.doctor")
    assert hasattr(doctor, "_FrameStore"), "pymcap-cli changed: see tests/foreign_readers.py"
    monkeypatch.setattr(doctor, "_FrameStore", _ListFrameStore)
    with open(path, "rb") as f:
        report = doctor.examine_mcap(f, path.stat().st_size, str(path))
    assert report.record_count > 0
    return [
        f"{path.name}: {x.severity.value} {x.code.value} at {x.offset}: {x.message}"
        for x in report.findings
        if not is_allowed(path, x.code.value, x.severity.value, x.offset)
    ]


def doctor_cli(path: Path) -> tuple[int, list[dict[str, Any]]]:
    """``pymcap-cli doctor --format jsonl FILE``: (exit code, its JSON lines)."""
    exe = shutil.which("pymcap-cli") or str(Path(sys.executable).parent / "pymcap-cli")
    if not Path(exe).exists():
        _missing("pymcap-cli is not installed (the dev extra)")
    proc = subprocess.run(
        [exe, "doctor", "--format", "jsonl", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    lines = [json.loads(line) for line in proc.stdout.splitlines() if line.strip()]
    return proc.returncode, lines
