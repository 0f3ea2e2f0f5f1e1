"""Who may see and change what (docs/api.md: an unseen patient or recording is "not found", a
visible one the caller may not change is "forbidden"), and who is calling for a recording:
a user (by access token) or a share (by share token)."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime

from sqlalchemy import exists, select
from sqlalchemy.orm import Session

from server.audit import audit
from server.errors import Forbidden, NotFound, Unauthorized
from server.security import SHARE_PREFIX, credential_stamp, token_digest, user_of_token
from server.settings import Settings
from server.states import Role
from server.storage import models
from server.storage.db import Database

SHARE_GONE = "the share link has expired or was revoked"


def user_from_token(db: Session, settings: Settings, token: str | None) -> models.User:
    if not token:
        raise Unauthorized("not authenticated")
    claims = user_of_token(token, settings.signing_key)
    user = db.get(models.User, claims[0]) if claims else None
    # a token made before the user's latest password change carries the old stamp: it ended
    if user is None or claims is None or claims[1] != credential_stamp(user.password_hash):
        raise Unauthorized("invalid or expired token")
    return user


def require_admin(user: models.User) -> models.User:
    if user.role != Role.ADMIN:
        raise Forbidden("only an admin may do this")
    return user


def may_control_devices(user: models.User) -> None:
    if user.role == Role.VIEWER:
        raise Forbidden("a viewer may not control devices")


def may_see(db: Session, user: models.User, patient: models.Patient) -> bool:
    if user.role == Role.ADMIN or patient.created_by == user.id:
        return True
    return bool(db.scalar(select(exists().where(models.PatientAccess.patient_id == patient.id,
                                                models.PatientAccess.user_id == user.id))))


def visible_patient(db: Session, user: models.User, patient_id: str) -> models.Patient:
    patient = db.get(models.Patient, patient_id)
    if patient is None or not may_see(db, user, patient):
        raise NotFound(f"no patient '{patient_id}'")
    return patient


def changeable_patient(db: Session, user: models.User, patient_id: str) -> models.Patient:
    patient = visible_patient(db, user, patient_id)
    if user.role == Role.VIEWER:
        raise Forbidden("a viewer may not change patient data")
    return patient


def visible_recording(db: Session, user: models.User, recording_id: str,
                      kind: str | None = "session") -> models.Recording:
    rec = db.get(models.Recording, recording_id)
    what = "session" if kind == "session" else "recording"
    if rec is None or (kind is not None and rec.kind != kind):
        raise NotFound(f"no {what} '{recording_id}'")
    patient = db.get(models.Patient, rec.patient_id)
    if patient is None or not may_see(db, user, patient):
        raise NotFound(f"no {what} '{recording_id}'")
    return rec


def changeable_recording(db: Session, user: models.User, recording_id: str,
                         kind: str | None = "session") -> models.Recording:
    rec = visible_recording(db, user, recording_id, kind)
    if user.role == Role.VIEWER:
        raise Forbidden("a viewer may not change sessions")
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
            raise Unauthorized(SHARE_GONE)
        if share.recording_id != recording_id:
            raise NotFound(f"no session '{recording_id}'")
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
