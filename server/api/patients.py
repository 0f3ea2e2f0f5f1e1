"""Patients, their hand profiles (caliper entries, versioned) and who may see them."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Body, HTTPException, status
from sqlalchemy import select

from server.api.deps import DbDep, UserDep, changeable_patient, visible_patient
from server.audit import audit
from server.live.calibrated import latest_profile
from server.rigcheck import check_rig
from server.schemas import (
    CalibrationFull,
    CalibrationRead,
    Grant,
    PatientCreate,
    PatientDetail,
    PatientRead,
    ProfileRead,
)
from server.storage import models

router = APIRouter(prefix="/api/patients", tags=["patients"])


@router.post("", response_model=PatientRead, status_code=status.HTTP_201_CREATED)
def create_patient(body: PatientCreate, user: UserDep, db: DbDep) -> models.Patient:
    if user.role == "viewer":
        raise HTTPException(status.HTTP_403_FORBIDDEN, "a viewer may not create patients")
    patient = models.Patient(**body.model_dump(), created_by=user.id)
    db.add(patient)
    db.flush()
    audit(db, user.username, "create", f"patient:{patient.id}")
    return patient


@router.get("", response_model=list[PatientRead])
def list_patients(user: UserDep, db: DbDep) -> list[models.Patient]:
    query = select(models.Patient).order_by(models.Patient.created_at)
    if user.role != "admin":
        given = select(models.PatientAccess.patient_id).where(
            models.PatientAccess.user_id == user.id)
        query = query.where((models.Patient.created_by == user.id)
                            | models.Patient.id.in_(given))
    audit(db, user.username, "read", "patients")
    return list(db.scalars(query))


@router.get("/{patient_id}", response_model=PatientDetail)
def get_patient(patient_id: str, user: UserDep, db: DbDep) -> PatientDetail:
    patient = visible_patient(db, user, patient_id)
    profile = latest_profile(db, patient.id)
    cals = db.scalars(select(models.Calibration).where(
        models.Calibration.patient_id == patient.id).order_by(models.Calibration.created_at))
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
    patient = changeable_patient(db, user, patient_id)
    checked, problems = check_rig(rig)
    if checked is None:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, "; ".join(problems))
    if checked.hand != patient.hand:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT,
                            f"hand: the rig is for a {checked.hand} hand, the patient's "
                            f"record says {patient.hand}")
    previous = latest_profile(db, patient.id)
    profile = models.HandProfile(patient_id=patient.id, rig=checked.to_dict(),
                                 version=(previous.version + 1) if previous else 1,
                                 created_by=user.id)
    db.add(profile)
    db.flush()
    audit(db, user.username, "update", f"patient:{patient.id}", f"hand profile v{profile.version}")
    return profile


@router.get("/{patient_id}/rigs", response_model=list[ProfileRead])
def list_rigs(patient_id: str, user: UserDep, db: DbDep) -> list[models.HandProfile]:
    patient = visible_patient(db, user, patient_id)
    audit(db, user.username, "read", f"patient:{patient.id}", "hand profiles")
    return list(db.scalars(select(models.HandProfile).where(
        models.HandProfile.patient_id == patient.id).order_by(models.HandProfile.version)))


@router.get("/{patient_id}/calibrations/{calibration_id}", response_model=CalibrationFull)
def get_calibration(patient_id: str, calibration_id: str, user: UserDep,
                    db: DbDep) -> models.Calibration:
    patient = visible_patient(db, user, patient_id)
    cal = db.get(models.Calibration, calibration_id)
    if cal is None or cal.patient_id != patient.id:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no calibration '{calibration_id}'")
    audit(db, user.username, "read", f"calibration:{cal.id}")
    return cal


@router.post("/{patient_id}/access", status_code=status.HTTP_204_NO_CONTENT)
def grant(patient_id: str, body: Grant, user: UserDep, db: DbDep) -> None:
    """Give another user (clinician or viewer) this patient."""
    patient = changeable_patient(db, user, patient_id)
    other = db.scalars(select(models.User).where(models.User.username == body.username)).first()
    if other is None:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT,
                            f"username: no user '{body.username}'")
    if db.get(models.PatientAccess, (patient.id, other.id)) is None:
        db.add(models.PatientAccess(patient_id=patient.id, user_id=other.id, granted_by=user.id))
    audit(db, user.username, "grant", f"patient:{patient.id}", f"to {other.username}")
