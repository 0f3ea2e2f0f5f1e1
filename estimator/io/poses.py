"""Pose files: joint angles per frame in degrees, empty cells for frames not estimated."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from estimator.errors import InputError
from estimator.io.csvtable import TEXT_COLUMNS, check_time, read_table, write_table
from estimator.rig import FINGERS

FloatArray = NDArray[np.float64]
JOINTS = ("mcp", "pip", "dip", "abd")


@dataclass
class Poses:
    """t (F,) s and angles (F, K, 4) degrees: θ_MCP, θ_PIP, θ_DIP, φ_MCP; NaN = not estimated."""

    t: FloatArray
    fingers: list[str]
    angles: FloatArray

    def finger(self, name: str) -> FloatArray:
        angles: FloatArray = self.angles[:, self.fingers.index(name)]
        return angles


def pose_columns(fingers: list[str]) -> list[str]:
    return [f"{f}_{j}" for f in fingers for j in JOINTS]


def write_poses(path: str | Path, poses: Poses) -> None:
    header = ["t", *pose_columns(poses.fingers)]
    values = np.hstack([poses.t[:, None], poses.angles.reshape(len(poses.t), -1)])
    write_table(path, header, values, [4] + [4] * (values.shape[1] - 1))


def read_poses(path: str | Path) -> Poses:
    """Read a pose file; its fingers are those with all four columns present."""
    source = str(path)
    header, values = read_table(path, ["t"], text=TEXT_COLUMNS)
    col = {name: i for i, name in enumerate(header)}
    fingers = [f for f in FINGERS if any(c in col for c in pose_columns([f]))]
    for f in fingers:
        for c in pose_columns([f]):
            if c not in col:
                raise InputError(source, f"line 1: missing column '{c}'")
    if not fingers:
        raise InputError(source, "line 1: no pose columns (e.g. index_mcp)")
    t = values[:, col["t"]]
    check_time(source, t)
    angles = values[:, [col[c] for c in pose_columns(fingers)]].reshape(len(t), len(fingers), 4)
    return Poses(t, fingers, angles)
