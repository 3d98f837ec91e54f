"""Recording file names: sanitised, always inside the directory, unique, never overwriting."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teachapp.errors import InvalidInputError
from teachapp.recording.paths import (
    MAX_STEM_CHARS,
    find_leftover_parts,
    safe_recording_path,
    sanitize_stem,
)

SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*\.mcap$")

ATTACKS = [
    "../../etc/passwd",
    "/etc/passwd",
    "..",
    ".",
    "",
    "   ",
    ".hidden",
    "..\\..\\windows\\system32",
    "a/b/c",
    "C:\\temp\\x",
    "name\x00.mcap",
    "~/.ssh/id_rsa",
    "con",
    "-rf",
    "x" * 500,
    "démo café",
    "a\nb",
    "../x.mcap.part",
]


@pytest.mark.parametrize("name", ATTACKS)
def test_traversal_attempts_stay_inside(tmp_path: Path, name: str) -> None:
    """Each hostile name gives a safe file name directly inside the directory."""
    path = safe_recording_path(tmp_path, name)
    assert path.parent == tmp_path.resolve()
    assert SAFE_NAME.match(path.name), path.name
    assert len(path.name) <= MAX_STEM_CHARS + len("-999.mcap")
    assert not path.exists()


@settings(max_examples=200, deadline=None)
@given(name=st.text(max_size=120))
def test_any_name_is_safe(tmp_path_factory: pytest.TempPathFactory, name: str) -> None:
    """For any text: inside the directory, a safe charset, not hidden, not existing."""
    directory = tmp_path_factory.mktemp("names")
    path = safe_recording_path(directory, name)
    assert path.parent == directory.resolve()
    assert SAFE_NAME.match(path.name)
    assert os.path.commonpath([path, directory.resolve()]) == str(directory.resolve())


def test_readable_names_are_kept() -> None:
    """An ordinary name survives (spaces → underscores, accents folded, suffix dropped)."""
    assert sanitize_stem("pick shelf 3") == "pick_shelf_3"
    assert sanitize_stem("démo-1.mcap") == "demo-1"
    assert sanitize_stem("run.2026-12-13") == "run.2026-12-13"


def test_unique_never_overwrites(tmp_path: Path) -> None:
    """An existing NAME.mcap or NAME.mcap.part makes the next name NAME-1, then NAME-2."""
    (tmp_path / "demo.mcap").write_bytes(b"x")
    first = safe_recording_path(tmp_path, "demo")
    assert first.name == "demo-1.mcap"
    (tmp_path / "demo-1.mcap.part").write_bytes(b"x")
    assert safe_recording_path(tmp_path, "demo").name == "demo-2.mcap"


def test_missing_directory_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match="does not exist"):
        safe_recording_path(tmp_path / "nope", "demo")


def test_find_leftover_parts(tmp_path: Path) -> None:
    """Only *.mcap.part files are leftovers; a .part a live recorder holds is not."""
    from teachapp.control.params import ControllerParams
    from teachapp.kinematics.mobile_manipulator import RobotDescription
    from teachapp.recording.writer import DemoRecorder

    (tmp_path / "a.mcap.part").write_bytes(b"x")
    (tmp_path / "b.mcap").write_bytes(b"x")
    (tmp_path / "c.txt.part").write_bytes(b"x")
    live = DemoRecorder.create(
        tmp_path / "live.mcap",
        description=RobotDescription.named(),
        params=ControllerParams(),
        fsync=False,
    )
    try:
        assert find_leftover_parts(tmp_path) == [tmp_path / "a.mcap.part"]
    finally:
        live.close()
    assert find_leftover_parts(tmp_path / "missing") == []
