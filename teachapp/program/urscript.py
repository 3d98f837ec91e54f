"""A program as URScript: a ``.script`` file a UR controller runs as it is.

::

    # teachapp program pick_place (from pick_place.mcap)
    # TCP and payload as taught; movel poses: teachapp's model of each joint target
    def pick_place():
      set_tcp(p[0, 0, 0, 0, 0, 0])
      set_payload(0.0)
      # step 0: move "approach" (first move: slow)
      movej([0.12, -1.76, 1.80, -1.61, -1.57, 0.05], a=0.35, v=0.2625)
      # step 2: gripper close
      set_tool_digital_out(0, True)
      sleep(0.5)
      set_payload(2.0)
      # step 4: base to x=-0.23 m, y=0.00 m, theta=0.0000 rad (world) ─ the arm program cannot
      # drive the MiR: …
      movel(p[-0.81, 0.0, 0.61, 0.0, 3.14, 0.0], a=1.2, v=0.25, r=0.02)
      …
    end
    pick_place()            ← only for PolyScope's Script node (--load polyscope, the default)

- ``--load polyscope`` (default): the file ends with the call ``name()``: a PolyScope *Script*
  node (file mode) runs the definition and then the call. ``--load socket``: no trailing call;
  sent to the controller's primary/secondary interface (port 30001/30002) the ``def … end`` is
  run as a program by itself.
- Joint moves: ``movej`` of the taught joint angles (independent of calibration). Linear moves:
  ``movel`` of the TCP pose in the arm base frame (rotation vector), which is the pose the robot
  reported when taught where the program has one (``tcp_pose.source = "robot"``), else
  teachapp's model of the joint target (a comment at the top says which).
- Each move has its ``a``, ``v`` and ``r``; a move followed by an action (or the last move) has
  no blend (:func:`teachapp.program.model.effective_blend_m`); the first move runs at
  ``FIRST_MOVE_SCALE`` of its speed and acceleration.
- Gripper: ``set_tool_digital_out(n, value)`` + ``sleep(settle)`` + ``set_payload`` (the part
  added on close, removed on open); ``GripperConfig.close_script`` / ``open_script`` replace the
  output line (e.g. a URCap's function: such functions exist only inside PolyScope programs
  that include the URCap's installation, never over the socket).
- A wait is ``sleep(s)``; a set-output step ``set_tool_digital_out`` / ``set_standard_digital_out``.
- A base move is a comment block: the arm program cannot drive the MiR.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from teachapp.errors import InvalidInputError
from teachapp.geometry.rotation import matrix_from_quat_xyzw
from teachapp.program.model import (
    GripperStep,
    MoveStep,
    Program,
    SetOutputStep,
    WaitStep,
    effective_blend_m,
)
from teachapp.program.run import FIRST_MOVE_SCALE
from teachapp.program.trajectory import base_moves

SUFFIX = ".script"
LOAD_MODES: tuple[str, ...] = ("polyscope", "socket")
LoadMode = Literal["polyscope", "socket"]


def _comment(text: str) -> str:
    """Text safe inside a URScript comment (one line, printable)."""
    return "".join(ch if ch.isprintable() else " " for ch in text).replace('"', "'")


def _f(v: float) -> str:
    return f"{v:.8g}"


def _rotvec(quat_xyzw: tuple[float, float, float, float]) -> tuple[float, float, float]:
    """The rotation vector (axis · angle) [rad] of a unit quaternion (x, y, z, w)."""
    import pinocchio as pin

    w = pin.log3(matrix_from_quat_xyzw(quat_xyzw))
    return float(w[0]), float(w[1]), float(w[2])


def _bool(value: bool) -> str:
    return "True" if value else "False"


def urscript_of_program(program: Program, *, load: str = "polyscope") -> str:
    """The URScript text of ``program`` (module docstring). The program should be valid
    (:func:`teachapp.program.validate.require_valid`); this only writes it."""
    if load not in LOAD_MODES:
        raise InvalidInputError(f"unknown --load {load!r}; valid: {', '.join(LOAD_MODES)}")
    moves = program.moves()
    if not moves:
        raise InvalidInputError("the program has no move step: there is nothing to export")
    name = program.name
    sources = {m.tcp_pose.source for _, m in moves if m.motion == "linear"}
    if not sources:
        pose_note = "no linear moves (joint moves need no TCP pose)"
    elif sources == {"robot"}:
        pose_note = "movel poses: the TCP pose the robot reported when taught"
    elif sources == {"model"}:
        pose_note = "movel poses: teachapp's kinematic model of each joint target"
    else:
        pose_note = "movel poses: as reported by the robot, else teachapp's model (per move)"
    src = f" (from {_comment(program.source)})" if program.source else ""
    lines = [
        f"# teachapp program {name}{src}, schema {program.schema_version}",
        f"# {len(program.steps)} steps; joint angles [rad] in UR order and sign; {pose_note}",
        "# The arm program cannot drive the mobile base: each base step is a comment block.",
        f"def {name}():",
    ]
    tcp = program.tcp
    rx, ry, rz = tcp.rotvec_flange_rad
    x, y, z = tcp.offset_flange_m
    payload = program.payload_kg
    lines += [
        "  # TCP and payload as the program was taught (payload without a part)",
        f"  set_tcp(p[{_f(x)}, {_f(y)}, {_f(z)}, {_f(rx)}, {_f(ry)}, {_f(rz)}])",
        f"  set_payload({_f(payload)})",
    ]
    g = program.gripper
    first = moves[0][0]
    base_prev: tuple[float, float, float] | None = None
    for i, step in enumerate(program.steps):
        label = f' "{_comment(step.label)}"' if step.label else ""
        if isinstance(step, MoveStep):
            bx, by, bth = step.base_tuple()
            if base_prev is not None and base_moves(base_prev, (bx, by, bth)):
                lines += [
                    f"  # step {i}: BASE MOVE to x={bx:.4f} m, y={by:.4f} m, "
                    f"theta={bth:.4f} rad (world)",
                    "  #   The arm program cannot drive the MiR: run the base there (a MiR",
                    "  #   mission, or by hand) before the arm continues.",
                ]
            base_prev = (bx, by, bth)
            scale = FIRST_MOVE_SCALE if i == first else 1.0
            a, v = scale * step.acceleration, scale * step.speed
            r = effective_blend_m(program.steps, i)
            blend = f", r={_f(r)}" if r > 0.0 else ""
            note = " (first move: slow)" if i == first else ""
            lines.append(f"  # step {i}: move{label} {step.motion}{note}")
            if step.motion == "joint":
                q = ", ".join(f"{v_:.8f}" for v_ in step.q_rad)
                lines.append(f"  movej([{q}], a={_f(a)}, v={_f(v)}{blend})")
            else:
                px, py, pz = step.tcp_pose.position_arm_m
                wx, wy, wz = _rotvec(step.tcp_pose.quat_arm_xyzw)
                pose = ", ".join(_f(c) for c in (px, py, pz, wx, wy, wz))
                lines.append(f"  movel(p[{pose}], a={_f(a)}, v={_f(v)}{blend})")
        elif isinstance(step, GripperStep):
            closed = step.action == "close"
            lines.append(f"  # step {i}: gripper {step.action}{label}")
            custom = g.close_script if closed else g.open_script
            if custom:
                lines.append(f"  {custom}")
            else:
                value = g.close_value if closed else not g.close_value
                lines.append(f"  set_tool_digital_out({g.tool_output}, {_bool(value)})")
            lines.append(f"  sleep({_f(g.settle_s)})")
            mass = payload + (program.part_mass_kg if closed else 0.0)
            lines.append(f"  set_payload({_f(mass)})")
        elif isinstance(step, WaitStep):
            lines += [f"  # step {i}: wait{label}", f"  sleep({_f(step.seconds)})"]
        elif isinstance(step, SetOutputStep):
            fn = "set_tool_digital_out" if step.target == "tool" else "set_standard_digital_out"
            lines += [
                f"  # step {i}: set {step.target} output{label}",
                f"  {fn}({step.index}, {_bool(step.value)})",
            ]
    lines.append("end")
    if load == "polyscope":
        lines.append(f"{name}()")
    return "\n".join(lines) + "\n"


def export_program_urscript(program: Program, target: Path, *, load: str = "polyscope") -> Path:
    """Write ``program`` as URScript to ``target`` (the caller checked it may be written)."""
    from teachapp.recording.export import write_text

    return write_text(Path(target), urscript_of_program(program, load=load))
