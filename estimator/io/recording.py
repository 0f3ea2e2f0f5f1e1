"""Recording files: raw magnetometer readings per frame, optional IMU quaternion."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from estimator.errors import InputError
from estimator.io.csvtable import TEXT_COLUMNS, check_time, read_table, write_table
from estimator.rig import Rig

FloatArray = NDArray[np.float64]
AXES = ("x", "y", "z")
#: µT: no magnetometer reads 0.1 T (the strongest on the market end at ±50 mT); a larger value
#: is a unit mistake or a corrupt file, and readers reject it rather than let it poison a fit
MAX_READING_UT = 100_000.0
LIMIT_WHY = " (readings in µT: no magnetometer reads beyond 100 mT)"
QUATERNION = ("qw", "qx", "qy", "qz")


@dataclass
class Recording:
    """t (F,) s; raw (F, N, 3) µT in each sensor's axes, NaN = no reading;
    quaternions (F, 4) (qw, qx, qy, qz) or None."""

    t: FloatArray
    raw: FloatArray
    sensor_ids: list[str]
    quaternions: FloatArray | None = None
    source: str = "recording"

    @property
    def n_frames(self) -> int:
        return int(self.t.shape[0])


def sensor_columns(sensor_ids: list[str]) -> list[str]:
    return [f"{sid}_{axis}" for sid in sensor_ids for axis in AXES]


def sensors_in_header(source: str, header: list[str]) -> list[str]:
    """Sensor ids with all three columns <id>_x, <id>_y, <id>_z, in the order of the file."""
    ids = [name[:-2] for name in header if name.endswith("_x")]
    ids = [sid for sid in ids if f"{sid}_y" in header and f"{sid}_z" in header]
    if not ids:
        raise InputError(source, "line 1: no sensor columns (<id>_x,<id>_y,<id>_z)")
    return ids


def check_field_ut(value: FloatArray, key: str, source: str) -> None:
    """A field (µT) in a calibration file within what a magnetometer reads, else InputError
    naming the key: beyond it the file is corrupt or not one of ours."""
    if np.any(np.abs(value) > MAX_READING_UT):
        raise InputError(source, f"key '{key}' must be within ±{MAX_READING_UT:g} µT (no "
                         "magnetometer reads beyond 100 mT)")


def _limit(column: str) -> float:
    """The largest magnitude a column can hold: readings MAX_READING_UT, quaternion
    components a little over 1, anything else unbounded."""
    if column.endswith(("_x", "_y", "_z")):
        return MAX_READING_UT
    return 1.5 if column in QUATERNION else math.inf


def read_recording(path: str | Path, rig: Rig | None = None,
                   progress: Callable[[int], None] | None = None) -> Recording:
    """Read a recording for the rig's sensors (columns matched by name); without a rig, for
    every sensor whose three columns are in the header. `progress`: see read_table."""
    source = str(path)
    if rig is not None:
        ids = rig.sensor_ids
        header, values = read_table(path, ["t", *sensor_columns(ids)], _limit, LIMIT_WHY,
                                    progress, TEXT_COLUMNS)
    else:
        header, values = read_table(path, ["t"], _limit, LIMIT_WHY, progress, TEXT_COLUMNS)
        ids = sensors_in_header(source, header)
    col = {name: i for i, name in enumerate(header)}
    t = values[:, col["t"]]
    check_time(source, t)
    raw = values[:, [col[c] for c in sensor_columns(ids)]].reshape(len(t), len(ids), 3)
    quats = None
    present = [q for q in QUATERNION if q in col]
    if present:
        if len(present) != 4:
            missing = next(q for q in QUATERNION if q not in col)
            raise InputError(source, f"line 1: quaternion column '{missing}' is missing "
                             f"(give all of qw,qx,qy,qz or none)")
        quats = values[:, [col[q] for q in QUATERNION]]
        norms = np.linalg.norm(quats, axis=1)
        bad = np.flatnonzero(np.isfinite(norms) & (np.abs(norms - 1.0) > 0.01))
        if bad.size:
            raise InputError(source, f"data row {bad[0] + 1}: quaternion norm "
                             f"{norms[bad[0]]:.4f} is not 1")
        quats = quats / np.where(np.isfinite(norms), norms, 1.0)[:, None]
    return Recording(t, raw, list(ids), quats, source)


def write_recording(path: str | Path, rec: Recording) -> None:
    header = ["t", *sensor_columns(rec.sensor_ids)]
    columns = [rec.t[:, None], rec.raw.reshape(rec.n_frames, -1)]
    digits = [5] + [5] * (3 * len(rec.sensor_ids))
    if rec.quaternions is not None:
        header += list(QUATERNION)
        columns.append(rec.quaternions)
        digits += [7] * 4
    write_table(path, header, np.hstack(columns), digits)
