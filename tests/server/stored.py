"""Sessions with known poses written straight into a server's database (a stopped session, its
final estimate and its poses with their sd), for report tests whose truth is the data itself."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime, timedelta

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from estimator.solver.result import STATUS_NAMES
from server.live.calibrated import latest_profile
from server.states import EstimateKind, EstimateState, RecordingState
from server.storage import models
from server.storage.frames import PoseRow, insert_poses
from tests.server.flow import database
from tests.server.live_server import ADMIN

FINGERS = ["index", "middle", "ring", "pinky"]


def sweep(t: np.ndarray, low: float, high: float, period: float = 4.0) -> np.ndarray:
    """low → high → low every `period` s, each extreme held an eighth of it (raised cosine)."""
    phase = np.mod(t, period) / period
    up = np.clip(phase / 0.375, 0.0, 1.0)
    down = np.clip((phase - 0.5) / 0.375, 0.0, 1.0)
    u = np.where(phase < 0.5, up, 1.0 - down)
    return np.asarray(low + (high - low) * 0.5 * (1.0 - np.cos(np.pi * u)), dtype=float)


def hand_angles(t: np.ndarray, mcp: tuple[float, float], pip: tuple[float, float],
                abd: tuple[float, float] = (-6.0, 6.0)) -> np.ndarray:
    """(F, 4, 4) degrees: every finger's MCP, PIP, DIP (2/3 PIP) and ab/adduction sweeping."""
    angles = np.zeros((t.size, 4, 4))
    angles[:, :, 0] = sweep(t, *mcp)[:, None]
    angles[:, :, 1] = sweep(t, *pip)[:, None]
    angles[:, :, 2] = 2.0 / 3.0 * angles[:, :, 1]
    angles[:, :, 3] = sweep(t, *abd)[:, None]
    return angles


def store_session(server: object, patient_id: str, started_at: datetime, t: np.ndarray,
                  angles: np.ndarray, sd: np.ndarray | None = None,
                  status: Sequence[str] | None = None, seq: np.ndarray | None = None) -> str:
    """A stopped session of the patient (on its newest hand profile) with a done final estimate
    of these poses: t (F,) s, angles and sd (F, 4, 4) degrees (sd None: no sd stored), status
    (F,) STATUS_NAMES (default converged), seq (F,) (default 0…F−1). Returns its id."""
    n = t.size
    status = list(status) if status is not None else ["converged"] * n
    seq = np.arange(n) if seq is None else seq
    engine = database(server)
    try:
        with Session(engine) as db:
            admin = db.scalars(select(models.User).where(models.User.username == ADMIN[0])).one()
            profile = latest_profile(db, patient_id)
            assert profile is not None, "the patient needs a hand profile"
            rec = models.Recording(
                kind="session", patient_id=patient_id, device_id="sim",
                state=RecordingState.STOPPED, sensor_ids=["s0"], profile_id=profile.id,
                started_at=started_at, stopped_at=started_at + timedelta(seconds=float(t[-1])),
                frame_count=int(seq[-1]) + 1, created_by=admin.id)
            db.add(rec)
            db.flush()
            est = models.Estimate(recording_id=rec.id, kind=EstimateKind.FINAL,
                                  state=EstimateState.DONE, profile_id=profile.id,
                                  fingers=FINGERS, progress=1.0, finished_at=started_at)
            db.add(est)
            db.flush()
            insert_poses(db, est.id, [
                PoseRow(int(seq[i]), float(t[i]), STATUS_NAMES.index(status[i]), 0.5,
                        angles[i], None if sd is None else sd[i]) for i in range(n)])
            db.commit()
            return rec.id
    finally:
        engine.dispose()
