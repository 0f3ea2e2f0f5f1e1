"""A session's event marks ("pain", "rest", "exercise 2") and the list of its share links."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, status

from server.api.deps import DatabaseDep, DbDep, ManagerDep, UserDep
from server.schemas.marks import MarkCreate, MarkRead, ShareListed
from server.services import sessions
from server.services.access import visible_recording

router = APIRouter(prefix="/api/sessions", tags=["sessions"])


@router.post("/{session_id}/marks", response_model=MarkRead, status_code=status.HTTP_201_CREATED)
async def add_mark(session_id: str, body: MarkCreate, database: DatabaseDep, user: UserDep,
                   manager: ManagerDep) -> MarkRead:
    """Marks an event at `t` (device clock, s); without `t` at the latest frame of the
    running session. Viewers of the live stream get it as `{"event": "mark", "t", "label"}`."""
    mark = await asyncio.to_thread(sessions.add_mark, database, manager, user, session_id,
                                   body.t, body.label)
    manager.hub.publish(session_id, {"event": "mark", "t": mark.t, "label": mark.label})
    return mark


@router.get("/{session_id}/marks", response_model=list[MarkRead])
def list_marks(session_id: str, user: UserDep, db: DbDep) -> list[MarkRead]:
    rec = visible_recording(db, user, session_id)
    return sessions.marks_of(db, rec.id)


@router.get("/{session_id}/shares", response_model=list[ShareListed])
def list_shares(session_id: str, user: UserDep, db: DbDep) -> list[ShareListed]:
    """The session's share links, newest first (for revoking; tokens are not stored)."""
    return sessions.list_shares(db, user, session_id)
