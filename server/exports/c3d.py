"""C3D export: the estimated joint centres and fingertips as 3D point markers (mm), on the
session's timeline, with each frame's status, residual and angle uncertainties as analog
channels and the session's marks as events.

Points `<FINGER>_MCP`, `_PIP`, `_DIP`, `_TIP` per estimated finger (e.g. `INDEX_MCP`,
`INDEX_TIP`), positions in the hand frame H (docs/conventions.md), frame rate 1 / median frame
interval. One frame per row of the timeline (server.timeline): the frames missing in a gap are
in the file, so it lasts as long as the session. The positions are computed from the angles,
not measured, so a valid point carries residual 0; a point without a pose (a gap's frame, a
failed frame, a finger not estimated) has residual −1 (C3D's mark for invalid); its
position means nothing.

Analog channels, one sample per frame (ANALOG:RATE = the point rate): `STATUS` (the code of
server.timeline.ROW_STATUSES: 0 converged, 1 bounded, 2 failed, 3 misfit, 4 disturbed, 5 lost,
6 skipped), `RESIDUAL_UT` (µT) and `<FINGER>_<JOINT>_SD` (degrees, each angle's standard
uncertainty); −1 where there is no value. Marks are events (EVENT group, context `General`,
times in seconds from the first frame).
"""

from __future__ import annotations

import io

import c3d
import numpy as np

from estimator.io.poses import pose_columns
from server.exports.model import (
    FloatArray,
    SessionData,
    frame_interval,
    joint_positions_mm,
    pose_angles,
)
from server.timeline import ROW_STATUSES

POINTS = ("MCP", "PIP", "DIP", "TIP")
NONE = -1.0  # an analog channel's "no value"


def point_labels(fingers: list[str]) -> list[str]:
    return [f"{f.upper()}_{p}" for f in fingers for p in POINTS]


def analog_labels(fingers: list[str]) -> list[str]:
    return ["STATUS", "RESIDUAL_UT", *(f"{c.upper()}_SD" for c in pose_columns(fingers))]


def _analog(data: SessionData) -> FloatArray:
    """(S, channels) values of the analog channels, NONE where there is none."""
    line = data.timeline
    code = np.array([ROW_STATUSES.index(s) for s in line.row_status], dtype=float)
    residual = line.spread(data.residual_ut)
    sd = line.spread(data.angle_sd).reshape(line.n_slots, -1)
    values = np.hstack([code[:, None], residual[:, None], sd])
    return np.where(np.isfinite(values), values, NONE)


def _strings(group: c3d.c3d.GroupEditable, name: str, desc: str, values: list[str]) -> None:
    width = max([1, *map(len, values)])
    group.add_str(name, desc, "".join(v.ljust(width) for v in values), width, len(values))


def _events(writer: c3d.Writer, data: SessionData) -> None:
    """The marks as C3D events: EVENT:USED, LABELS, CONTEXTS, DESCRIPTIONS, TIMES (2 × n:
    minutes 0, seconds from the first frame)."""
    marks = list(data.marks)
    group = writer.add_group(3, "EVENT", "Events")
    group.add("USED", "Number of events", 2, "<H", len(marks))
    if not marks:
        return
    t0 = float(data.timeline.times[0])
    times = np.array([[0.0, m.t - t0] for m in marks], dtype="<f4")  # C order = C3D's (2, n)
    group.add("TIMES", "Event times (minutes, seconds)", 4, "<f", times.tobytes(), 2, len(marks))
    _strings(group, "LABELS", "Event labels", [m.label for m in marks])
    _strings(group, "CONTEXTS", "Event contexts", ["General"] * len(marks))
    _strings(group, "DESCRIPTIONS", "Event descriptions", ["MagHand mark"] * len(marks))


def to_c3d(data: SessionData) -> bytes:
    """The C3D file's bytes (float point data, units mm); needs at least two frames."""
    rate = 1.0 / frame_interval(data)
    line = data.timeline
    angles = line.spread(pose_angles(data))
    n, k = angles.shape[:2]
    positions = joint_positions_mm(data.rig, data.fingers, angles).reshape(n, 4 * k, 3)
    valid = np.repeat(~np.any(np.isnan(angles), axis=2), 4, axis=1)  # (S, 4K)
    points = np.zeros((n, 4 * k, 5), dtype=np.float32)  # x, y, z, residual, camera mask
    points[..., :3] = np.where(valid[..., None], positions, 0.0)
    points[..., 3] = np.where(valid, 0.0, -1.0)
    points[..., 4] = np.where(valid, 0.0, -1.0)
    analog = _analog(data).astype(np.float32)
    channels = analog_labels(data.fingers)
    writer = c3d.Writer(point_rate=rate, analog_rate=rate, point_scale=-1.0, point_units="mm  ")
    writer.set_point_labels(point_labels(data.fingers))
    writer.set_analog_labels(channels)
    writer.set_analog_scales([1.0] * len(channels))
    writer.set_analog_offsets([0] * len(channels))
    _strings(writer.analog_group, "UNITS", "Analog units", ["", "uT"] + ["deg"] * (4 * k))
    frames = np.empty((n, 2), dtype=object)  # (points, analog) pairs; numpy must not broadcast
    for i in range(n):
        frames[i, 0], frames[i, 1] = points[i], analog[i][:, None]
    writer.add_frames(frames)
    _events(writer, data)
    out = io.BytesIO()
    writer.write(out)
    return out.getvalue()
