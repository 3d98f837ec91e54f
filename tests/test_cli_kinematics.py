"""`teachapp singularity`, `singularity-surface` and `models`: the CLI contract."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from teachapp.cli.main import main
from teachapp.kinematics.arm_models import ARM_MODELS, MODEL_NAMES
from teachapp.kinematics.dh import dh_frames, jacobian_geometric_m

Q = "0.3,-1.9,1.9,-1.57,-1.57,0.2"
CONTRACT_KEYS = {
    "det_j",
    "elbow",
    "wrist",
    "shoulder",
    "manipulability",
    "sigma_min",
    "nearest",
    "p56",
    "flange",
}


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_json_contract_matches_independent_linear_algebra(
    capsys: pytest.CaptureFixture[str], name: str
) -> None:
    """--json prints one object with the contract keys; det_j, manipulability and sigma_min are
    those of the 6×6 geometric flange Jacobian in Σ_M (numpy DH here), p56 and flange the DH
    frame 5 and 6 origins, elbow/wrist |sin q3|, |sin q5|."""
    code, out, err = _run(capsys, "singularity", "--model", name, "--q", Q, "--json")
    assert code == 0 and err == ""
    data = json.loads(out)
    assert CONTRACT_KEYS <= set(data)
    q = np.array([float(v) for v in Q.split(",")])
    arm = ARM_MODELS[name]
    jac = jacobian_geometric_m(arm, q)
    sv = np.linalg.svd(jac, compute_uv=False)
    assert data["det_j"] == pytest.approx(np.linalg.det(jac), abs=1e-12)
    assert data["manipulability"] == pytest.approx(math.sqrt(np.linalg.det(jac @ jac.T)))
    assert data["sigma_min"] == pytest.approx(sv[-1], abs=1e-12)
    assert data["elbow"] == pytest.approx(abs(math.sin(q[2])))
    assert data["wrist"] == pytest.approx(abs(math.sin(q[4])))
    frames = dh_frames(arm, q)
    assert data["p56"] == pytest.approx(frames[5][:3, 3].tolist(), abs=1e-12)
    assert data["flange"] == pytest.approx(frames[6][:3, 3].tolist(), abs=1e-12)
    assert data["nearest"] in ("elbow", "wrist", "shoulder")


def test_json_nearest_at_an_elbow_singularity(capsys: pytest.CaptureFixture[str]) -> None:
    """At q3 = 0 the JSON reports det_j ≈ 0, elbow = 0 and nearest = elbow; negative first
    angles are parsed as numbers, not options."""
    code, out, _ = _run(capsys, "singularity", "--q", "-0.4,-1.2,0,-1.0,1.1,0", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["nearest"] == "elbow" and data["elbow"] == 0.0
    assert abs(data["det_j"]) < 1e-12 and data["sigma_min"] < 1e-9


def test_table_without_json_is_readable(capsys: pytest.CaptureFixture[str]) -> None:
    """Without --json: one labelled line per measure, with units, and no JSON."""
    code, out, _ = _run(capsys, "singularity", "--model", "ur5", "--q", Q)
    assert code == 0
    for label in ("elbow", "wrist", "shoulder S", "det J", "manipulability", "sigma_min"):
        assert label in out
    assert "nearest" in out and " m" in out
    with pytest.raises(json.JSONDecodeError):
        json.loads(out)


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--q", "0,1,2,3,4"], "6 comma-separated"),
        (["--q", "0,1,2,3,4,5,6"], "got 7"),
        (["--q", "0,1,two,3,4,5"], "joint 3 is not a number"),
        (["--q", "0,1,2,nan,4,5"], "finite"),
        (["--q", "0,1,2,3,inf,5"], "finite"),
        (["--q", "0,1,2,3,4,-inf"], "finite"),
        (["--q", "0,1,2,3,4,5", "--model", "ur11"], "unknown model 'ur11'"),
        (["--q", "0,1,2,3,4,5", "--model", "missing.toml"], "cannot read model file"),
        ([], "Missing option '--q'"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], fragment: str
) -> None:
    """Wrong angle count, non-numbers, NaN/inf, unknown model, missing file, missing --q: exit
    code 2, one line on stderr saying what is wrong, nothing on stdout, no traceback."""
    code, out, err = _run(capsys, "singularity", *argv)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1 and fragment in err
    assert "Traceback" not in err


def test_custom_model_file_on_the_command_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """--model accepts a TOML file; the result equals that of the named model it copies."""
    path = tmp_path / "copy.toml"
    arm = ARM_MODELS["ur10e"]
    lines = [f"{k} = {v!r}" for k, v in arm.dh_summary().items()]
    lines += ["name = 'copy'", f"qd_max_rad_s = {list(arm.qd_max_rad_s)!r}"]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    _, out_file, _ = _run(capsys, "singularity", "--model", str(path), "--q", Q, "--json")
    _, out_named, _ = _run(capsys, "singularity", "--model", "ur10e", "--q", Q, "--json")
    a, b = json.loads(out_file), json.loads(out_named)
    assert a.pop("model") == "copy" and b.pop("model") == "ur10e"
    assert a == b


def test_every_help_shows_an_example(capsys: pytest.CaptureFixture[str]) -> None:
    """`--help` of each kinematics command exits 0 and shows an example command line."""
    for command in ("singularity", "singularity-surface", "models", "urdf"):
        code, out, _ = _run(capsys, command, "--help")
        assert code == 0
        assert f"Example: teachapp {command}" in out


def test_surface_figure_is_written(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """singularity-surface writes a PNG (signature bytes) and reports progress and the path."""
    out_file = tmp_path / "figure1.png"
    code, out, _ = _run(capsys, "singularity-surface", "--out", str(out_file), "--samples", "40")
    assert code == 0
    assert out_file.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "drawing" in out and str(out_file) in out


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--out", "figure.jpg"], "PNG"),
        (["--out", "no/such/dir/figure.png"], "does not exist"),
        (["--out", "f.png", "--samples", "3"], "--samples"),
        (["--out", "f.png", "--v-max", "-1"], "--v-max"),
        (["--out", "f.png", "--model", "ur11"], "unknown model"),
    ],
)
def test_surface_bad_arguments(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    args: list[str],
    fragment: str,
) -> None:
    """Bad figure arguments: exit code 2, one line, nothing drawn."""
    monkeypatch.chdir(tmp_path)
    code, out, err = _run(capsys, "singularity-surface", *args)
    assert code == 2 and fragment in err and err.count("\n") == 1
    assert out == "" and not list(tmp_path.iterdir())


def test_models_lists_every_model(capsys: pytest.CaptureFixture[str]) -> None:
    """`models` names all eight models with their d1; --json round-trips their DH tables."""
    code, out, _ = _run(capsys, "models")
    assert code == 0
    for name, arm in ARM_MODELS.items():
        assert name in out and f"{arm.d1:.6g}" in out
    code, out, _ = _run(capsys, "models", "--json")
    data = json.loads(out)
    assert {n: tuple(m["d_m"]) for n, m in data.items()} == {
        n: m.d_m for n, m in ARM_MODELS.items()
    }


def test_urdf_command_writes_a_loadable_urdf(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """`urdf` writes a URDF that pinocchio parses into the six UR joints whose flange pose is
    the DH flange pose in the arm base; --package-uris switches the mesh URIs; a wrong suffix
    is exit code 2."""
    import pinocchio as pin

    out_file = tmp_path / "robot.urdf"
    code, out, _ = _run(capsys, "urdf", "--model", "ur5e", "--out", str(out_file))
    assert code == 0 and str(out_file) in out
    model = pin.buildModelFromUrdf(str(out_file))
    data = model.createData()
    q = np.array([0.2, -1.0, 1.2, -0.3, 0.9, 0.1])
    pin.framesForwardKinematics(model, data, q)
    T_arm_flange = (
        data.oMf[model.getFrameId("arm_base")].inverse() * data.oMf[model.getFrameId("flange")]
    )
    np.testing.assert_allclose(
        T_arm_flange.homogeneous, dh_frames(ARM_MODELS["ur5e"], q)[6], atol=1e-12
    )
    assert "file://" in out_file.read_text(encoding="utf-8")
    code, _, _ = _run(capsys, "urdf", "--out", str(out_file), "--package-uris")
    assert code == 0 and "package://example-robot-data/" in out_file.read_text(encoding="utf-8")
    code, _, err = _run(capsys, "urdf", "--out", str(tmp_path / "robot.xml"))
    assert code == 2 and ".urdf" in err


def test_installed_console_script_exit_codes() -> None:
    """The installed `teachapp` script: 0 and JSON for good input, 2 and one stderr line for a
    wrong number of angles (a real process, no traceback)."""
    script = shutil.which("teachapp") or str(Path(sys.executable).parent / "teachapp")
    good = subprocess.run(
        [script, "singularity", "--model", "ur10", "--q", Q, "--json"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert good.returncode == 0, good.stderr
    assert CONTRACT_KEYS <= set(json.loads(good.stdout))
    bad = subprocess.run(
        [script, "singularity", "--q", "1,2,3"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert bad.returncode == 2
    assert bad.stdout == "" and bad.stderr.count("\n") == 1
    assert "Traceback" not in bad.stderr
