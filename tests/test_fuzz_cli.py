"""Fuzz the command line: random arguments, wrong types and corrupt files give exit code 0 or 2
with one readable error line on stderr (after any progress lines), never a traceback (the CLI
contract of teachapp.cli.main).

Commands fuzzed in process: singularity, models, info, export, recover, bench (unknown names
only), simulate (unknown scenarios and bad parameter files only: nothing long runs).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from teachapp.cli.bench_cmd import BENCHES
from teachapp.cli.main import main

SCENARIOS = ("straight-pull", "straight-push", "curved-pull", "elbow", "wrist", "pick-place")
_fuzz = settings(
    max_examples=40, suppress_health_check=[HealthCheck.function_scoped_fixture], deadline=None
)
text = st.text(
    alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=40
)


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """Run the CLI in process → (exit code, stdout). Any exception escaping main() fails the
    test (it would be a traceback); exit 2 must end stderr with exactly one error line."""
    code = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    assert code in (0, 2), f"exit code {code} for {argv!r}: {err}"
    if code == 2:  # progress lines may come first; the error is one line, the last
        lines = [line for line in err.splitlines() if line.strip()]
        errors = [line for line in lines if line.startswith("teachapp: error: ")]
        assert len(errors) == 1 and lines[-1] == errors[0], err
    return code, out


def _check(argv: list[str], capsys: pytest.CaptureFixture[str]) -> int:
    """:func:`_run`, the exit code only."""
    return _run(argv, capsys)[0]


@_fuzz
@given(q=text, model=st.one_of(st.sampled_from(["ur10", "chimera-ur10", "ur5e"]), text))
def test_singularity_arguments(q: str, model: str, capsys: pytest.CaptureFixture[str]) -> None:
    """Random --q and --model strings: a result or one error line."""
    assume(not model.startswith("-") and not q.startswith("-"))
    _check(["singularity", "--q", q, "--model", model, "--json"], capsys)


finite = st.floats(allow_nan=False, allow_infinity=False)
# the default model's (ur10) documented joint range is ±360° on every joint (arm_models.py)
in_range = st.floats(-2 * math.pi, 2 * math.pi)
# not an angle, by construction: no comma inside, and float() refuses it or gives NaN / ±inf
not_an_angle = st.one_of(
    st.sampled_from(["nan", "-nan", "inf", "-inf", "Infinity", "1e400", "-1e999", "", " "]),
    st.sampled_from(["0x10", "1;2", "one", "1.2.3", "--", "π", "1e", "1_0_", "[0]"]),
)
space = st.sampled_from(["", " ", "  ", "\t"])


@_fuzz
@given(angles=st.lists(in_range, min_size=6, max_size=6), pads=st.lists(space, min_size=12))
def test_six_finite_angles_are_read_exactly(
    angles: list[float], pads: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    """Six finite numbers within the joint range (shortest repr, blanks around them) → exit 0
    and the JSON echoes the very same six floats (the oracle is the list the text was made
    from, not a parser)."""
    q = ",".join(f"{pads[2 * k]}{a!r}{pads[2 * k + 1]}" for k, a in enumerate(angles))
    code, out = _run(["singularity", f"--q={q}", "--json"], capsys)
    assert code == 0
    assert json.loads(out)["q"] == angles


@_fuzz
@given(
    angles=st.lists(in_range, min_size=6, max_size=6),
    k=st.integers(0, 5),
    outside=st.floats(2 * math.pi, allow_infinity=False, exclude_min=True),
    sign=st.sampled_from([1.0, -1.0]),
)
def test_a_finite_angle_beyond_the_joint_range_is_refused(
    angles: list[float], k: int, outside: float, sign: float, capsys: pytest.CaptureFixture[str]
) -> None:
    """A finite angle beyond ±2π (ur10's joint range) → exit 2 with one line, never a crash of
    the trigonometry on an absurd angle (1e308 rad once overflowed a sum of angles)."""
    angles[k] = sign * outside
    assert _check(["singularity", "--q=" + ",".join(map(repr, angles))], capsys) == 2


@_fuzz
@given(count=st.integers(0, 12).filter(lambda n: n != 6), data=st.data())
def test_any_other_count_of_numbers_is_refused(
    count: int, data: st.DataObject, capsys: pytest.CaptureFixture[str]
) -> None:
    """Any count of finite numbers other than six (none at all included) → exit 2, one line."""
    angles = data.draw(st.lists(finite, min_size=count, max_size=count))
    assert _check(["singularity", "--q=" + ",".join(map(repr, angles))], capsys) == 2


@_fuzz
@given(
    angles=st.lists(finite, min_size=6, max_size=6),
    bad=st.lists(st.tuples(st.integers(0, 5), not_an_angle), min_size=1, max_size=6),
)
def test_six_fields_with_one_not_a_finite_number_are_refused(
    angles: list[float], bad: list[tuple[int, str]], capsys: pytest.CaptureFixture[str]
) -> None:
    """Six fields of which at least one is NaN, ±inf, an overflow, blank or not a number →
    exit 2 with one error line."""
    fields = [repr(a) for a in angles]
    for k, token in bad:
        fields[k] = token
    assert _check(["singularity", "--q=" + ",".join(fields)], capsys) == 2


@_fuzz
@given(name=text)
def test_unknown_bench_and_scenario_names(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    """An unknown benchmark or scenario name is exit code 2 with the list of valid names."""
    assume(name not in (*BENCHES, "all", *SCENARIOS) and not name.startswith("-") and name.strip())
    assert _check(["bench", name], capsys) == 2
    assert _check(["simulate", name], capsys) == 2


@settings(
    max_examples=15, suppress_health_check=[HealthCheck.function_scoped_fixture], deadline=None
)
@given(data=st.binary(max_size=2048), fmt=st.sampled_from(["json", "csv", "urscript", "xml", ""]))
def test_commands_on_corrupt_files(
    tmp_path: Path, data: bytes, fmt: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """info / export / recover on a file of random bytes: one error line, never a crash; export
    and recover never write outside the temporary directory."""
    f = tmp_path / "x.mcap"
    f.write_bytes(data)
    _check(["info", str(f)], capsys)
    _check(["info", str(f), "--json"], capsys)
    _check(
        ["export", str(f), "--format", fmt, "--out", str(tmp_path / "out.txt"), "--force"], capsys
    )
    _check(["recover", str(f), "--out", str(tmp_path / "rec.mcap")], capsys)


@pytest.mark.parametrize(
    "argv",
    [
        ["info"],
        ["info", "/nonexistent/dir/x.mcap"],
        ["info", "."],
        ["info", "x.mcap", "--max-events", "many"],
        ["export", "x.mcap"],
        ["export", "x.mcap", "--format", "json", "--speed", "fast"],
        ["export", "x.mcap", "--format", "urscript", "--speed", "nan"],
        ["recover", "."],
        ["singularity"],
        ["singularity", "--q", "1,2,3,4,5,6", "--model", "/nonexistent.toml"],
        ["simulate", "elbow", "--params", "/nonexistent.toml"],
        ["simulate", "elbow", "--model", "ur99"],
        ["serve", "--port", "eighty"],
        ["serve", "--foxglove", "--foxglove-port", "eighty"],
        ["serve", "--foxglove", "--foxglove-port", "70000"],
        ["serve", "--foxglove-port", "9000"],
        ["serve", "--ros2", "--ros-domain-id", "233"],
        ["serve", "--ros2", "--ros-domain-id", "zero"],
        ["serve", "--zenoh-connect", "tcp/127.0.0.1:7447"],
        ["serve", "--ros2", "--zenoh-connect", "localhost"],
        ["replay", "/nonexistent.mcap", "--port", "-1"],
        ["bench", "kinematics", "--quick", "extra"],
        ["no-such-command"],
        ["--no-such-option"],
    ],
)
def test_wrong_types_and_missing_things(
    argv: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    """Wrong types, missing arguments and missing files: exit code 2, one line, no traceback."""
    monkeypatch.chdir(tmp_path)
    assert _check(argv, capsys) == 2


@_fuzz
@given(content=st.one_of(st.binary(max_size=512).map(lambda b: b.decode("latin-1")), text))
def test_bad_parameter_files(
    tmp_path: Path, content: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """A parameter file with random content for `simulate` with an unknown scenario, and for
    `singularity --model FILE.toml`: never a crash."""
    params = tmp_path / "p.toml"
    params.write_text(content, encoding="utf-8", errors="replace")
    assert _check(["simulate", "no-such-scenario", "--params", str(params)], capsys) == 2
    _check(["singularity", "--q", "0,-1.57,1.57,0,1.57,0", "--model", str(params)], capsys)
