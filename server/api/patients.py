"""Patients, their hand profiles (caliper entries, versioned) and who may see them."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Body, status

from server.api.deps import DbDep, UserDep
from server.audit import audit
from server.live.calibrated import latest_profile
from server.schemas import (
    CalibrationFull,
    CalibrationRead,
    Grant,
    PatientCreate,
    PatientDetail,
    PatientRead,
    ProfileRead,
)
from server.services import patients
from server.services.access import visible_patient
from server.storage import models

router = APIRouter(prefix="/api/patients", tags=["patients"])


@router.post("", response_model=PatientRead, status_code=status.HTTP_201_CREATED)
def create_patient(body: PatientCreate, user: UserDep, db: DbDep) -> models.Patient:
    return patients.create_patient(db, user, body.model_dump())


@router.get("", response_model=list[PatientRead])
def list_patients(user: UserDep, db: DbDep) -> list[models.Patient]:
    return patients.list_patients(db, user)


@router.get("/{patient_id}", response_model=PatientDetail)
def get_patient(patient_id: str, user: UserDep, db: DbDep) -> PatientDetail:
    patient = visible_patient(db, user, patient_id)
    profile = latest_profile(db, patient.id)
    cals = patients.calibrations_of(db, patient.id)
    audit(db, user.username, "read", f"patient:{patient.id}")
    return PatientDetail(
        **PatientRead.model_validate(patient).model_dump(),
        rig=profile.rig if profile else None,
        profile=ProfileRead.model_validate(profile) if profile else None,
        calibrations=[CalibrationRead.model_validate(c) for c in cals])


@router.put("/{patient_id}/rig", response_model=ProfileRead)
def put_rig(patient_id: str, user: UserDep, db: DbDep,
            rig: dict[str, Any] = Body(...)) -> models.HandProfile:  # noqa: B008
    """Caliper hand-dimension entry (docs/formats.md's rig). Each entry is a new version; the
    earlier ones stay (calibrations and sessions keep pointing at the one they used)."""
    return patients.add_profile(db, user, patient_id, rig)


@router.get("/{patient_id}/rigs", response_model=list[ProfileRead])
def list_rigs(patient_id: str, user: UserDep, db: DbDep) -> list[models.HandProfile]:
    return patients.profiles_of(db, user, patient_id)


@router.get("/{patient_id}/calibrations/{calibration_id}", response_model=CalibrationFull)
def get_calibration(patient_id: str, calibration_id: str, user: UserDep,
                    db: DbDep) -> models.Calibration:
    return patients.calibration(db, user, patient_id, calibration_id)


@router.post("/{patient_id}/access", status_code=status.HTTP_204_NO_CONTENT)
def grant(patient_id: str, body: Grant, user: UserDep, db: DbDep) -> None:
    """Give another user (clinician or viewer) this patient."""
    patients.grant(db, user, patient_id, body.username)
