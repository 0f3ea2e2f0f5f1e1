"""Raw frames and poses in and out of the database, packed as float arrays, in batches."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import insert, select
from sqlalchemy.orm import Session

from estimator.io.poses import Poses
from estimator.io.recording import Recording
from estimator.solver.result import STATUS_NAMES
from server.storage import models

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FrameRow:
    seq: int
    t: float
    device_seq: int
    raw: FloatArray  # (N, 3)
    quaternion: FloatArray | None


@dataclass(frozen=True)
class PoseRow:
    seq: int
    t: float
    status: int  # index into STATUS_NAMES
    residual_ut: float
    angles: FloatArray  # (K, 4) degrees
    sd: FloatArray | None = None  # (K, 4) degrees, each angle's standard uncertainty


def insert_frames(db: Session, recording_id: str, rows: Sequence[FrameRow]) -> None:
    if rows:
        db.execute(insert(models.RawFrame), [
            {"recording_id": recording_id, "seq": r.seq, "t": r.t, "device_seq": r.device_seq,
             "raw": np.asarray(r.raw, dtype="<f4").tobytes(),
             "quaternion": None if r.quaternion is None
             else np.asarray(r.quaternion, dtype="<f8").tobytes()} for r in rows])


def insert_poses(db: Session, estimate_id: str, rows: Sequence[PoseRow]) -> None:
    if rows:
        db.execute(insert(models.Pose), [
            {"estimate_id": estimate_id, "seq": r.seq, "t": r.t, "status": r.status,
             "residual_ut": None if not np.isfinite(r.residual_ut) else float(r.residual_ut),
             "angles": np.asarray(r.angles, dtype="<f4").tobytes(),
             "sd": None if r.sd is None else np.asarray(r.sd, dtype="<f4").tobytes()}
            for r in rows])


def load_recording(db: Session, recording: models.Recording) -> Recording:
    """Every stored frame of a recording, in order, as the estimator's Recording."""
    rows = db.execute(select(models.RawFrame.t, models.RawFrame.raw, models.RawFrame.quaternion)
                      .where(models.RawFrame.recording_id == recording.id)
                      .order_by(models.RawFrame.seq)).all()
    n = len(recording.sensor_ids)
    t = np.array([r[0] for r in rows], dtype=float)
    raw = (np.frombuffer(b"".join(r[1] for r in rows), dtype="<f4").astype(float)
           .reshape(len(rows), n, 3))
    quats = None
    packed = [r[2] for r in rows]
    if rows and all(q is not None for q in packed):
        quats = np.frombuffer(b"".join(q for q in packed if q is not None),
                              dtype="<f8").reshape(len(rows), 4)
    return Recording(t, raw, list(recording.sensor_ids), quats, f"recording {recording.id}")


@dataclass(frozen=True)
class StoredPoses:
    """poses (angles (F, K, 4) degrees); seq (F,); status (F,) STATUS_NAMES; residual_ut (F,)
    µT, NaN when none; sd (F, K, 4) degrees, NaN where the estimate judged none."""

    poses: Poses
    seq: NDArray[np.int64]
    status: list[str]
    residual_ut: FloatArray
    sd: FloatArray


def load_poses(db: Session, estimate: models.Estimate) -> StoredPoses:
    rows = db.execute(select(models.Pose.seq, models.Pose.t, models.Pose.status,
                             models.Pose.residual_ut, models.Pose.angles, models.Pose.sd)
                      .where(models.Pose.estimate_id == estimate.id)
                      .order_by(models.Pose.seq)).all()
    k = len(estimate.fingers)
    angles = (np.frombuffer(b"".join(r[4] for r in rows), dtype="<f4").astype(float)
              .reshape(len(rows), k, 4))
    sd = np.full((len(rows), k, 4), np.nan)
    for i, r in enumerate(rows):
        if r[5] is not None:
            sd[i] = np.frombuffer(r[5], dtype="<f4").reshape(k, 4)
    t = np.array([r[1] for r in rows], dtype=float)
    return StoredPoses(Poses(t, list(estimate.fingers), angles),
                       np.array([r[0] for r in rows], dtype=np.int64),
                       [STATUS_NAMES[r[2]] for r in rows],
                       np.array([np.nan if r[3] is None else r[3] for r in rows], dtype=float),
                       sd)
