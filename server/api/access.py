"""Who is calling for a recording: a user (by access token) or a share (by share token)."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime

from fastapi import HTTPException, WebSocket, status
from fastapi.responses import JSONResponse
from sqlalchemy.orm import Session

from server.api.deps import active_share, unauthorized, user_from_token, visible_recording
from server.audit import audit
from server.security import SHARE_PREFIX
from server.settings import Settings
from server.storage import models
from server.storage.db import Database


@dataclass(frozen=True)
class Caller:
    user: models.User | None
    share: models.Share | None

    @property
    def name(self) -> str:
        if self.user is not None:
            return self.user.username
        assert self.share is not None
        return f"share:{self.share.id}"

    @property
    def share_id(self) -> str | None:
        return None if self.share is None else self.share.id

    @property
    def expires_at(self) -> datetime | None:
        """When a share caller's link stops working (None for a user)."""
        return None if self.share is None else self.share.expires_at


def websocket_token(websocket: WebSocket, token: str | None) -> str | None:
    """`?token=` (browsers cannot set headers on a WebSocket), else a Bearer header."""
    header = websocket.headers.get("authorization", "")
    return token or (header[7:] if header.lower().startswith("bearer ") else None)


async def refuse(websocket: WebSocket, exc: HTTPException) -> None:
    """Refuse a WebSocket handshake with the HTTP status and a JSON detail."""
    denial = JSONResponse({"detail": exc.detail}, status_code=exc.status_code)
    try:
        await websocket.send_denial_response(denial)
    except RuntimeError:  # a server without the denial extension: a close code instead
        await websocket.close(code=4000 + exc.status_code, reason=str(exc.detail)[:120])


def still_shared(db: Database, token: str) -> bool:
    """The share token is still valid (checked again after subscribing: a revocation in
    between would otherwise be missed)."""
    with db.session() as s:
        return active_share(s, token) is not None


def recording_caller(db: Session, settings: Settings, token: str | None,
                     recording_id: str) -> tuple[Caller, models.Recording]:
    """A share token opens only its own session; anything else needs a user who may see it."""
    if token and token.startswith(SHARE_PREFIX):
        share = active_share(db, token)
        if share is None:
            raise unauthorized("the share link has expired or was revoked")
        if share.recording_id != recording_id:
            raise HTTPException(status.HTTP_404_NOT_FOUND, f"no session '{recording_id}'")
        rec = db.get(models.Recording, recording_id)
        assert rec is not None
        return Caller(None, share), rec
    user = user_from_token(db, settings, token)
    return Caller(user, None), visible_recording(db, user, recording_id)


def watching(db: Session, settings: Settings, token: str | None,
             recording_id: str) -> tuple[Caller, models.Recording]:
    """recording_caller for a viewer (the live stream, the 3D view), audited as a watch."""
    caller, rec = recording_caller(db, settings, token, recording_id)
    audit(db, caller.name, "watch", f"session:{rec.id}")
    return caller, rec
