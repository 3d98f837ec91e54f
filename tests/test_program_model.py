"""The program document, its validation findings, and how export and run refuse a bad one.

Programs are built from joint targets with pinocchio's forward kinematics (the TCP pose of
each move, independent of teachapp's ArmKinematics), so a finding is a property of the poses.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from teachapp.cli.main import main
from teachapp.control.params import ControllerParams
from teachapp.errors import InvalidInputError
from teachapp.kinematics.mobile_manipulator import (
    FRAME_ARM_BASE,
    FRAME_TCP,
    RobotDescription,
    build_arm_model,
)
from teachapp.program.model import (
    SCHEMA_VERSION,
    BasePose,
    GripperStep,
    MoveStep,
    Program,
    TcpPose,
    WaitStep,
    effective_blend_m,
    load_program,
    parse_program,
    program_json,
    save_program,
)
from teachapp.program.validate import FindingCode, Severity, validate_program

DESC = RobotDescription()
Q_A = (0.0, -1.9, 1.9, -1.57, -1.57, 0.0)


def tcp_pose(q: tuple[float, ...]) -> TcpPose:
    """The TCP pose in the arm base frame from pinocchio's frames directly."""
    model = build_arm_model(DESC)
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, float))
    T = data.oMf[model.getFrameId(FRAME_ARM_BASE)].inverse() * data.oMf[model.getFrameId(FRAME_TCP)]
    x, y, z, w = pin.Quaternion(T.rotation).coeffs()  # pinocchio stores (x, y, z, w)
    p = T.translation
    return TcpPose(
        position_arm_m=(float(p[0]), float(p[1]), float(p[2])),
        quat_arm_xyzw=(float(x), float(y), float(z), float(w)),
        source="model",
    )


def move(q: tuple[float, ...], **kw: object) -> MoveStep:
    return MoveStep(
        q_rad=(q[0], q[1], q[2], q[3], q[4], q[5]),
        tcp_pose=tcp_pose(q),
        base_pose_world=BasePose(x_m=0.0, y_m=0.0, theta_rad=0.0),
        **kw,  # type: ignore[arg-type]
    )


def turned(dq1: float) -> tuple[float, ...]:
    return (Q_A[0] + dq1, *Q_A[1:])


def codes(program: Program, params: ControllerParams | None = None) -> list[tuple[int, str]]:
    return [(f.step_index, f.code.value) for f in validate_program(program, params=params)]


def test_round_trip_and_schema() -> None:
    """A program survives save → load unchanged; its file names the schema version; the
    discriminator `kind` picks the step type."""
    prog = Program(
        name="pick",
        steps=[move(Q_A), GripperStep(action="close"), WaitStep(seconds=0.5), move(turned(0.5))],
    )
    again = parse_program(program_json(prog))
    assert again == prog
    doc = json.loads(program_json(prog))
    assert doc["schema_version"] == SCHEMA_VERSION
    assert [s["kind"] for s in doc["steps"]] == ["move", "gripper", "wait", "move"]


@pytest.mark.parametrize(
    ("edit", "says"),
    [
        (lambda d: d["steps"][1].update(kind="teleport"), "teleport"),
        (lambda d: d["steps"][0].update(speed=float("nan")), "finite"),
        (lambda d: d.update(schema_version=SCHEMA_VERSION + 1), "newer"),
        (lambda d: d["steps"][0].update(extra_field=1), "extra_field"),
        (lambda d: d["steps"][0]["tcp_pose"].update(quat_arm_xyzw=[0, 0, 0, 2]), "unit"),
        (lambda d: d.update(name="not an identifier"), "identifier"),
    ],
)
def test_malformed_document_is_one_line(edit: object, says: str) -> None:
    """A hand-edited document with an unknown kind, NaN, a newer schema, an unknown field, a
    non-unit quaternion or a bad name: one InvalidInputError line that names the problem."""
    doc = json.loads(program_json(Program(name="p", steps=[move(Q_A), WaitStep(seconds=1)])))
    edit(doc)  # type: ignore[operator]
    text = json.dumps(doc, allow_nan=True)
    with pytest.raises(InvalidInputError) as err:
        parse_program(text)
    assert "\n" not in str(err.value) and says in str(err.value)


def test_save_never_overwrites_unless_asked(tmp_path: Path) -> None:
    prog = Program(name="p", steps=[move(Q_A)])
    path = save_program(prog, tmp_path / "p.program.json")
    path.write_text("old")
    with pytest.raises(InvalidInputError):
        save_program(prog, path)
    assert path.read_text() == "old"
    save_program(prog, path, force=True)
    assert load_program(path) == prog
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.program.json"]


def test_joint_limit_is_an_error_at_its_step() -> None:
    """A joint target beyond the arm model's limit is an error at that step."""
    limit = DESC.arm.q_max_rad[0]
    bad = (limit + 0.1, *Q_A[1:])
    findings = validate_program(Program(name="p", steps=[move(Q_A), move(bad)]))
    assert [(f.step_index, f.code, f.severity) for f in findings] == [
        (1, FindingCode.JOINT_LIMIT, Severity.ERROR)
    ]


def test_linear_move_through_the_shoulder_guard_zone() -> None:
    """A TCP line whose chord passes near the base axis (q1 turned by 2.4 rad) goes to |S| ≈ 0.09
    m: with the shoulder guard on (t_S = 0.15 m) the linear move is refused, the same joint
    move is not; with the guard off the linear move passes; turned 2.8 rad the line cannot be
    followed at all (singular / out of reach)."""
    on = ControllerParams(shoulder_guard=True)
    lin = Program(name="p", steps=[move(Q_A), move(turned(2.4), motion="linear", speed=0.2)])
    joint = Program(name="p", steps=[move(Q_A), move(turned(2.4))])
    assert codes(lin, on) == [(1, "guard_zone")]
    assert codes(joint, on) == []
    assert codes(lin, ControllerParams(shoulder_guard=False)) == []
    far = Program(name="p", steps=[move(Q_A), move(turned(2.8), motion="linear", speed=0.2)])
    assert codes(far) == [(1, "singular_path")]


def test_blends_overlap_and_actions_make_stop_points() -> None:
    """A blend larger than half the distance to a neighbour is an error; a blended move
    followed by an action is a stop point (warning) and is executed without blend."""
    a, b, c = move(Q_A, blend_m=0.01), move(turned(0.3), blend_m=0.5), move(turned(0.6))
    prog = Program(name="p", steps=[a, b, c])
    d_ab = float(np.linalg.norm(np.subtract(a.tcp_pose.position_arm_m, b.tcp_pose.position_arm_m)))
    assert 0.5 > 0.5 * d_ab  # the oracle: the blend of b is larger than half of |ab|
    assert (1, "blend_overlap") in codes(prog)
    stop = Program(name="p", steps=[a, GripperStep(action="close"), c])
    findings = validate_program(stop)
    assert [(f.step_index, f.code, f.severity) for f in findings] == [
        (0, FindingCode.STOP_POINT, Severity.WARNING)
    ]
    assert effective_blend_m(stop.steps, 0) == 0.0
    assert effective_blend_m(prog.steps, 0) == 0.01


@pytest.fixture()
def bad_programs(tmp_path: Path) -> dict[str, Path]:
    good = json.loads(program_json(Program(name="p", steps=[move(Q_A), move(turned(0.3))])))
    out = {}
    for name, edit in {
        "unknown kind": lambda d: d["steps"][1].update(kind="fly"),
        "NaN": lambda d: d["steps"][1].update(acceleration=math.nan),
        "joint outside its limits": lambda d: d["steps"][1]["q_rad"].__setitem__(0, 7.0),
        "newer schema": lambda d: d.update(schema_version=SCHEMA_VERSION + 1),
    }.items():
        doc = json.loads(json.dumps(good))
        edit(doc)
        path = tmp_path / f"{name.replace(' ', '_')}.program.json"
        path.write_text(json.dumps(doc, allow_nan=True))
        out[name] = path
    return out


@pytest.mark.parametrize(
    "kind", ["unknown kind", "NaN", "joint outside its limits", "newer schema"]
)
def test_export_and_run_refuse_a_bad_program(
    kind: str, bad_programs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """export (urscript) and run refuse it: exit 2, one error line, and an existing output
    file is left as it was (nothing is written)."""
    path = bad_programs[kind]
    script, run_out = tmp_path / "p.script", tmp_path / "r.mcap"
    script.write_text("keep")
    for argv in (
        ["export", str(path), "--format", "urscript", "--out", str(script), "--force"],
        ["run", str(path), "--out", str(run_out)],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert [line for line in err.splitlines() if line.strip()][-1].startswith(
            "teachapp: error: "
        )
        assert len([line for line in err.splitlines() if line.startswith("teachapp:")]) == 1
        assert "Traceback" not in err
    assert script.read_text() == "keep"
    assert not run_out.exists()


def test_the_published_schema_is_the_models() -> None:
    """docs/program.schema.json is the model's JSON schema (regenerate it when the model
    changes: `json.dumps(program_json_schema(), indent=2)`)."""
    from teachapp.program.model import program_json_schema

    published = Path(__file__).parent.parent / "docs" / "program.schema.json"
    assert json.loads(published.read_text()) == program_json_schema()
