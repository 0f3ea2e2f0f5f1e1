"""Dependencies as Annotated aliases: the database session, the caller, the app's parts, and
the access rules of docs/api.md (404 for what the caller may not see, 403 for what it may not change)."""

from __future__ import annotations

from collections.abc import Iterator
from datetime import UTC, datetime
from typing import Annotated

from fastapi import Depends, HTTPException, Request, status
from fastapi.security import OAuth2PasswordBearer
from sqlalchemy import exists, select
from sqlalchemy.orm import Session

from server.live.manager import Manager
from server.security import SHARE_PREFIX, token_digest, user_of_token
from server.settings import Settings
from server.storage import models
from server.storage.db import Database

bearer = OAuth2PasswordBearer(tokenUrl="/api/auth/token", auto_error=False)


def get_settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


def get_manager(request: Request) -> Manager:
    manager: Manager = request.app.state.manager
    return manager


def get_db(request: Request) -> Iterator[Session]:
    database: Database = request.app.state.db
    with database.session() as s:
        yield s


SettingsDep = Annotated[Settings, Depends(get_settings)]
ManagerDep = Annotated[Manager, Depends(get_manager)]
#: scope="function": the session commits when the route returns, before the response is sent
DbDep = Annotated[Session, Depends(get_db, scope="function")]
TokenDep = Annotated[str | None, Depends(bearer)]


def unauthorized(detail: str = "not authenticated") -> HTTPException:
    return HTTPException(status.HTTP_401_UNAUTHORIZED, detail,
                         headers={"WWW-Authenticate": "Bearer"})


def user_from_token(db: Session, settings: Settings, token: str | None) -> models.User:
    if not token:
        raise unauthorized()
    user_id = user_of_token(token, settings.signing_key)
    user = db.get(models.User, user_id) if user_id else None
    if user is None:
        raise unauthorized("invalid or expired token")
    return user


def get_user(db: DbDep, settings: SettingsDep, token: TokenDep) -> models.User:
    return user_from_token(db, settings, token)


UserDep = Annotated[models.User, Depends(get_user)]


def require_admin(user: UserDep) -> models.User:
    if user.role != "admin":
        raise HTTPException(status.HTTP_403_FORBIDDEN, "only an admin may do this")
    return user


AdminDep = Annotated[models.User, Depends(require_admin)]


def may_see(db: Session, user: models.User, patient: models.Patient) -> bool:
    if user.role == "admin" or patient.created_by == user.id:
        return True
    return bool(db.scalar(select(exists().where(models.PatientAccess.patient_id == patient.id,
                                                models.PatientAccess.user_id == user.id))))


def visible_patient(db: Session, user: models.User, patient_id: str) -> models.Patient:
    patient = db.get(models.Patient, patient_id)
    if patient is None or not may_see(db, user, patient):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no patient '{patient_id}'")
    return patient


def changeable_patient(db: Session, user: models.User, patient_id: str) -> models.Patient:
    patient = visible_patient(db, user, patient_id)
    if user.role == "viewer":
        raise HTTPException(status.HTTP_403_FORBIDDEN, "a viewer may not change patient data")
    return patient


def visible_recording(db: Session, user: models.User, recording_id: str,
                      kind: str | None = "session") -> models.Recording:
    rec = db.get(models.Recording, recording_id)
    what = "session" if kind == "session" else "recording"
    if rec is None or (kind is not None and rec.kind != kind):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no {what} '{recording_id}'")
    patient = db.get(models.Patient, rec.patient_id)
    if patient is None or not may_see(db, user, patient):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no {what} '{recording_id}'")
    return rec


def changeable_recording(db: Session, user: models.User, recording_id: str,
                         kind: str | None = "session") -> models.Recording:
    rec = visible_recording(db, user, recording_id, kind)
    if user.role == "viewer":
        raise HTTPException(status.HTTP_403_FORBIDDEN, "a viewer may not change sessions")
    return rec


def active_share(db: Session, token: str) -> models.Share | None:
    """The share a share token stands for, while it is neither expired nor revoked."""
    if not token.startswith(SHARE_PREFIX):
        return None
    share = db.scalars(select(models.Share).where(
        models.Share.token_hash == token_digest(token))).first()
    if share is None or share.revoked_at is not None:
        return None
    return share if share.expires_at > datetime.now(UTC) else None
