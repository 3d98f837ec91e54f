"""Controller parameters: Table 1 defaults, validation, TOML loading, JSON round trip."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from teachapp.control.params import ControllerGains, ControllerParams, load_params, zone_radii_m
from teachapp.errors import InvalidInputError, TeachappError
from teachapp.kinematics.mobile_manipulator import RobotDescription


def test_defaults_are_the_papers_table_1() -> None:
    """The defaults are Table 1 of the paper (CONTROL_SPEC.md §3.9), guards on."""
    p = ControllerParams()
    assert (p.r_inner_m, p.r_outer_m) == (0.48, 0.8)
    assert p.damping_linear_n_s_m == (40.0, 40.0, 40.0)
    assert p.damping_angular_nm_s_rad == (2.0, 2.0, 2.0)
    assert p.damping_base == (50.0, 1.0, 7.0)
    assert (p.k_pull_n_m, p.k_push_n_m, p.k_elbow_n_rad, p.k_wrist_nm_rad) == (140, 300, 30, 1)
    assert (p.t_elbow_rad, p.t_wrist_lo_rad, p.t_wrist_hi_rad) == (1.2, -2.45, -0.6)
    assert p.elbow_guard and p.wrist_guard and p.guard_profile == "linear"
    assert p.joint_rate_solver == "inverse"  # the paper's J⁻¹; DLS only when asked


def test_every_field_documents_its_unit_or_meaning() -> None:
    """Each field has a description (units in brackets where it has one)."""
    for name, field in ControllerParams.model_fields.items():
        assert field.description, name


@pytest.mark.parametrize(
    "bad",
    [
        {"r_inner_m": 0.9, "r_outer_m": 0.8},
        {"damping_linear_n_s_m": (40.0, 0.0, 40.0)},
        {"damping_base": (50.0, 1.0, -7.0)},
        {"t_wrist_lo_rad": -0.5, "t_wrist_hi_rad": -0.6},
        {"t_wrist_hi_rad": 0.2},
        {"k_pull_n_m": -1.0},
        {"k_push_n_m": float("nan")},
        {"t_elbow_rad": 4.0},
        {"guard_profile": "cubic"},
        {"no_such_field": 1},
    ],
)
def test_invalid_parameters_are_rejected(bad: dict[str, object]) -> None:
    """Validation rejects non-physical values (r_i ≥ r_o, damping ≤ 0, wrong band, NaN, typos)."""
    with pytest.raises(ValidationError):
        ControllerParams.model_validate(bad)


def test_load_params_from_toml_keeps_defaults_for_missing_fields(tmp_path: Path) -> None:
    """A TOML file sets some fields (top level or [controller]); the rest stay Table 1."""
    top = tmp_path / "p.toml"
    top.write_text("k_pull_n_m = 200.0\nelbow_guard = false\ndamping_base = [60, 1, 8]\n")
    p = load_params(top)
    assert p.k_pull_n_m == 200.0 and not p.elbow_guard and p.damping_base == (60.0, 1.0, 8.0)
    assert p.k_push_n_m == 300.0
    nested = tmp_path / "n.toml"
    nested.write_text("[controller]\nr_outer_m = 0.9\n")
    assert load_params(nested).r_outer_m == 0.9


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("k_pull_n_m = \n", "not valid TOML"),
        ("k_pul_n_m = 3.0\n", "k_pul_n_m"),
        ("r_inner_m = 0.9\n", "r_inner_m"),
        ('k_push_n_m = "stiff"\n', "k_push_n_m"),
    ],
)
def test_bad_parameter_files_raise_a_teachapp_error_naming_the_problem(
    tmp_path: Path, text: str, needle: str
) -> None:
    """Corrupt or invalid files raise InvalidInputError whose message names file and field."""
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InvalidInputError) as info:
        load_params(path)
    assert needle in str(info.value) and str(path) in str(info.value)
    assert isinstance(info.value, TeachappError)


def test_missing_file_is_a_teachapp_error(tmp_path: Path) -> None:
    """A missing file is reported, not a traceback."""
    with pytest.raises(InvalidInputError):
        load_params(tmp_path / "absent.toml")


def test_params_round_trip_through_json() -> None:
    """What a recording stores (JSON) rebuilds the same parameters."""
    p = ControllerParams(k_pull_n_m=123.0, wrist_guard=False, joint_rate_solver="dls")
    text = p.model_dump_json()
    assert json.loads(text)["k_pull_n_m"] == 123.0
    assert ControllerParams.model_validate_json(text) == p


def test_gains_are_plain_inverses_and_take_the_anchor_from_the_mount() -> None:
    """ControllerGains holds 1/B and AP from the robot description (Table 1's AP)."""
    desc = RobotDescription.named("chimera-ur10")
    g = ControllerGains.from_params(ControllerParams(), desc)
    assert g.inv_b_v == (1 / 40.0,) * 3 and g.inv_b_w == (0.5,) * 3
    assert g.inv_b_base_x == 1 / 50.0 and g.inv_b_base_theta == 1 / 7.0
    assert (g.anchor_x_m, g.anchor_y_m) == desc.mount.anchor_base_m[:2] == (-0.28, 0.0)


@settings(max_examples=100)
@given(
    r_i=st.one_of(st.floats(allow_nan=True), st.none(), st.text(max_size=3), st.booleans()),
    r_o=st.one_of(st.floats(allow_nan=True), st.none(), st.text(max_size=3), st.booleans()),
)
def test_zone_radii_of_a_recordings_params(r_i: object, r_o: object) -> None:
    """zone_radii_m reads (r_i, r_o) from a recording's parameters dict (or a model) when both
    are finite numbers with 0 < r_i < r_o, and is otherwise the default pair, which is
    ControllerParams' own; the dict and the model of the same numbers agree."""
    default = (ControllerParams().r_inner_m, ControllerParams().r_outer_m)
    assert zone_radii_m(None) == zone_radii_m({}) == default
    got = zone_radii_m({"r_inner_m": r_i, "r_outer_m": r_o})
    valid = (
        all(type(v) is float and math.isfinite(v) for v in (r_i, r_o)) and 0.0 < r_i < r_o  # type: ignore[operator]
    )
    assert got == ((r_i, r_o) if valid else default)
    if valid:
        model = ControllerParams(r_inner_m=r_i, r_outer_m=r_o)  # type: ignore[arg-type]
        assert zone_radii_m(model) == got
        assert zone_radii_m(json.loads(model.model_dump_json())) == got
