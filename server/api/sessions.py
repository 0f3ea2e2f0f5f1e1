"""Live sessions: start, state, stop, re-estimate, share."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, Request, status

from server.api.deps import DatabaseDep, DbDep, ManagerDep, SettingsDep, TokenDep, UserDep
from server.audit import audit
from server.errors import Invalid
from server.schemas import (
    EstimateCreate,
    EstimateRead,
    SessionCreate,
    SessionRead,
    SessionUpdate,
    ShareCreate,
    ShareRead,
)
from server.services import sessions
from server.services.access import recording_caller
from server.services.recordings import begin_recording, stop_recording
from server.storage import models

router = APIRouter(prefix="/api/sessions", tags=["sessions"])


@router.post("", response_model=SessionRead, status_code=status.HTTP_201_CREATED)
async def start_session(body: SessionCreate, database: DatabaseDep, user: UserDep,
                        manager: ManagerDep) -> SessionRead:
    """Starts a live session on the device with the patient's newest hand profile and
    calibrations (or the ones named)."""
    rec_id = await begin_recording(database, manager, user, "session", body.patient_id,
                                   body.device_id, body.iron_id, body.fit_id, body.model)
    return await asyncio.to_thread(sessions.read_session, database, manager, rec_id)


@router.get("", response_model=list[SessionRead])
def list_sessions(user: UserDep, db: DbDep, manager: ManagerDep,
                  patient_id: str | None = None) -> list[SessionRead]:
    if patient_id is None:
        raise Invalid("query parameter patient_id is required")
    return sessions.list_sessions(db, manager, user, patient_id)


@router.get("/{session_id}", response_model=SessionRead)
def get_session(session_id: str, db: DbDep, settings: SettingsDep, manager: ManagerDep,
                token: TokenDep) -> SessionRead:
    caller, rec = recording_caller(db, settings, token, session_id)
    audit(db, caller.name, "read", f"session:{rec.id}")
    read = sessions.session_read(db, rec, manager.running.get(rec.id))
    # a share link shows the live session, not the clinician's notes on it
    return read if caller.share_id is None else read.model_copy(update={"notes": ""})


@router.patch("/{session_id}", response_model=SessionRead)
def update_session(session_id: str, body: SessionUpdate, user: UserDep, db: DbDep,
                   manager: ManagerDep) -> SessionRead:
    """Sets the session's notes (a clinician's free text, shown in the report)."""
    return sessions.set_notes(db, manager, user, session_id, body.notes)


@router.post("/{session_id}/stop", response_model=SessionRead)
async def stop_session(session_id: str, database: DatabaseDep, user: UserDep,
                       manager: ManagerDep) -> SessionRead:
    await stop_recording(database, manager, user, session_id, ("session",), "session")
    return await asyncio.to_thread(sessions.read_session, database, manager, session_id)


@router.post("/{session_id}/estimates", response_model=EstimateRead,
             status_code=status.HTTP_202_ACCEPTED)
def reestimate(session_id: str, body: EstimateCreate, user: UserDep, db: DbDep,
               manager: ManagerDep) -> models.Estimate:
    """Re-estimate a stored session (a background job): with its own calibration and model,
    or the ones named."""
    return sessions.reestimate(db, manager, user, session_id, body)


@router.get("/{session_id}/estimates", response_model=list[EstimateRead])
def list_estimates(session_id: str, db: DbDep, settings: SettingsDep,
                   token: TokenDep) -> list[EstimateRead]:
    """The session's estimates, oldest first, with each one's state and progress."""
    _, rec = recording_caller(db, settings, token, session_id)
    return sessions.estimates_of(db, rec)


@router.get("/{session_id}/estimates/{estimate_id}", response_model=EstimateRead)
def get_estimate(session_id: str, estimate_id: str, db: DbDep, settings: SettingsDep,
                 token: TokenDep) -> EstimateRead:
    """One estimate: its state, progress (0…1 while it runs) and message."""
    _, rec = recording_caller(db, settings, token, session_id)
    return sessions.estimate_of(db, rec, estimate_id)


@router.post("/{session_id}/share", response_model=ShareRead, status_code=status.HTTP_201_CREATED)
def share_session(session_id: str, user: UserDep, db: DbDep, settings: SettingsDep,
                  request: Request, body: ShareCreate | None = None) -> ShareRead:
    minutes = (body.expires_in_minutes if body and body.expires_in_minutes
               else settings.share_minutes_default)
    share, token = sessions.create_share(db, user, session_id, minutes)
    return ShareRead(id=share.id, url=str(request.base_url).rstrip("/") + f"/view/{token}",
                     token=token, expires_at=share.expires_at)
