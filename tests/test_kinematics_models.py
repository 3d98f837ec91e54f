"""Arm models: the named UR family, custom models from TOML/JSON, and bad model files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from teachapp.errors import ModelError, TeachappError
from teachapp.kinematics.arm_models import (
    ARM_MODELS,
    DEFAULT_MODEL,
    MODEL_NAMES,
    UR_JOINT_NAMES,
    ArmModel,
    get_arm_model,
    load_arm_model,
)
from teachapp.kinematics.dh import dh_frames
from teachapp.kinematics.mobile_manipulator import ArmKinematics, RobotDescription

UR10_TOML = """
name = "my-ur10"
d1 = 0.1273
a2 = -0.612
a3 = -0.5723
d4 = 0.163941
d5 = 0.1157
d6 = 0.0922
qd_max_rad_s = [2.0943951023931953, 2.0943951023931953, 3.141592653589793,
                3.141592653589793, 3.141592653589793, 3.141592653589793]
"""


def test_named_models_are_the_ur_family_with_ur_joint_names() -> None:
    """Eight named models, chimera-ur10 the default; each has UR's joint names, six positive
    speed limits, a2, a3 < 0 (UR's sign convention) and the UR-family DH structure."""
    assert set(MODEL_NAMES) == {
        "ur3",
        "ur5",
        "ur10",
        "ur3e",
        "ur5e",
        "ur10e",
        "ur16e",
        "chimera-ur10",
    }
    assert DEFAULT_MODEL == "chimera-ur10"
    assert RobotDescription().arm.name == "chimera-ur10"
    for arm in ARM_MODELS.values():
        assert arm.joint_names == UR_JOINT_NAMES
        assert arm.is_ur_family()
        assert arm.a2 < 0 and arm.a3 < 0
        assert all(v > 0 for v in arm.qd_max_rad_s)


def test_chimera_is_the_paper_table() -> None:
    """chimera-ur10 has the numbers of the paper's Section 2 (|a2| = 0.6127, |a3| = 0.5716,
    d1 = 0.118, d4 = 0.163941, d5 = 0.1157, d6 = 0.0922) in UR's signs."""
    arm = ARM_MODELS["chimera-ur10"]
    assert arm.dh_summary() == {
        "d1": 0.118,
        "a2": -0.6127,
        "a3": -0.5716,
        "d4": 0.163941,
        "d5": 0.1157,
        "d6": 0.0922,
    }


def test_models_are_immutable_and_hashable() -> None:
    """Models and descriptions are frozen (hashable, assignment refused)."""
    arm = ARM_MODELS["ur10"]
    assert hash(arm) == hash(ARM_MODELS["ur10"].model_copy())
    hash(RobotDescription.named("ur5"))
    with pytest.raises(Exception, match="frozen"):
        arm.name = "x"  # type: ignore[misc]


def test_custom_toml_with_the_six_numbers_equals_the_named_model(tmp_path: Path) -> None:
    """A TOML file with d1, a2, a3, d4, d5, d6 gives the same kinematics as the named ur10."""
    path = tmp_path / "my.toml"
    path.write_text(UR10_TOML, encoding="utf-8")
    arm = get_arm_model(str(path))
    assert arm.name == "my-ur10"
    q = np.random.default_rng(1).uniform(-3, 3, 6)
    np.testing.assert_allclose(dh_frames(arm, q)[6], dh_frames(ARM_MODELS["ur10"], q)[6])
    state = ArmKinematics(RobotDescription(arm=arm)).update(q)
    assert np.all(np.isfinite(state.jac_ee_base))


def test_custom_json_with_full_fields_round_trips(tmp_path: Path) -> None:
    """The JSON dump of a model loads back to an equal model (all fields, limits included)."""
    original = ARM_MODELS["ur16e"].model_copy(
        update={"name": "lab-ur16e", "q_min_rad": (-3.0,) * 6, "q_max_rad": (3.0,) * 6}
    )
    path = tmp_path / "lab.json"
    path.write_text(original.model_dump_json(), encoding="utf-8")
    assert load_arm_model(path) == original


BAD_FILES = {
    "syntax.toml": ("name = ", "not valid TOML"),
    "syntax.json": ("{name: 1}", "not valid JSON"),
    "list.json": ("[1, 2, 3]", "table/object"),
    "short.json": (
        json.dumps({"name": "x", "d_m": [0.1] * 5, "a_m": [0.0] * 6, "qd_max_rad_s": [1.0] * 6}),
        "d_m",
    ),
    "nan.json": (
        '{"name": "x", "d_m": [NaN, 0, 0, 0.1, 0.1, 0.1], "a_m": [0, -0.6, -0.5, 0, 0, 0],'
        ' "qd_max_rad_s": [1, 1, 1, 1, 1, 1]}',
        "finite",
    ),
    "alpha.toml": (
        UR10_TOML + "alpha_rad = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n",
        "UR-family",
    ),
    "limits.toml": (
        UR10_TOML + "q_min_rad = [1, 1, 1, 1, 1, 1]\nq_max_rad = [0, 0, 0, 0, 0, 0]\n",
        "below q_max_rad",
    ),
    "speed.toml": (UR10_TOML.replace("2.0943951023931953,", "-1.0,", 1), "positive"),
    "extra.toml": (UR10_TOML + "colour = 'blue'\n", "colour"),
    "partial.toml": (
        "name = 'x'\nd1 = 0.1\na2 = -0.5\nqd_max_rad_s = [1, 1, 1, 1, 1, 1]\n",
        "missing a3",
    ),
    "both.toml": (UR10_TOML + "d_m = [0.1, 0, 0, 0.1, 0.1, 0.1]\n", "not both"),
    "string.toml": (UR10_TOML.replace("d4 = 0.163941", "d4 = 'long'"), "d4 must be a number"),
    "zero_a2.toml": (UR10_TOML.replace("a2 = -0.612", "a2 = 0.0"), "non-zero"),
}


@pytest.mark.parametrize("filename", sorted(BAD_FILES))
def test_bad_model_files_raise_one_clear_model_error(tmp_path: Path, filename: str) -> None:
    """Every broken model file raises ModelError (a TeachappError) naming the file and what is
    wrong, never a raw pydantic/TOML/JSON exception."""
    text, fragment = BAD_FILES[filename]
    path = tmp_path / filename
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ModelError) as info:
        get_arm_model(str(path))
    assert isinstance(info.value, TeachappError)
    assert fragment in str(info.value)
    assert filename in str(info.value)


def test_unknown_names_and_missing_files(tmp_path: Path) -> None:
    """An unknown name lists the valid ones; a missing or unreadable file says so."""
    with pytest.raises(ModelError, match="valid: ur3, ur5"):
        get_arm_model("ur11")
    with pytest.raises(ModelError, match="cannot read"):
        get_arm_model(str(tmp_path / "absent.toml"))
    binary = tmp_path / "binary.json"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ModelError, match="cannot read"):
        get_arm_model(str(binary))


def test_validation_refuses_non_ur_structure_in_code() -> None:
    """Building an ArmModel with a1 ≠ 0 (not a UR-family arm) fails validation."""
    with pytest.raises(ValueError, match="UR-family"):
        ArmModel(
            name="odd",
            d_m=(0.1, 0.0, 0.0, 0.1, 0.1, 0.1),
            a_m=(0.05, -0.5, -0.4, 0.0, 0.0, 0.0),
            qd_max_rad_s=(math.pi,) * 6,
        )
