"""CSV and JSON exports of a session's poses on its timeline, optionally with the raw readings.

One row per frame of the session's timeline (server.timeline): every pose, and an empty row
for every frame missing in a gap (status `lost` or `skipped`), so the rows keep the session's
time and are the BVH and C3D exports' frames, one for one. The CSV's numeric columns are the
pose file of docs/formats.md (readable with the estimator's readers, which skip the text
columns `utc` and `status`), with each angle's uncertainty and the recording's columns
appended; the JSON form is documented in docs/exports.md.
"""

from __future__ import annotations

import io
import math
from datetime import datetime, timedelta
from typing import Any

import numpy as np

from estimator.errors import InputError
from estimator.io.csvtable import format_cell
from estimator.io.poses import JOINTS, pose_columns
from estimator.io.recording import QUATERNION, sensor_columns
from server.exports.model import SIGN_CONVENTION, SOURCE, FloatArray, SessionData, pose_angles

JSON_FORMAT = "maghand-session"
JSON_VERSION = 2
#: Decimals per kind of column: those of write_poses and write_recording.
POSE_DIGITS = 4
RAW_DIGITS = 5
QUATERNION_DIGITS = 7
RESIDUAL_DIGITS = 4


def sd_columns(fingers: list[str]) -> list[str]:
    """`index_mcp_sd`, …: each angle's standard uncertainty (degrees)."""
    return [f"{c}_sd" for c in pose_columns(fingers)]


def utc_text(when: datetime) -> str:
    """ISO 8601 in UTC with milliseconds and a Z."""
    return when.isoformat(timespec="milliseconds").replace("+00:00", "Z")


def _table(data: SessionData, raw: bool) -> tuple[list[str], FloatArray, list[int]]:
    """Numeric header, values (rows of the timeline, columns; NaN = empty) and decimals:
    t, the angles, their sd, then the raw readings if asked for."""
    line = data.timeline
    n = line.n_slots
    k = len(data.fingers)
    header = ["t", *pose_columns(data.fingers), *sd_columns(data.fingers)]
    columns = [line.times[:, None], line.spread(pose_angles(data)).reshape(n, 4 * k),
               line.spread(data.angle_sd).reshape(n, 4 * k)]
    digits = [POSE_DIGITS] * len(header)
    if raw:
        rec = data.raw
        if rec is None:
            raise InputError(SOURCE, "field 'raw': this session has no raw readings to export")
        header += sensor_columns(rec.sensor_ids)
        columns.append(line.spread(rec.raw).reshape(n, -1))
        digits += [RAW_DIGITS] * (3 * len(rec.sensor_ids))
        if rec.quaternions is not None:
            header += list(QUATERNION)
            columns.append(line.spread(rec.quaternions))
            digits += [QUATERNION_DIGITS] * 4
    values = np.hstack(columns) if n else np.empty((0, len(header)))
    return header, values, digits


def to_csv(data: SessionData, raw: bool = False) -> str:
    """`t,utc,status,residual_uT,index_mcp,…,index_mcp_sd,…` (docs/exports.md): one row per
    frame of the timeline, empty cells where there is no value; raw=True appends the raw
    reading columns `<id>_x,<id>_y,<id>_z` (µT) and qw..qz if present."""
    header, values, digits = _table(data, raw)
    line = data.timeline
    residual = line.spread(data.residual_ut)
    out = io.StringIO()
    out.write(",".join([header[0], "utc", "status", "residual_uT", *header[1:]]) + "\n")
    for i, row in enumerate(values):
        when = utc_text(data.started_at + timedelta(seconds=float(row[0])))
        cells = [format_cell(float(v), d) for v, d in zip(row, digits, strict=True)]
        out.write(",".join([cells[0], when, line.row_status[i],
                            format_cell(float(residual[i]), RESIDUAL_DIGITS), *cells[1:]])
                  + "\n")
    return out.getvalue()


def _cell(value: float, digits: int) -> float | None:
    return None if math.isnan(value) else round(value, digits)


def gap_list(data: SessionData) -> list[dict[str, Any]]:
    """The timeline's gaps as JSON-ready dicts: t_start, t_end (s), kind, frames, and the
    first and last row (frame index of the CSV, JSON, BVH and C3D timeline) they cover."""
    line = data.timeline
    out = []
    for gap in data.timeline.gaps:
        first = int(np.searchsorted(line.times, gap.t_start - 1e-9))
        out.append({"t_start": round(gap.t_start, 4), "t_end": round(gap.t_end, 4),
                    "kind": gap.kind, "frames": gap.frames, "first_row": first,
                    "last_row": first + gap.frames - 1})
    return out


def gaps_csv(data: SessionData) -> str:
    """The gap list beside a BVH or C3D export: `t_start,t_end,kind,frames,first_row,last_row`
    (s, s, server.timeline.GAP_KINDS, frames missing, the rows (frames) of the timeline)."""
    keys = ["t_start", "t_end", "kind", "frames", "first_row", "last_row"]
    lines = [",".join(keys)]
    for gap in gap_list(data):
        lines.append(",".join(f"{gap[k]:.4f}" if k.startswith("t_") else str(gap[k])
                              for k in keys))
    return "\n".join(lines) + "\n"


def to_json(data: SessionData, raw: bool = False) -> dict[str, Any]:
    """The session as a JSON-ready dict: metadata, the gaps and marks, then the timeline's
    rows as arrays in `columns` order (null = no value), one status, residual and UTC time
    per row (docs/exports.md)."""
    header, values, digits = _table(data, raw)
    line = data.timeline
    units = {"t": "s", "angles": "deg", "sd": "deg", "residual": "uT"}
    if raw:
        units["raw"] = "uT"
    return {
        "format": JSON_FORMAT,
        "version": JSON_VERSION,
        "session": {
            "id": data.session_id,
            "started_at": utc_text(data.started_at),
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
        "frame_interval_s": round(line.dt, 6),
        "gaps": gap_list(data),
        "marks": [{"t": m.t, "label": m.label} for m in data.marks],
        "columns": header,
        "frames": [[_cell(float(v), d) for v, d in zip(row, digits, strict=True)] for row in values],
        "status": list(line.row_status),
        "residual_uT": [_cell(float(r), RESIDUAL_DIGITS) for r in line.spread(data.residual_ut)],
    }
