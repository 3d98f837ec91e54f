"""The dense joint and base trajectory of a recording: CSV, or parquet by the file suffix.

For painting or gluing programs (a continuous path, not waypoints) and for analysis. One row
per sample, columns (:data:`COLUMNS`): ``time_s`` from the first tick, ``t_ns`` of the control
clock, the six joint positions ``actual_q_0`` … ``actual_q_5`` [rad] and velocities
``actual_qd_0`` … [rad/s] (UR's data-recorder names), the base pose in the world
(``base_x_m``, ``base_y_m``, ``base_theta_rad``, unwrapped) and the base's commanded velocity
(``base_v_m_s``, ``base_omega_rad_s``).

Without a rate every recorded tick is a row, as recorded (no interpolation). With
``rate_hz`` the rows are at ``t_0 + k / rate``, linearly interpolated between the ticks
around each time (:mod:`teachapp.datasets.resample`).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from teachapp.datasets.resample import frame_times_ns, sample, tick_arrays
from teachapp.errors import InvalidInputError, RecordingError
from teachapp.recording.export import output_path
from teachapp.recording.reader import load_recording

CSV_SUFFIX = ".trajectory.csv"
PARQUET_SUFFIX = ".parquet"
COLUMNS: tuple[str, ...] = (
    "time_s",
    "t_ns",
    *(f"actual_q_{k}" for k in range(6)),
    *(f"actual_qd_{k}" for k in range(6)),
    "base_x_m",
    "base_y_m",
    "base_theta_rad",
    "base_v_m_s",
    "base_omega_rad_s",
)


def trajectory_columns(recording: Path, rate_hz: float | None = None) -> dict[str, np.ndarray]:
    """The trajectory of ``recording`` as columns (module docstring)."""
    rec = load_recording(Path(recording))
    if not rec.ticks:
        raise InvalidInputError(f"{rec.path}: the recording has no ticks (no trajectory)")
    arrays = tick_arrays(rec.ticks)
    if rate_hz is None:
        t_ns = arrays.t_ns
        fields = arrays.fields
    else:
        t_ns = frame_times_ns(int(arrays.t_ns[0]), int(arrays.t_ns[-1]), rate_hz)
        fields = {name: sample(arrays, name, t_ns) for name in arrays.fields}
    q, qd = fields["q_rad"], fields["qd_rad_s"]
    pose, twist = fields["base_pose_world"], fields["base_twist_base"]
    cols: dict[str, np.ndarray] = {
        "time_s": (t_ns - t_ns[0]) / 1e9,
        "t_ns": np.asarray(t_ns, dtype=np.int64),
    }
    for k in range(6):
        cols[f"actual_q_{k}"] = q[:, k]
    for k in range(6):
        cols[f"actual_qd_{k}"] = qd[:, k]
    for j, name in enumerate(("base_x_m", "base_y_m", "base_theta_rad")):
        cols[name] = pose[:, j]
    cols["base_v_m_s"], cols["base_omega_rad_s"] = twist[:, 0], twist[:, 1]
    return cols


def export_trajectory(
    recording: Path, out: Path | None = None, *, rate_hz: float | None = None, force: bool = False
) -> Path:
    """Write the trajectory of ``recording`` to ``out`` (default ``NAME.trajectory.csv``;
    parquet if ``out`` ends in ``.parquet``); never overwrites unless ``force``."""
    target = output_path(Path(recording), CSV_SUFFIX, out, force=force)
    cols = trajectory_columns(recording, rate_hz)
    try:
        if target.name.endswith(PARQUET_SUFFIX):
            import pyarrow as pa
            import pyarrow.parquet as pq

            pq.write_table(pa.table({k: cols[k] for k in COLUMNS}), target)
        else:
            buf = io.StringIO()
            writer = csv.writer(buf, lineterminator="\n")
            writer.writerow(COLUMNS)
            data = [cols[k] for k in COLUMNS]
            for i in range(len(cols["t_ns"])):
                writer.writerow(
                    [repr(float(c[i])) if c.dtype.kind == "f" else int(c[i]) for c in data]
                )
            target.write_text(buf.getvalue(), encoding="utf-8")
    except OSError as exc:
        raise RecordingError(f"cannot write {target}: {exc.strerror or exc}") from None
    return target
