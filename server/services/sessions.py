"""Live sessions as the API shows them, their re-estimates, marks and share links."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from server.audit import audit
from server.errors import Conflict, Invalid, NotFound
from server.live.manager import Manager
from server.schemas import EstimateCreate, EstimateRead, SessionRead
from server.schemas.marks import MarkBrief, MarkRead, ShareListed
from server.security import new_share_token, token_digest
from server.services.access import changeable_recording, visible_patient
from server.services.recordings import check_calibration
from server.states import EstimateKind, EstimateState
from server.storage import models
from server.storage.db import Database


def _estimates(db: Any, rec: models.Recording) -> list[models.Estimate]:
    return list(db.scalars(select(models.Estimate).where(
        models.Estimate.recording_id == rec.id).order_by(models.Estimate.created_at)))


def estimates_of(db: Session, rec: models.Recording) -> list[EstimateRead]:
    """The recording's estimates, oldest first."""
    return [EstimateRead.model_validate(e) for e in _estimates(db, rec)]


def estimate_of(db: Session, rec: models.Recording, estimate_id: str) -> EstimateRead:
    est = db.get(models.Estimate, estimate_id)
    if est is None or est.recording_id != rec.id:
        raise NotFound(f"no estimate '{estimate_id}' of this session")
    return EstimateRead.model_validate(est)


def session_read(db: Any, rec: models.Recording, running: Any = None) -> SessionRead:
    """The session with its estimates; the running recording's counters while it runs."""
    estimates = _estimates(db, rec)
    final = [e for e in estimates
             if e.kind != EstimateKind.LIVE and e.state == EstimateState.DONE]
    live = [e for e in estimates if e.kind == EstimateKind.LIVE]
    live_poses = running.poses_done if running is not None else (
        db.scalar(select(func.count()).select_from(models.Pose)
                  .where(models.Pose.estimate_id == live[0].id)) if live else 0)
    return SessionRead(
        id=rec.id, patient_id=rec.patient_id, device_id=rec.device_id, kind=rec.kind,
        state=running.state if running is not None else rec.state,
        started_at=rec.started_at, stopped_at=rec.stopped_at,
        frame_count=running.received if running is not None else rec.frame_count,
        live_poses=int(live_poses),
        live_skipped=running.live_skipped if running is not None else rec.live_skipped,
        device_gaps=running.device_gaps if running is not None else rec.device_gaps,
        sensor_ids=list(rec.sensor_ids),
        calibration={"profile_id": rec.profile_id, "iron_id": rec.iron_id, "fit_id": rec.fit_id},
        estimates=[EstimateRead.model_validate(e) for e in estimates],
        poses="final" if final else ("live" if live_poses else "none"), message=rec.message,
        notes=rec.notes or "",
        marks=[MarkBrief(t=m.t, label=m.label) for m in db.scalars(
            select(models.Mark).where(models.Mark.recording_id == rec.id)
            .order_by(models.Mark.t, models.Mark.created_at))])


def read_session(db: Database, manager: Manager, rec_id: str) -> SessionRead:
    """session_read in a transaction of its own (after a start or a stop)."""
    with db.session() as s:
        rec = s.get(models.Recording, rec_id)
        assert rec is not None
        return session_read(s, rec, manager.running.get(rec_id))


def list_sessions(db: Session, manager: Manager, user: models.User,
                  patient_id: str) -> list[SessionRead]:
    patient = visible_patient(db, user, patient_id)
    recs = db.scalars(select(models.Recording).where(
        models.Recording.patient_id == patient.id, models.Recording.kind == "session")
        .order_by(models.Recording.started_at))
    audit(db, user.username, "read", f"patient:{patient.id}", "sessions")
    return [session_read(db, r, manager.running.get(r.id)) for r in recs]


def set_notes(db: Session, manager: Manager, user: models.User, session_id: str,
              notes: str) -> SessionRead:
    """The session's notes replaced (running or stopped; viewers may not)."""
    rec = changeable_recording(db, user, session_id)
    rec.notes = notes
    audit(db, user.username, "notes", f"session:{rec.id}", f"{len(notes)} characters")
    db.flush()
    return session_read(db, rec, manager.running.get(rec.id))


def reestimate(db: Session, manager: Manager, user: models.User, session_id: str,
               body: EstimateCreate) -> models.Estimate:
    """A queued offline estimate of a stopped session, committed and handed to the jobs: with
    the session's own calibration (profile, iron, fit) and model unless the body names others
    (an iron_id / fit_id given as null: without)."""
    rec = changeable_recording(db, user, session_id)
    if rec.id in manager.running:
        raise Conflict("stop the session first")
    given = body.model_fields_set
    iron_id = body.iron_id if "iron_id" in given else rec.iron_id
    fit_id = body.fit_id if "fit_id" in given else rec.fit_id
    for key, kind, chosen in (("iron_id", "iron", iron_id), ("fit_id", "fit", fit_id)):
        if chosen and key in given:
            check_calibration(db, rec.patient_id, key, kind, chosen)
    live = next((e for e in _estimates(db, rec) if e.kind == EstimateKind.LIVE), None)
    model = body.model or (live.model if live is not None else "cylinder")
    profile_id = body.profile_id or rec.profile_id
    profile = db.get(models.HandProfile, profile_id) if profile_id else None
    if profile is None or profile.patient_id != rec.patient_id:
        raise Invalid(f"profile_id: no hand profile '{profile_id}' of this patient")
    est = models.Estimate(recording_id=rec.id, kind=EstimateKind.REESTIMATE,
                          state=EstimateState.QUEUED, model=model, profile_id=profile.id,
                          iron_id=iron_id, fit_id=fit_id, fingers=[])
    db.add(est)
    db.flush()
    audit(db, user.username, "reestimate", f"session:{rec.id}", f"estimate {est.id}")
    db.commit()
    manager.jobs.submit(est.id)
    return est


def create_share(db: Session, user: models.User, session_id: str,
                 minutes: float) -> tuple[models.Share, str]:
    """A share link of the session valid for `minutes`; the share and its token."""
    rec = changeable_recording(db, user, session_id)
    token = new_share_token()
    share = models.Share(recording_id=rec.id, token_hash=token_digest(token), created_by=user.id,
                         expires_at=datetime.now(UTC) + timedelta(minutes=minutes))
    db.add(share)
    db.flush()
    audit(db, user.username, "share", f"session:{rec.id}", f"share {share.id}, {minutes} min")
    return share, token


def revoke_share(db: Database, user: models.User, share_id: str) -> None:
    """Revoked in the database (the caller then closes its open viewers)."""
    with db.session() as s:
        share = s.get(models.Share, share_id)
        if share is None:
            raise NotFound(f"no share '{share_id}'")
        changeable_recording(s, user, share.recording_id)  # as for the session
        if share.revoked_at is None:
            share.revoked_at = datetime.now(UTC)
            audit(s, user.username, "revoke", f"share:{share.id}")


def list_shares(db: Session, user: models.User, session_id: str) -> list[ShareListed]:
    """The session's share links, newest first (for revoking; tokens are not stored)."""
    rec = changeable_recording(db, user, session_id)
    shares = db.scalars(select(models.Share).where(models.Share.recording_id == rec.id)
                        .order_by(models.Share.created_at.desc()))
    now = datetime.now(UTC)
    return [ShareListed(id=s.id, created_at=s.created_at, expires_at=s.expires_at,
                        revoked_at=s.revoked_at,
                        active=s.revoked_at is None and s.expires_at > now) for s in shares]


def _mark_read(mark: models.Mark, username: str) -> MarkRead:
    return MarkRead(id=mark.id, t=mark.t, label=mark.label, created_at=mark.created_at,
                    created_by=username)


def add_mark(db: Database, manager: Manager, user: models.User, session_id: str,
             t: float | None, label: str) -> MarkRead:
    """A mark at `t`, or at the running session's latest frame (Conflict when not running)."""
    with db.session() as s:
        rec = changeable_recording(s, user, session_id)
        if t is None:
            live = manager.running.get(rec.id)
            if live is None:
                raise Conflict(f"session '{rec.id}' is not running: give the mark's time 't' "
                               "in seconds")
            t = live.last_t
        mark = models.Mark(recording_id=rec.id, t=round(float(t), 3), label=label,
                           created_by=user.id)
        s.add(mark)
        s.flush()
        audit(s, user.username, "mark", f"session:{rec.id}", f"{mark.t} s: {mark.label}")
        return _mark_read(mark, user.username)


def marks_of(db: Session, recording_id: str) -> list[MarkRead]:
    """A recording's marks in time order (the report lists them too)."""
    rows = db.execute(select(models.Mark, models.User.username)
                      .join(models.User, models.User.id == models.Mark.created_by)
                      .where(models.Mark.recording_id == recording_id)
                      .order_by(models.Mark.t, models.Mark.created_at)).all()
    return [_mark_read(mark, name) for mark, name in rows]
