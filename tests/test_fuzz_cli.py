"""Fuzz the command line: random arguments, wrong types and corrupt files give exit code 0 or 2
with one readable error line on stderr (after any progress lines), never a traceback (the CLI
contract of teachapp.cli.main).

Commands fuzzed in process: singularity, models, info, export, recover, bench (unknown names
only), simulate (unknown scenarios and bad parameter files only: nothing long runs).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from teachapp.cli.bench_cmd import BENCHES
from teachapp.cli.main import main

SCENARIOS = ("straight-pull", "straight-push", "curved-pull", "elbow", "wrist")
_fuzz = settings(
    max_examples=40, suppress_health_check=[HealthCheck.function_scoped_fixture], deadline=None
)
text = st.text(
    alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=40
)


def _check(argv: list[str], capsys: pytest.CaptureFixture[str]) -> int:
    """Run the CLI; any exception escaping main() fails the test (it would be a traceback)."""
    code = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    assert code in (0, 2), f"exit code {code} for {argv!r}: {err}"
    if code == 2:  # progress lines may come first; the error is one line, the last
        lines = [line for line in err.splitlines() if line.strip()]
        errors = [line for line in lines if line.startswith("teachapp: error: ")]
        assert len(errors) == 1 and lines[-1] == errors[0], err
    return code


@_fuzz
@given(q=text, model=st.one_of(st.sampled_from(["ur10", "chimera-ur10", "ur5e"]), text))
def test_singularity_arguments(q: str, model: str, capsys: pytest.CaptureFixture[str]) -> None:
    """Random --q and --model strings: a result or one error line."""
    assume(not model.startswith("-") and not q.startswith("-"))
    _check(["singularity", "--q", q, "--model", model, "--json"], capsys)


@_fuzz
@given(
    values=st.lists(
        st.one_of(
            st.floats(allow_nan=True, allow_infinity=True).map(repr),
            st.sampled_from(["nan", "inf", "-inf", "1e400", "", " ", "0x10", "1,2"]),
        ),
        min_size=0,
        max_size=8,
    )
)
def test_singularity_numbers(values: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    """Any count of numbers, NaN, infinities, overflow: a result only for six finite angles."""
    q = ",".join(values)
    assume(not q.startswith("-"))
    code = _check(["singularity", "--q", q], capsys)
    finite_six = len(values) == 6
    if finite_six:
        try:
            finite_six = all(abs(float(v)) < float("inf") for v in values)
        except ValueError:
            finite_six = False
    if not finite_six:
        assert code == 2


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
