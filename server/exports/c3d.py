"""C3D export: the estimated joint centres and fingertips as 3D point markers (mm).

Points `<FINGER>_MCP`, `_PIP`, `_DIP`, `_TIP` per estimated finger (e.g. `INDEX_MCP`,
`INDEX_TIP`), positions in the hand frame H (docs/conventions.md), frame rate 1 / median frame
interval. The positions are computed from the angles, not measured, so a valid point carries
residual 0; a finger not estimated in a frame has residual −1 (C3D's mark for invalid); the
position of an invalid point means nothing (the c3d writer leaves the last one written).
"""

from __future__ import annotations

import io
import warnings

import c3d
import numpy as np

from server.exports.model import SessionData, frame_interval, joint_positions_mm, pose_angles

POINTS = ("MCP", "PIP", "DIP", "TIP")


def point_labels(fingers: list[str]) -> list[str]:
    return [f"{f.upper()}_{p}" for f in fingers for p in POINTS]


def to_c3d(data: SessionData) -> bytes:
    """The C3D file's bytes (float point data, units mm); needs at least two frames."""
    rate = 1.0 / frame_interval(data)
    angles = pose_angles(data)
    n, k = angles.shape[:2]
    positions = joint_positions_mm(data.rig, data.fingers, angles).reshape(n, 4 * k, 3)
    valid = np.repeat(~np.any(np.isnan(angles), axis=2), 4, axis=1)  # (F, 4K)
    points = np.zeros((n, 4 * k, 5), dtype=np.float32)  # x, y, z, residual, camera mask
    points[..., :3] = np.where(valid[..., None], positions, 0.0)
    points[..., 3] = np.where(valid, 0.0, -1.0)
    points[..., 4] = np.where(valid, 0.0, -1.0)
    writer = c3d.Writer(point_rate=rate, point_scale=-1.0, point_units="mm  ")
    writer.set_point_labels(point_labels(data.fingers))
    no_analog = np.zeros((0, 0), dtype=np.float32)
    writer.add_frames([(points[i], no_analog) for i in range(n)])
    out = io.BytesIO()
    with warnings.catch_warnings():  # the package warns that a file without analog data has none
        warnings.filterwarnings("ignore", message="No analog data found", category=UserWarning)
        writer.write(out)
    return out.getvalue()
