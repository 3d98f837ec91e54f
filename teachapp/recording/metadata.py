"""The metadata records of a recording: their names and the ones a recording starts with.

``teachapp.session`` (format version, app, task, note, start time, rate, URDF source, clock),
``teachapp.robot`` (arm model, DH parameters, mount, full description), ``teachapp.params``
(the controller parameters as JSON), ``teachapp.user`` (the caller's key → value strings) and
``teachapp.summary`` (written at a clean close by the recorder, and by recover). The keys are
listed in ``docs/recording-format.md``.
"""

from __future__ import annotations

import datetime as _dt
import json
import time

from pydantic import BaseModel

from teachapp import __version__
from teachapp.kinematics.mobile_manipulator import RobotDescription

FORMAT_VERSION = "3"
"""``format_version`` of the ``teachapp.session`` record. 3: a waypoint carries an action
(gripper, wait, output) and ``/teach/state`` the gripper state; 2: a withdrawn waypoint's index is a
field (``/teach/waypoint_removals``); 1: only the text of the ``waypoint_removed`` event."""
META_SESSION = "teachapp.session"
META_ROBOT = "teachapp.robot"
META_PARAMS = "teachapp.params"
META_USER = "teachapp.user"
META_SUMMARY = "teachapp.summary"
USER_PART_MASS = "part_mass_kg"
"""``teachapp.user`` key: the part mass declared for the demonstration [kg], a decimal number
(written by ``teachapp simulate pick-place`` and by the page; a program made from the recording
takes it as its ``part_mass_kg``)."""


def part_mass_metadata(mass_kg: float) -> dict[str, str]:
    """The ``teachapp.user`` entry of a declared part mass [kg]; none for 0 (no part declared)."""
    mass = float(mass_kg)
    return {USER_PART_MASS: repr(mass)} if mass > 0.0 else {}


def _params_json(params: BaseModel | None) -> str:
    if params is None:
        return "{}"
    try:
        return params.model_dump_json()
    except Exception as exc:
        return json.dumps({"unserialisable": repr(exc)})


def session_metadata(
    *,
    description: RobotDescription,
    params: BaseModel | None,
    task: str,
    note: str,
    rate_hz: float | None,
    urdf_source: str,
) -> dict[str, dict[str, str]]:
    """The MCAP metadata records a recording starts with (name → key → value)."""
    now = _dt.datetime.now(_dt.UTC)
    arm = description.arm
    return {
        META_SESSION: {
            "format_version": FORMAT_VERSION,
            "app": "teachapp",
            "app_version": __version__,
            "task": task,
            "note": note,
            "start_time_utc": now.isoformat(timespec="milliseconds"),
            "start_time_unix_ns": str(time.time_ns()),
            "rate_hz": "" if rate_hz is None else repr(float(rate_hz)),
            "urdf_source": urdf_source,
            "clock": "control clock [ns] (simulated time for the simulator)",
        },
        META_ROBOT: {
            "model": arm.name,
            "joint_names": json.dumps(list(arm.joint_names)),
            "dh_d_m": json.dumps(list(arm.d_m)),
            "dh_a_m": json.dumps(list(arm.a_m)),
            "dh_alpha_rad": json.dumps(list(arm.alpha_rad)),
            "mount": description.mount.model_dump_json(),
            "description": description.model_dump_json(),
        },
        META_PARAMS: {
            "type": ""
            if params is None
            else f"{type(params).__module__}.{type(params).__qualname__}",
            "params": _params_json(params),
        },
    }
