"""CSV and JSON exports of a session's poses, optionally with the raw readings.

The CSV is the pose file of docs/formats.md (written by the estimator's own table writer), with the
recording's columns appended when asked for; the JSON form is documented in docs/exports.md.
"""

from __future__ import annotations

import io
import math
from typing import Any

import numpy as np

from estimator.errors import InputError
from estimator.io.csvtable import write_rows
from estimator.io.poses import JOINTS, pose_columns
from estimator.io.recording import QUATERNION, sensor_columns
from server.exports.model import SIGN_CONVENTION, SOURCE, FloatArray, SessionData, pose_angles

JSON_FORMAT = "maghand-session"
JSON_VERSION = 1
#: Decimals per kind of column: those of write_poses and write_recording.
POSE_DIGITS = 4
RAW_DIGITS = 5
QUATERNION_DIGITS = 7


def _table(data: SessionData, raw: bool) -> tuple[list[str], FloatArray, list[int]]:
    """Header, values (F, columns; NaN = empty) and decimals of the export table."""
    angles = pose_angles(data)
    n = data.n_frames
    header = ["t", *pose_columns(data.fingers)]
    columns = [data.poses.t[:, None], angles.reshape(n, -1)]
    digits = [POSE_DIGITS] * len(header)
    if raw:
        rec = data.raw
        if rec is None:
            raise InputError(SOURCE, "field 'raw': this session has no raw readings to export")
        header += sensor_columns(rec.sensor_ids)
        columns.append(rec.raw.reshape(n, -1))
        digits += [RAW_DIGITS] * (3 * len(rec.sensor_ids))
        if rec.quaternions is not None:
            header += list(QUATERNION)
            columns.append(rec.quaternions)
            digits += [QUATERNION_DIGITS] * 4
    values = np.hstack(columns) if n else np.empty((0, len(header)))
    return header, values, digits


def to_csv(data: SessionData, raw: bool = False) -> str:
    """The pose file of docs/formats.md (`t,index_mcp,...`, empty cells for frames not estimated);
    raw=True appends the raw reading columns `<id>_x,<id>_y,<id>_z` (µT) and qw..qz if present."""
    header, values, digits = _table(data, raw)
    out = io.StringIO()
    write_rows(out, header, values, digits)
    return out.getvalue()


def _cell(value: float, digits: int) -> float | None:
    return None if math.isnan(value) else round(value, digits)


def to_json(data: SessionData, raw: bool = False) -> dict[str, Any]:
    """The session as a JSON-ready dict: metadata, then frames as arrays in `columns` order
    (null = not estimated / no reading), one status and residual per frame (docs/exports.md)."""
    header, values, digits = _table(data, raw)
    units = {"t": "s", "angles": "deg", "residual": "uT"}
    if raw:
        units["raw"] = "uT"
    return {
        "format": JSON_FORMAT,
        "version": JSON_VERSION,
        "session": {
            "id": data.session_id,
            "started_at": data.started_at.isoformat().replace("+00:00", "Z"),
            "hand": data.hand,
            "calibration": data.calibration,
        },
        "patient": {"id": data.patient_id},
        "poses": data.which,
        "units": units,
        "sign_convention": SIGN_CONVENTION,
        "angles": {"mcp": "theta_MCP", "pip": "theta_PIP", "dip": "theta_DIP", "abd": "phi_MCP"},
        "joints": list(JOINTS),
        "fingers": data.fingers,
        "rig": data.rig.to_dict(),
        "columns": header,
        "frames": [[_cell(float(v), d) for v, d in zip(row, digits, strict=True)] for row in values],
        "status": list(data.status),
        "residual_uT": [_cell(float(r), 4) for r in data.residual_ut],
    }
