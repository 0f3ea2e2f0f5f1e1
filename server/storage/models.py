"""The stored data. Raw frames and poses are packed float arrays (one row per frame), so a
100 Hz session stays a few rows per second per table; everything else is plain columns."""

from __future__ import annotations

import uuid
from datetime import UTC, datetime
from typing import Any, ClassVar

from sqlalchemy import (
    JSON,
    BigInteger,
    DateTime,
    Float,
    ForeignKey,
    Integer,
    LargeBinary,
    SmallInteger,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column
from sqlalchemy.types import TypeDecorator

from server.states import EstimateState, RecordingState


def now() -> datetime:
    return datetime.now(UTC)


def new_id() -> str:
    return uuid.uuid4().hex


class UTCDateTime(TypeDecorator[datetime]):
    """Aware UTC datetimes on every backend (SQLite stores them without a zone)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        return None if value is None else value.astimezone(UTC)

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


class Base(DeclarativeBase):
    type_annotation_map: ClassVar[dict[Any, Any]] = {dict[str, Any]: JSON, datetime: UTCDateTime()}


class User(Base):
    __tablename__ = "users"
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    username: Mapped[str] = mapped_column(String(64), unique=True)
    password_hash: Mapped[str] = mapped_column(String(256))
    role: Mapped[str] = mapped_column(String(16))
    created_at: Mapped[datetime] = mapped_column(default=now)


class Patient(Base):
    __tablename__ = "patients"
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    name: Mapped[str] = mapped_column(String(200))
    hand: Mapped[str] = mapped_column(String(8), default="right")
    birth_date: Mapped[str | None] = mapped_column(String(10), nullable=True)
    notes: Mapped[str] = mapped_column(Text, default="")
    created_by: Mapped[str] = mapped_column(ForeignKey("users.id"))
    created_at: Mapped[datetime] = mapped_column(default=now)


class PatientAccess(Base):
    """A patient given to another user (clinician or viewer)."""

    __tablename__ = "patient_access"
    patient_id: Mapped[str] = mapped_column(ForeignKey("patients.id"), primary_key=True)
    user_id: Mapped[str] = mapped_column(ForeignKey("users.id"), primary_key=True)
    granted_by: Mapped[str] = mapped_column(ForeignKey("users.id"))
    granted_at: Mapped[datetime] = mapped_column(default=now)


class HandProfile(Base):
    """One caliper entry of a patient's rig; entries are versioned, never overwritten."""

    __tablename__ = "hand_profiles"
    __table_args__ = (UniqueConstraint("patient_id", "version"),)
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    patient_id: Mapped[str] = mapped_column(ForeignKey("patients.id"), index=True)
    version: Mapped[int] = mapped_column(Integer)
    rig: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_by: Mapped[str] = mapped_column(ForeignKey("users.id"))
    created_at: Mapped[datetime] = mapped_column(default=now)


class Recording(Base):
    """Frames from a device: a therapy session (kind 'session') or a calibration take
    ('iron', 'gesture', 'glide', 'check'). State: running, device_lost, stopped, interrupted."""

    __tablename__ = "recordings"
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    kind: Mapped[str] = mapped_column(String(16), default="session", index=True)
    patient_id: Mapped[str] = mapped_column(ForeignKey("patients.id"), index=True)
    device_id: Mapped[str] = mapped_column(String(64))
    state: Mapped[str] = mapped_column(String(16), default=RecordingState.RUNNING)
    sensor_ids: Mapped[list[str]] = mapped_column(JSON)
    profile_id: Mapped[str | None] = mapped_column(ForeignKey("hand_profiles.id"), nullable=True)
    iron_id: Mapped[str | None] = mapped_column(ForeignKey("calibrations.id"), nullable=True)
    fit_id: Mapped[str | None] = mapped_column(ForeignKey("calibrations.id"), nullable=True)
    started_at: Mapped[datetime] = mapped_column(default=now)
    stopped_at: Mapped[datetime | None] = mapped_column(nullable=True)
    frame_count: Mapped[int] = mapped_column(Integer, default=0)
    #: frames whose live estimate was skipped because the estimator fell behind
    live_skipped: Mapped[int] = mapped_column(Integer, default=0)
    #: frames the device sent that never arrived (gaps in its sequence numbers)
    device_gaps: Mapped[int] = mapped_column(Integer, default=0)
    created_by: Mapped[str] = mapped_column(ForeignKey("users.id"))
    message: Mapped[str] = mapped_column(Text, default="")
    #: the clinician's notes on a session (shown in its report)
    notes: Mapped[str] = mapped_column(Text, default="", server_default="")


class RawFrame(Base):
    """raw: float32 (N, 3) µT in sensor axes (NaN = no reading); quaternion: float64 (4,)."""

    __tablename__ = "raw_frames"
    recording_id: Mapped[str] = mapped_column(ForeignKey("recordings.id"), primary_key=True)
    seq: Mapped[int] = mapped_column(BigInteger, primary_key=True)
    t: Mapped[float] = mapped_column(Float)
    device_seq: Mapped[int] = mapped_column(BigInteger)
    raw: Mapped[bytes] = mapped_column(LargeBinary)
    quaternion: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)


class Calibration(Base):
    """An iron, fit or tendon-glide calibration of a patient: the file content (docs/formats.md) in
    `data`, its quality, and the recording it came from."""

    __tablename__ = "calibrations"
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    patient_id: Mapped[str] = mapped_column(ForeignKey("patients.id"), index=True)
    kind: Mapped[str] = mapped_column(String(16))
    profile_id: Mapped[str | None] = mapped_column(ForeignKey("hand_profiles.id"), nullable=True)
    recording_id: Mapped[str | None] = mapped_column(String(32), nullable=True)
    data: Mapped[dict[str, Any]] = mapped_column(JSON)
    quality: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    created_by: Mapped[str] = mapped_column(ForeignKey("users.id"))
    created_at: Mapped[datetime] = mapped_column(default=now)


class Estimate(Base):
    """One set of poses of a recording: the live one, the final offline one, or a re-estimate
    with another calibration or model. State: running, queued, done, failed."""

    __tablename__ = "estimates"
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    recording_id: Mapped[str] = mapped_column(ForeignKey("recordings.id"), index=True)
    kind: Mapped[str] = mapped_column(String(16))  # live, final, reestimate
    state: Mapped[str] = mapped_column(String(16), default=EstimateState.QUEUED)
    model: Mapped[str] = mapped_column(String(16), default="cylinder")
    profile_id: Mapped[str | None] = mapped_column(String(32), nullable=True)
    iron_id: Mapped[str | None] = mapped_column(String(32), nullable=True)
    fit_id: Mapped[str | None] = mapped_column(String(32), nullable=True)
    fingers: Mapped[list[str]] = mapped_column(JSON)
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    message: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(default=now)
    finished_at: Mapped[datetime | None] = mapped_column(nullable=True)


class Pose(Base):
    """angles: float32 (K, 4) degrees in the estimate's finger order (NaN when failed); sd: the
    same shape, each angle's standard uncertainty in degrees (NULL when none was judged);
    status: 0 converged, 1 bounded, 2 failed, 3 misfit, 4 disturbed
    (estimator.solver.FrameStatus)."""

    __tablename__ = "poses"
    estimate_id: Mapped[str] = mapped_column(ForeignKey("estimates.id"), primary_key=True)
    seq: Mapped[int] = mapped_column(BigInteger, primary_key=True)
    t: Mapped[float] = mapped_column(Float)
    status: Mapped[int] = mapped_column(SmallInteger)
    residual_ut: Mapped[float | None] = mapped_column(Float, nullable=True)
    angles: Mapped[bytes] = mapped_column(LargeBinary)
    sd: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)


class Share(Base):
    """A read-only link to one session; only the token's SHA-256 is stored."""

    __tablename__ = "shares"
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    recording_id: Mapped[str] = mapped_column(ForeignKey("recordings.id"), index=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    created_by: Mapped[str] = mapped_column(ForeignKey("users.id"))
    created_at: Mapped[datetime] = mapped_column(default=now)
    expires_at: Mapped[datetime] = mapped_column()
    revoked_at: Mapped[datetime | None] = mapped_column(nullable=True)


class Mark(Base):
    """An event a clinician marked during (or after) a session, at a time on its device clock."""

    __tablename__ = "marks"
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    recording_id: Mapped[str] = mapped_column(ForeignKey("recordings.id"), index=True)
    t: Mapped[float] = mapped_column(Float)
    label: Mapped[str] = mapped_column(String(200))
    created_by: Mapped[str] = mapped_column(ForeignKey("users.id"))
    created_at: Mapped[datetime] = mapped_column(default=now)


class AuditEntry(Base):
    """Who read or changed what; rows are only ever inserted (a database trigger refuses
    updates and deletes)."""

    __tablename__ = "audit_log"
    id: Mapped[int] = mapped_column(BigInteger().with_variant(Integer, "sqlite"), primary_key=True,
                                    autoincrement=True)
    at: Mapped[datetime] = mapped_column(default=now, index=True)
    actor: Mapped[str] = mapped_column(String(100))  # user name, "share:<id>" or "system"
    action: Mapped[str] = mapped_column(String(32))
    target: Mapped[str] = mapped_column(String(100))  # e.g. "patient:<id>"
    detail: Mapped[str] = mapped_column(Text, default="")
