"""What every export and report needs of a session, as plain, validated data.

The exports know nothing about the database or HTTP: the server fills a `SessionData` and
passes it to `to_csv`, `to_json`, `to_bvh`, `to_c3d`, `to_fhir` or `session_report`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from functools import cached_property
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from estimator.errors import InputError
from estimator.io.poses import JOINTS, Poses
from estimator.io.recording import Recording
from estimator.kinematics import bone_direction
from estimator.rig import Rig
from estimator.solver.result import STATUS_NAMES
from server.timeline import Timeline, timeline

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
STATUSES = STATUS_NAMES
SOURCE = "session data"
#: The sign convention of every angle we export (docs/conventions.md), stated in files and reports.
SIGN_CONVENTION = ("flexion positive, extension (hyperextension) negative; ab/adduction "
                   "positive towards the hand frame's +y (radial side of a right hand)")


class Mark(NamedTuple):
    """An event mark: t s on the session's clock (as the poses), its label."""

    t: float
    label: str


@dataclass(frozen=True)
class SessionData:
    """One session's poses and readings.

    poses: t (F,) s, fingers (K,), angles (F, K, 4) degrees θ_MCP, θ_PIP, θ_DIP, φ_MCP, NaN
    where not estimated; status (F,) STATUS_NAMES ('converged', 'bounded', 'failed',
    'misfit', 'disturbed'); residual_ut (F,) µT;
    which: 'final' (an offline estimate) or 'live' (the poses shown during the session);
    raw: the recording the poses came from (same frames), or None; calibration: a free-form
    description of the calibration used;
    sd (F, K, 4) degrees, each angle's standard uncertainty, NaN where none (None: none at
    all; `angle_sd` is always the array);
    seq (F,) each pose's frame index in the recording (None: 0…F−1; `frame_seq` is always
    the array); recorded: the frames the recording holds (None: up to the last pose);
    marks: the session's event marks.
    Validated on construction (InputError naming the field). `timeline` lays the poses on the
    frame grid with the session's gaps (server.timeline).
    """

    session_id: str
    patient_id: str
    patient_name: str
    hand: Literal["right", "left"]
    started_at: datetime
    rig: Rig
    poses: Poses
    status: Sequence[str]
    residual_ut: FloatArray
    which: Literal["final", "live"]
    raw: Recording | None = None
    calibration: dict[str, Any] = field(default_factory=dict)
    sd: FloatArray | None = None
    seq: NDArray[np.int64] | None = None
    recorded: int | None = None
    marks: Sequence[Mark] = ()

    def __post_init__(self) -> None:
        for name in ("session_id", "patient_id"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise InputError(SOURCE, f"field '{name}' must be a non-empty string")
        if self.hand not in ("right", "left"):
            raise InputError(SOURCE, f"field 'hand' must be 'right' or 'left', not {self.hand!r}")
        if self.which not in ("final", "live"):
            raise InputError(SOURCE, f"field 'which' must be 'final' or 'live', not {self.which!r}")
        offset = self.started_at.utcoffset() if isinstance(self.started_at, datetime) else None
        if offset != timedelta(0):
            raise InputError(SOURCE, "field 'started_at' must be a datetime in UTC (tzinfo set)")
        t = np.asarray(self.poses.t, dtype=float)
        angles = np.asarray(self.poses.angles, dtype=float)
        n = t.shape[0] if t.ndim == 1 else -1
        if n < 0 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InputError(SOURCE, "field 'poses.t' must be a finite, increasing (F,) array")
        k = len(self.poses.fingers)
        if angles.shape != (n, k, 4):
            raise InputError(SOURCE, f"field 'poses.angles' has shape {angles.shape}, expected "
                             f"({n}, {k}, 4) for {n} frames and fingers {self.poses.fingers}")
        unknown = [f for f in self.poses.fingers if f not in self.rig.fingers]
        if unknown:
            raise InputError(SOURCE, f"field 'poses.fingers': '{unknown[0]}' is not in the rig")
        if len(set(self.poses.fingers)) != k:
            raise InputError(SOURCE, "field 'poses.fingers' names a finger twice")
        status = tuple(str(s) for s in self.status)
        if len(status) != n:
            raise InputError(SOURCE, f"field 'status' has {len(status)} entries, expected {n}")
        bad = [s for s in status if s not in STATUSES]
        if bad:
            raise InputError(SOURCE, f"field 'status': {bad[0]!r} is not one of {', '.join(STATUSES)}")
        residual = np.asarray(self.residual_ut, dtype=float)
        if residual.shape != (n,):
            raise InputError(SOURCE, f"field 'residual_ut' has shape {residual.shape}, expected ({n},)")
        if self.raw is not None and (self.raw.n_frames != n
                                     or not np.allclose(self.raw.t, t, rtol=0.0, atol=1e-6)):
            raise InputError(SOURCE, f"field 'raw': its {self.raw.n_frames} frames do not have "
                             f"the poses' {n} times")
        if not isinstance(self.calibration, dict):
            raise InputError(SOURCE, "field 'calibration' must be a dict")
        sd = np.full((n, k, 4), np.nan) if self.sd is None else np.asarray(self.sd, dtype=float)
        if sd.shape != (n, k, 4):
            raise InputError(SOURCE, f"field 'sd' has shape {sd.shape}, expected ({n}, {k}, 4)")
        seq = np.arange(n) if self.seq is None else np.asarray(self.seq)
        if seq.shape != (n,) or (n and (seq[0] < 0 or np.any(np.diff(seq) <= 0))):
            raise InputError(SOURCE, f"field 'seq' must be an increasing ({n},) array of frame "
                             "indices from 0")
        if self.recorded is not None and n and not int(seq[-1]) < self.recorded:
            raise InputError(SOURCE, f"field 'recorded': {self.recorded} frames, but a pose is "
                             f"of frame {int(seq[-1])}")
        marks = tuple(Mark(float(m[0]), str(m[1])) for m in self.marks)
        if not all(np.isfinite(m.t) for m in marks):
            raise InputError(SOURCE, "field 'marks': a mark's time must be finite")
        object.__setattr__(self, "status", status)
        object.__setattr__(self, "residual_ut", residual)
        object.__setattr__(self, "marks", marks)

    @property
    def n_frames(self) -> int:
        return int(self.poses.t.shape[0])

    @property
    def fingers(self) -> list[str]:
        return list(self.poses.fingers)

    @property
    def angle_sd(self) -> FloatArray:
        """(F, K, 4) degrees, NaN where there is none."""
        k = len(self.poses.fingers)
        return (np.full((self.n_frames, k, 4), np.nan) if self.sd is None
                else np.asarray(self.sd, dtype=float))

    @property
    def frame_seq(self) -> NDArray[np.int64]:
        """(F,) each pose's frame index in the recording."""
        return np.arange(self.n_frames) if self.seq is None else np.asarray(self.seq, np.int64)

    @cached_property
    def timeline(self) -> Timeline:
        """The poses on the frame grid, with the session's gaps (server.timeline)."""
        return timeline(self.poses.t, self.frame_seq, self.status, recorded=self.recorded)


def pose_angles(data: SessionData) -> FloatArray:
    """(F, K, 4) degrees with NaN for every value not estimated (NaN, or a 'failed' frame)."""
    angles = np.array(data.poses.angles, dtype=float)
    angles[np.asarray(data.status) == "failed"] = np.nan
    return angles


def held_angles(data: SessionData) -> tuple[FloatArray, BoolArray]:
    """(S, K, 4) degrees on the timeline's rows (S: poses and gaps' frames), where a value not
    estimated holds the last estimate (the first estimate before it; 0 if a column was never
    estimated), and the (S, K) mask of fingers estimated."""
    angles = data.timeline.spread(pose_angles(data))
    missing = np.isnan(angles)
    n = angles.shape[0]
    index = np.where(missing, 0, np.arange(n)[:, None, None])
    np.maximum.accumulate(index, axis=0, out=index)
    held = np.take_along_axis(angles, index, axis=0)
    first = np.argmax(~missing, axis=0)  # first estimated frame per column
    first_value = np.take_along_axis(angles, first[None], axis=0)[0]
    held = np.where(np.isnan(held), first_value, held)
    return np.nan_to_num(held, nan=0.0), ~np.any(missing, axis=2)


def frame_interval(data: SessionData) -> float:
    """The median frame interval (s), the timeline's; needs at least two frames."""
    if data.n_frames < 2:
        raise InputError(SOURCE, f"field 'poses.t': {data.n_frames} frame(s); at least 2 are "
                         "needed for a frame rate")
    return data.timeline.dt


def joint_positions_mm(rig: Rig, fingers: Sequence[str], angles: FloatArray) -> FloatArray:
    """MCP, PIP, DIP and fingertip positions (mm, hand frame H) per frame and finger.

    angles (F, K, 4) degrees in the pose columns' order; returns (F, K, 4, 3); the joints past
    the (fixed) MCP are NaN where an angle is NaN. Uses the DIP column as given (the estimator
    writes θ_DIP = 2/3 θ_PIP), with estimator.kinematics' bone directions
    d_i = R_z(φ) R_y(Θ_i) e_x (docs/conventions.md).
    """
    rad = np.radians(np.asarray(angles, dtype=float))
    mcp = np.array([rig.fingers[f].mcp for f in fingers]) * 1000.0  # (K, 3)
    bones = np.array([rig.fingers[f].bones for f in fingers]) * 1000.0  # (K, 3)
    cumulative = np.cumsum(rad[..., :3], axis=-1)  # Θ1, Θ2, Θ3: (F, K, 3)
    directions = bone_direction(cumulative, rad[..., 3:4])  # (F, K, 3 bones, 3 xyz)
    steps = np.cumsum(bones[None, :, :, None] * directions, axis=2)
    start = np.broadcast_to(mcp[None, :, None, :], (rad.shape[0], len(fingers), 1, 3))
    return np.concatenate([start, mcp[None, :, None, :] + steps], axis=2)


__all__ = ["JOINTS", "SIGN_CONVENTION", "Mark", "SessionData", "frame_interval", "held_angles",
           "joint_positions_mm", "pose_angles"]
