"""The states a recording and an estimate go through, and the users' roles, as string enums:
their values are what the database stores and the API returns (docs/api.md)."""

from __future__ import annotations

from enum import StrEnum


class RecordingState(StrEnum):
    RUNNING = "running"
    DEVICE_LOST = "device_lost"  # the device dropped; frames resume when it reconnects
    STOPPED = "stopped"
    INTERRUPTED = "interrupted"  # the server stopped while it was running
    FITTING = "fitting"  # a calibration take whose fit runs in the background
    DONE = "done"  # a calibration take accepted
    REJECTED = "rejected"  # a calibration take refused (the reason in its message)
    CANCELLED = "cancelled"
    #: what the calibration page shows for a take still recording
    RECORDING = "recording"


#: the states in which a recording is taking frames
LIVE_STATES = (RecordingState.RUNNING, RecordingState.DEVICE_LOST)


class EstimateState(StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    DONE = "done"
    FAILED = "failed"


class EstimateKind(StrEnum):
    LIVE = "live"  # the streaming estimate while recording
    FINAL = "final"  # the offline pipeline once the session stopped
    REESTIMATE = "reestimate"  # the offline pipeline again, with another calibration or model


class Role(StrEnum):
    ADMIN = "admin"
    CLINICIAN = "clinician"
    VIEWER = "viewer"
