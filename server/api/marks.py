"""A session's event marks ("pain", "rest", "exercise 2") and the list of its share links."""

from __future__ import annotations

import asyncio
from datetime import UTC, datetime

from fastapi import APIRouter, HTTPException, Request, status
from sqlalchemy import select
from sqlalchemy.orm import Session

from server.api.deps import DbDep, ManagerDep, UserDep, changeable_recording, visible_recording
from server.audit import audit
from server.schemas.marks import MarkCreate, MarkRead, ShareListed
from server.storage import models
from server.storage.db import Database

router = APIRouter(prefix="/api/sessions", tags=["sessions"])


def _read(mark: models.Mark, username: str) -> MarkRead:
    return MarkRead(id=mark.id, t=mark.t, label=mark.label, created_at=mark.created_at,
                    created_by=username)


@router.post("/{session_id}/marks", response_model=MarkRead, status_code=status.HTTP_201_CREATED)
async def add_mark(session_id: str, body: MarkCreate, request: Request, user: UserDep,
                   manager: ManagerDep) -> MarkRead:
    """Marks an event at `t` (device clock, s); without `t` at the latest frame of the
    running session. Viewers of the live stream get it as `{"event": "mark", "t", "label"}`."""
    database: Database = request.app.state.db

    def store() -> MarkRead:
        with database.session() as db:
            rec = changeable_recording(db, user, session_id)
            t = body.t
            if t is None:
                live = manager.running.get(rec.id)
                if live is None:
                    raise HTTPException(status.HTTP_409_CONFLICT, f"session '{rec.id}' is not "
                                        "running: give the mark's time 't' in seconds")
                t = live.last_t
            mark = models.Mark(recording_id=rec.id, t=round(float(t), 3), label=body.label,
                               created_by=user.id)
            db.add(mark)
            db.flush()
            audit(db, user.username, "mark", f"session:{rec.id}", f"{mark.t} s: {mark.label}")
            return _read(mark, user.username)
    mark = await asyncio.to_thread(store)
    manager.hub.publish(session_id, {"event": "mark", "t": mark.t, "label": mark.label})
    return mark


@router.get("/{session_id}/marks", response_model=list[MarkRead])
def list_marks(session_id: str, user: UserDep, db: DbDep) -> list[MarkRead]:
    rec = visible_recording(db, user, session_id)
    return marks_of(db, rec.id)


def marks_of(db: Session, recording_id: str) -> list[MarkRead]:
    """A recording's marks in time order (the report lists them too)."""
    rows = db.execute(select(models.Mark, models.User.username)
                      .join(models.User, models.User.id == models.Mark.created_by)
                      .where(models.Mark.recording_id == recording_id)
                      .order_by(models.Mark.t, models.Mark.created_at)).all()
    return [_read(mark, name) for mark, name in rows]


@router.get("/{session_id}/shares", response_model=list[ShareListed])
def list_shares(session_id: str, user: UserDep, db: DbDep) -> list[ShareListed]:
    """The session's share links, newest first (for revoking; tokens are not stored)."""
    rec = changeable_recording(db, user, session_id)
    shares = db.scalars(select(models.Share).where(models.Share.recording_id == rec.id)
                        .order_by(models.Share.created_at.desc()))
    now = datetime.now(UTC)
    return [ShareListed(id=s.id, created_at=s.created_at, expires_at=s.expires_at,
                        revoked_at=s.revoked_at,
                        active=s.revoked_at is None and s.expires_at > now) for s in shares]
