"""Exports (CSV, JSON, BVH, C3D, FHIR) and range-of-motion reports of stored sessions. Both use
the final (offline) poses once they exist, else the live ones, and say which."""

from __future__ import annotations

import json
from typing import Any, Literal

from fastapi import APIRouter, HTTPException, Response, status
from sqlalchemy import select
from sqlalchemy.orm import Session

from server.api.deps import DbDep, UserDep, visible_patient, visible_recording
from server.api.marks import marks_of
from server.audit import audit
from server.exports.bvh import to_bvh
from server.exports.c3d import to_c3d
from server.exports.fhir import to_fhir
from server.exports.model import SessionData
from server.exports.tabular import to_csv, to_json
from server.live.calibrated import load_inputs
from server.reports import progress_report, session_report
from server.storage import models
from server.storage.frames import load_poses, load_recording

router = APIRouter(tags=["exports"])
Format = Literal["csv", "json", "bvh", "c3d", "fhir"]
MEDIA = {"csv": "text/csv", "json": "application/json", "bvh": "text/plain",
         "c3d": "application/octet-stream", "fhir": "application/fhir+json"}


def chosen_estimate(db: Session, rec: models.Recording, estimate_id: str | None) -> models.Estimate:
    estimates = list(db.scalars(select(models.Estimate).where(
        models.Estimate.recording_id == rec.id).order_by(models.Estimate.created_at.desc())))
    if estimate_id is not None:
        for e in estimates:
            if e.id == estimate_id:
                if e.state != "done" and e.kind != "live":
                    raise HTTPException(status.HTTP_409_CONFLICT,
                                        f"estimate '{estimate_id}' is {e.state}")
                return e
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no estimate '{estimate_id}' of this session")
    for kind in ("final", "live"):
        for e in estimates:
            if e.kind == kind and (e.state == "done" or kind == "live"):
                return e
    raise HTTPException(status.HTTP_409_CONFLICT, "the session has no poses yet")


def session_data(db: Session, rec: models.Recording, estimate: models.Estimate,
                 raw: bool) -> SessionData:
    stored = load_poses(db, estimate)
    if stored.poses.t.size == 0:
        raise HTTPException(status.HTTP_409_CONFLICT, "the session has no poses yet")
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
    which: Literal["final", "live"] = "live" if estimate.kind == "live" else "final"
    return SessionData(
        session_id=rec.id, patient_id=patient.id, patient_name=patient.name,
        hand=patient.hand, started_at=rec.started_at, rig=inputs.rig,  # type: ignore[arg-type]
        poses=stored.poses, status=stored.status, residual_ut=stored.residual_ut, which=which,
        raw=recording, calibration={"estimate_id": estimate.id, "estimate": estimate.kind,
                                    "model": estimate.model, "profile_id": estimate.profile_id,
                                    "iron_id": estimate.iron_id, "fit_id": estimate.fit_id})


@router.get("/api/sessions/{session_id}/export")
def export(session_id: str, user: UserDep, db: DbDep, format: Format = "csv",
           raw: bool = False, estimate: str | None = None) -> Response:
    rec = visible_recording(db, user, session_id)
    est = chosen_estimate(db, rec, estimate)
    data = session_data(db, rec, est, raw and format in ("csv", "json"))
    body: str | bytes
    if format == "csv":
        body = to_csv(data, raw=raw)
    elif format == "json":
        body = json.dumps(to_json(data, raw=raw))
    elif format == "bvh":
        body = to_bvh(data)
    elif format == "c3d":
        body = to_c3d(data)
    else:
        body = json.dumps(to_fhir(data, session_report(data)))
    audit(db, user.username, "export", f"session:{rec.id}", f"{format}, {data.which} poses")
    suffix = "fhir.json" if format == "fhir" else format
    return Response(body, media_type=MEDIA[format], headers={
        "X-MagHand-Poses": data.which, "X-MagHand-Estimate": est.id,
        "Content-Disposition": f'attachment; filename="session-{rec.id}.{suffix}"'})


@router.get("/api/sessions/{session_id}/report")
def report(session_id: str, user: UserDep, db: DbDep,
           estimate: str | None = None) -> dict[str, Any]:
    rec = visible_recording(db, user, session_id)
    est = chosen_estimate(db, rec, estimate)
    audit(db, user.username, "report", f"session:{rec.id}")
    out = session_report(session_data(db, rec, est, False))
    out["estimate_id"] = est.id
    out["marks"] = [m.model_dump(mode="json") for m in marks_of(db, rec.id)]
    return out


@router.get("/api/patients/{patient_id}/progress")
def progress(patient_id: str, user: UserDep, db: DbDep) -> dict[str, Any]:
    """The same report across the patient's sessions, in date order."""
    patient = visible_patient(db, user, patient_id)
    reports = []
    for rec in db.scalars(select(models.Recording).where(
            models.Recording.patient_id == patient.id, models.Recording.kind == "session")):
        try:
            est = chosen_estimate(db, rec, None)
            reports.append(session_report(session_data(db, rec, est, False)))
        except HTTPException:
            continue  # a session without poses has no report
    if not reports:
        raise HTTPException(status.HTTP_409_CONFLICT, "the patient has no session with poses yet")
    audit(db, user.username, "report", f"patient:{patient.id}", "progress")
    return progress_report(reports)
