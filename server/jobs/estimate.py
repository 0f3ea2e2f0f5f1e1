"""The offline pipeline (smoother, repair, refinement) over a stored recording, as a job whose
progress is stored on its Estimate row."""

from __future__ import annotations

import logging
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from datetime import UTC, datetime

import numpy as np
from sqlalchemy import delete, select

from estimator.pipeline import estimate_recording
from estimator.solver import EstimateOptions
from server.live.calibrated import load_inputs
from server.states import EstimateKind, EstimateState
from server.storage import models
from server.storage.db import Database
from server.storage.frames import PoseRow, insert_poses, load_recording

log = logging.getLogger("maghand.jobs")


class Cancelled(Exception):
    """The server is shutting down: the estimate goes back to the queue."""


def run_estimate(db: Database, estimate_id: str, cancelled: threading.Event | None = None) -> None:
    """Estimate the recording with the estimate's calibration and model; store its poses.
    When `cancelled` is set (shutdown) it stops at the next progress report and stays queued,
    so the next start runs it again."""
    with db.session() as s:
        est = s.get(models.Estimate, estimate_id)
        if est is None:
            return
        rec_row = s.get(models.Recording, est.recording_id)
        assert rec_row is not None
        est.state, est.progress = EstimateState.RUNNING, 0.0
        rec = load_recording(s, rec_row)
        inputs = load_inputs(s, est.profile_id, est.iron_id, est.fit_id)
        model = est.model
    n = rec.n_frames
    done = [0]
    last = [time.monotonic()]

    def progress(frames: int) -> None:
        if cancelled is not None and cancelled.is_set():
            raise Cancelled
        done[0] += frames
        if time.monotonic() - last[0] > 0.5:
            last[0] = time.monotonic()
            with db.session() as s2:
                row = s2.get(models.Estimate, estimate_id)
                if row is not None:
                    row.progress = min(0.99, done[0] / max(n, 1))

    try:
        if n == 0:
            raise ValueError("the recording holds no frames")
        rig = inputs.rig
        sensors = [s for s in rig.sensor_ids if s in rec.sensor_ids]
        result = estimate_recording(rig.with_sensors(sensors), rec,
                                    EstimateOptions(model=model),  # type: ignore[arg-type]
                                    iron=inputs.iron, fit=inputs.fit, progress=progress)
    except Cancelled:
        with db.session() as s:
            row = s.get(models.Estimate, estimate_id)
            if row is not None:
                row.state, row.progress = EstimateState.QUEUED, 0.0
        return
    except Exception as exc:
        log.exception("estimate %s failed", estimate_id)
        with db.session() as s:
            row = s.get(models.Estimate, estimate_id)
            if row is not None:
                row.state, row.message = EstimateState.FAILED, str(exc)
                row.finished_at = datetime.now(UTC)
        return
    poses = result.poses()
    sd = result.sd_deg
    rows = [PoseRow(i, float(result.t[i]), int(result.status[i]),
                    float(result.residual_ut[i]), poses.angles[i],
                    None if sd is None else sd[i]) for i in range(n)]
    with db.session() as s:
        s.execute(delete(models.Pose).where(models.Pose.estimate_id == estimate_id))
        for start in range(0, n, 2000):
            insert_poses(s, estimate_id, rows[start:start + 2000])
        row = s.get(models.Estimate, estimate_id)
        assert row is not None
        row.fingers = list(result.fingers)
        row.state, row.progress = EstimateState.DONE, 1.0
        row.message = "; ".join(m for m in (result.message, result.refined, result.rigs_note)
                                if m)
        row.finished_at = datetime.now(UTC)
        estimated = float(np.mean(result.status != 2)) if n else 0.0
        row.message += f"; {100 * estimated:.0f} % of frames estimated"


class Jobs:
    """One worker: estimates are CPU-bound, and the live sessions need the other core."""

    def __init__(self, db: Database) -> None:
        self.db = db
        self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="estimate")
        self.cancelled = threading.Event()

    def submit(self, estimate_id: str) -> Future[None]:
        return self.pool.submit(run_estimate, self.db, estimate_id, self.cancelled)

    def queue_final(self, recording_id: str) -> str | None:
        """The offline estimate of a stopped session, with the session's own calibration and
        its live estimate's model; its id (None for a calibration take)."""
        with self.db.session() as s:
            rec = s.get(models.Recording, recording_id)
            if rec is None or rec.kind != "session":
                return None
            live = s.scalars(select(models.Estimate).where(
                models.Estimate.recording_id == recording_id,
                models.Estimate.kind == EstimateKind.LIVE)).first()
            est = models.Estimate(recording_id=recording_id, kind=EstimateKind.FINAL,
                                  state=EstimateState.QUEUED,
                                  model=live.model if live else "cylinder",
                                  profile_id=rec.profile_id, iron_id=rec.iron_id,
                                  fit_id=rec.fit_id, fingers=live.fingers if live else [])
            s.add(est)
            s.flush()
            estimate_id = est.id
        self.submit(estimate_id)
        return estimate_id

    def resume(self) -> None:
        """Estimates a previous run left queued or running start again."""
        with self.db.session() as s:
            ids = s.scalars(select(models.Estimate.id).where(
                models.Estimate.kind != EstimateKind.LIVE,
                models.Estimate.state.in_((EstimateState.QUEUED, EstimateState.RUNNING)))).all()
        for estimate_id in ids:
            self.submit(estimate_id)

    def shutdown(self) -> None:
        """A running estimate stops at its next progress report (within a block of frames)."""
        self.cancelled.set()
        self.pool.shutdown(wait=True, cancel_futures=True)
