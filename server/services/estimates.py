"""Which poses of a stored session an export or a report uses (the newest finished offline
estimate, final or re-estimate, once one exists, else the live one), the session's data for
the exporters, and the reports."""

from __future__ import annotations

from typing import Any, Literal

from sqlalchemy import select
from sqlalchemy.orm import Session

from server.audit import audit
from server.errors import Conflict, NotFound
from server.exports.model import Mark, SessionData
from server.live.calibrated import load_inputs
from server.reports import compare, progress_report, session_report
from server.services.access import visible_patient
from server.services.sessions import marks_of
from server.states import EstimateKind, EstimateState
from server.storage import models
from server.storage.frames import StoredPoses, load_poses, load_recording

NO_POSES = "the session has no poses yet"


def default_estimate(estimates: list[models.Estimate]) -> models.Estimate | None:
    """What a report or an export uses unless told: the offline estimate (final or
    re-estimate) that finished last, else the live one; None when there is neither."""
    done = [e for e in estimates if e.kind != EstimateKind.LIVE and e.state == EstimateState.DONE]
    if done:
        return max(done, key=lambda e: (e.finished_at or e.created_at, e.created_at))
    return next((e for e in estimates if e.kind == EstimateKind.LIVE), None)


def chosen_estimate(db: Session, rec: models.Recording, estimate_id: str | None) -> models.Estimate:
    """The estimate named (Conflict while an offline one is not done), else the default."""
    estimates = list(db.scalars(select(models.Estimate).where(
        models.Estimate.recording_id == rec.id).order_by(models.Estimate.created_at.desc())))
    if estimate_id is not None:
        for e in estimates:
            if e.id == estimate_id:
                if e.state != EstimateState.DONE and e.kind != EstimateKind.LIVE:
                    raise Conflict(f"estimate '{estimate_id}' is {e.state}")
                return e
        raise NotFound(f"no estimate '{estimate_id}' of this session")
    chosen = default_estimate(estimates)
    if chosen is None:
        raise Conflict(NO_POSES)
    return chosen


def session_data(db: Session, rec: models.Recording, estimate: models.Estimate,
                 raw: bool, stored: StoredPoses | None = None) -> SessionData:
    """The session's data for the exporters and the report (`stored`: its poses, when the
    caller has loaded them already)."""
    stored = stored if stored is not None else load_poses(db, estimate)
    if stored.poses.t.size == 0:
        raise Conflict(NO_POSES)
    patient = db.get(models.Patient, rec.patient_id)
    assert patient is not None
    inputs = load_inputs(db, estimate.profile_id or rec.profile_id, None, None)
    recording = None
    if raw:
        full = load_recording(db, rec)
        keep = stored.seq
        recording = type(full)(full.t[keep], full.raw[keep], full.sensor_ids,
                               None if full.quaternions is None else full.quaternions[keep],
                               full.source)
    which: Literal["final", "live"] = "live" if estimate.kind == EstimateKind.LIVE else "final"
    return SessionData(
        session_id=rec.id, patient_id=patient.id, patient_name=patient.name,
        hand=patient.hand, started_at=rec.started_at, rig=inputs.rig,  # type: ignore[arg-type]
        poses=stored.poses, status=stored.status, residual_ut=stored.residual_ut, which=which,
        raw=recording, calibration={"estimate_id": estimate.id, "estimate": estimate.kind,
                                    "model": estimate.model, "profile_id": estimate.profile_id,
                                    "iron_id": estimate.iron_id, "fit_id": estimate.fit_id},
        sd=stored.sd, seq=stored.seq, recorded=max(rec.frame_count, int(stored.seq[-1]) + 1),
        marks=[Mark(m.t, m.label) for m in marks_of(db, rec.id)])


def _session_report(db: Session, rec: models.Recording, est: models.Estimate,
                    marks: bool) -> dict[str, Any]:
    """session_report of a stored session with its poses' sd and frame numbers (and, when
    `marks`, its marks, per-phase ROM and notes)."""
    stored = load_poses(db, est)
    data = session_data(db, rec, est, False, stored)
    extra: dict[str, Any] = {}
    if marks:
        extra = {"marks": [m.model_dump(mode="json") for m in marks_of(db, rec.id)],
                 "notes": rec.notes}
    out = session_report(data, sd=stored.sd, seq=stored.seq, **extra)
    out["estimate_id"] = est.id
    return out


def _previous(db: Session, rec: models.Recording) -> dict[str, Any] | None:
    """The report of the patient's newest session before this one that has poses."""
    earlier = db.scalars(select(models.Recording).where(
        models.Recording.patient_id == rec.patient_id, models.Recording.kind == "session",
        models.Recording.started_at < rec.started_at, models.Recording.id != rec.id)
        .order_by(models.Recording.started_at.desc()))
    for other in earlier:
        try:
            return _session_report(db, other, chosen_estimate(db, other, None), False)
        except Conflict:
            continue  # a session without poses has no report
    return None


def report(db: Session, rec: models.Recording, estimate_id: str | None) -> dict[str, Any]:
    """The session's range-of-motion report with the estimate it used, its marks, per-phase
    ranges, notes, and the change since the patient's previous session."""
    est = chosen_estimate(db, rec, estimate_id)
    out = _session_report(db, rec, est, True)
    out["previous"] = compare(out, _previous(db, rec))
    return out


def progress(db: Session, user: models.User, patient_id: str) -> dict[str, Any]:
    """The session report across the patient's sessions with poses, in date order."""
    patient = visible_patient(db, user, patient_id)
    reports = []
    for rec in db.scalars(select(models.Recording).where(
            models.Recording.patient_id == patient.id, models.Recording.kind == "session")):
        try:
            reports.append(_session_report(db, rec, chosen_estimate(db, rec, None), False))
        except Conflict:
            continue  # a session without poses has no report
    if not reports:
        raise Conflict("the patient has no session with poses yet")
    audit(db, user.username, "report", f"patient:{patient.id}", "progress")
    return progress_report(reports)
