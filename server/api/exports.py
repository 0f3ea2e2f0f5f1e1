"""Exports (CSV, JSON, BVH, C3D, FHIR, and the gap list beside BVH and C3D) and range-of-motion
reports of stored sessions. Both use the newest finished offline estimate (final or
re-estimate) once one exists, else the live poses, and say which."""

from __future__ import annotations

import json
from typing import Any, Literal

from fastapi import APIRouter, Response

from server.api.deps import DbDep, UserDep
from server.audit import audit
from server.exports.bvh import to_bvh
from server.exports.c3d import to_c3d
from server.exports.fhir import to_fhir
from server.exports.tabular import gaps_csv, to_csv, to_json
from server.reports import session_report
from server.services import estimates
from server.services.access import visible_recording

router = APIRouter(tags=["exports"])
Format = Literal["csv", "json", "bvh", "c3d", "fhir", "gaps"]
MEDIA = {"csv": "text/csv", "json": "application/json", "bvh": "text/plain",
         "c3d": "application/octet-stream", "fhir": "application/fhir+json", "gaps": "text/csv"}
SUFFIX = {"fhir": "fhir.json", "gaps": "gaps.csv"}


@router.get("/api/sessions/{session_id}/export")
def export(session_id: str, user: UserDep, db: DbDep, format: Format = "csv",
           raw: bool = False, estimate: str | None = None) -> Response:
    rec = visible_recording(db, user, session_id)
    est = estimates.chosen_estimate(db, rec, estimate)
    data = estimates.session_data(db, rec, est, raw and format in ("csv", "json"))
    body: str | bytes
    if format == "csv":
        body = to_csv(data, raw=raw)
    elif format == "json":
        body = json.dumps(to_json(data, raw=raw))
    elif format == "bvh":
        body = to_bvh(data)
    elif format == "c3d":
        body = to_c3d(data)
    elif format == "gaps":
        body = gaps_csv(data)
    else:
        body = json.dumps(to_fhir(data, session_report(data)))
    audit(db, user.username, "export", f"session:{rec.id}", f"{format}, {data.which} poses")
    suffix = SUFFIX.get(format, format)
    return Response(body, media_type=MEDIA[format], headers={
        "X-MagHand-Poses": data.which, "X-MagHand-Estimate": est.id,
        "X-MagHand-Gaps": str(len(data.timeline.gaps)),
        "Content-Disposition": f'attachment; filename="session-{rec.id}.{suffix}"'})


@router.get("/api/sessions/{session_id}/report")
def report(session_id: str, user: UserDep, db: DbDep,
           estimate: str | None = None) -> dict[str, Any]:
    rec = visible_recording(db, user, session_id)
    audit(db, user.username, "report", f"session:{rec.id}")
    return estimates.report(db, rec, estimate)


@router.get("/api/patients/{patient_id}/progress")
def progress(patient_id: str, user: UserDep, db: DbDep) -> dict[str, Any]:
    """The same report across the patient's sessions, in date order."""
    return estimates.progress(db, user, patient_id)
