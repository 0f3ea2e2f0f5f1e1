"""Request and response models: Create (what a client sends) and Read (what it gets back,
never a secret)."""

from __future__ import annotations

import re
from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from server.schemas.marks import MarkBrief

Role = Literal["admin", "clinician", "viewer"]


class Token(BaseModel):
    access_token: str
    token_type: Literal["bearer"] = "bearer"


class UserCreate(BaseModel):
    username: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.@-]+$")
    password: str = Field(min_length=8, max_length=200)
    role: Role


class PasswordChange(BaseModel):
    """POST /api/users/me/password: the caller's current password and the new one."""

    current_password: str = Field(min_length=1, max_length=200)
    new_password: str = Field(min_length=8, max_length=200)


class UserRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: str
    username: str
    role: Role


class Me(BaseModel):
    username: str
    role: Role


class PatientCreate(BaseModel):
    name: str = Field(min_length=1, max_length=200)
    hand: Literal["right", "left"] = "right"
    birth_date: str | None = Field(default=None, pattern=r"^\d{4}-\d{2}-\d{2}$")
    notes: str = Field(default="", max_length=10000)


class PatientRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: str
    name: str
    hand: str
    birth_date: str | None
    notes: str
    created_at: datetime


class ProfileRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: str
    version: int
    rig: dict[str, Any]
    created_at: datetime


class CalibrationRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: str
    kind: str
    profile_id: str | None
    recording_id: str | None
    quality: dict[str, Any]
    created_at: datetime


class CalibrationFull(CalibrationRead):
    data: dict[str, Any]


class PatientDetail(PatientRead):
    rig: dict[str, Any] | None
    profile: ProfileRead | None
    calibrations: list[CalibrationRead]


class Grant(BaseModel):
    username: str


class SessionCreate(BaseModel):
    patient_id: str
    device_id: str
    model: Literal["cylinder", "dipole"] = "cylinder"
    iron_id: str | None = None
    fit_id: str | None = None


class EstimateRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: str
    kind: str
    state: str
    model: str
    iron_id: str | None
    fit_id: str | None
    profile_id: str | None
    fingers: list[str]
    progress: float
    message: str
    created_at: datetime
    finished_at: datetime | None


class EstimateCreate(BaseModel):
    """A re-estimate: each field left out is the session's own (its live estimate's model, the
    calibration it was recorded with); `iron_id` / `fit_id` given as null estimate without."""

    model: Literal["cylinder", "dipole"] | None = None
    iron_id: str | None = None
    fit_id: str | None = None
    profile_id: str | None = None


class SessionRead(BaseModel):
    id: str
    patient_id: str
    device_id: str
    kind: str
    state: str
    started_at: datetime
    stopped_at: datetime | None
    frame_count: int
    live_poses: int
    live_skipped: int
    device_gaps: int
    sensor_ids: list[str]
    calibration: dict[str, Any]
    estimates: list[EstimateRead]
    poses: Literal["final", "live", "none"]
    message: str
    notes: str = ""
    #: the session's marks so far, in time order (a share page opened late shows them)
    marks: list[MarkBrief] = []


class SessionUpdate(BaseModel):
    """What a clinician may change of a session: its notes (shown in the report)."""

    model_config = ConfigDict(extra="forbid")
    notes: str = Field(max_length=20_000)


class ShareCreate(BaseModel):
    #: minutes until the link stops working (fractions allowed: 0.5 = 30 s); default 24 h
    expires_in_minutes: float | None = Field(default=None, ge=0.1, le=60 * 24 * 90)


class ShareRead(BaseModel):
    id: str
    url: str
    token: str
    expires_at: datetime


class WizardStart(BaseModel):
    kind: Literal["iron", "gesture", "glide", "check"]
    patient_id: str
    device_id: str
    iron_id: str | None = None


class DeviceControl(BaseModel):
    """Simulated glove only: what a test or a demo wants to happen."""

    drop_s: float | None = Field(default=None, gt=0, le=60)
    disturbance_uT: float | None = Field(default=None, ge=0, le=500)
    interference_uT: float | None = Field(default=None, ge=0, le=100)


class DeviceScan(BaseModel):
    """How long to listen for advertisements (s); the server's ble_scan_timeout_s if null."""

    timeout_s: float | None = Field(default=None, ge=0.5, le=30)


class FoundDevice(BaseModel):
    """A glove heard advertising: `device_id` is its registered device, if any."""

    address: str
    name: str | None
    rssi_dbm: int | None
    legacy: bool
    device_id: str | None


class ScanRead(BaseModel):
    found: list[FoundDevice]


_MAC = r"[0-9A-Fa-f]{2}(:[0-9A-Fa-f]{2}){5}"
_UUID = r"[0-9A-Fa-f]{8}-[0-9A-Fa-f]{4}-[0-9A-Fa-f]{4}-[0-9A-Fa-f]{4}-[0-9A-Fa-f]{12}"


class BleDeviceCreate(BaseModel):
    """A BLE glove to add, by its address: a MAC (Linux, Windows) or the UUID macOS reports."""

    address: str
    name: str | None = Field(default=None, min_length=1, max_length=100)
    legacy: bool = False

    @field_validator("address")
    @classmethod
    def _address(cls, value: str) -> str:
        value = value.strip()
        if not (re.fullmatch(_MAC, value) or re.fullmatch(_UUID, value)):
            raise ValueError(f"'{value}' is not a BLE address: expected six hex pairs separated "
                             "by ':' (AA:BB:CC:DD:EE:FF) or a UUID as macOS reports "
                             "(12345678-9ABC-DEF0-1234-56789ABCDEF0)")
        return value.upper()


class DeviceRead(BaseModel):
    """A device as GET /api/devices lists it; a simulated glove's page adds a few keys."""

    model_config = ConfigDict(extra="allow")
    id: str
    kind: str
    name: str
    status: str
    sensor_ids: list[str]
    in_use_by: str | None
    #: frames per second received lately (running recording or check), else the last check's
    rate_hz: float | None
    #: BLE: RSSI of the latest advertisement seen (dBm)
    signal_dbm: int | None
    address: str | None


class DeviceCheck(BaseModel):
    seconds: float = Field(default=2.0, ge=0.5, le=10)


class CheckRead(BaseModel):
    """What a check saw: frames in the window, per wall second, missing by sequence number."""

    device_id: str
    status: str
    frames: int
    rate_hz: float
    lost: int
    signal_dbm: int | None
    sensor_ids: list[str]
    message: str | None
