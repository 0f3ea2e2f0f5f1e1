"""Patients, their hand profiles (caliper entries, versioned) and who may see them."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from server.audit import audit
from server.errors import Forbidden, Invalid, NotFound
from server.live.calibrated import latest_profile
from server.rigcheck import check_rig
from server.services.access import changeable_patient, visible_patient
from server.states import Role
from server.storage import models


def create_patient(db: Session, user: models.User, fields: dict[str, Any]) -> models.Patient:
    if user.role == Role.VIEWER:
        raise Forbidden("a viewer may not create patients")
    patient = models.Patient(**fields, created_by=user.id)
    db.add(patient)
    db.flush()
    audit(db, user.username, "create", f"patient:{patient.id}")
    return patient


def list_patients(db: Session, user: models.User) -> list[models.Patient]:
    """The patients the user created or was given (an admin: all)."""
    query = select(models.Patient).order_by(models.Patient.created_at)
    if user.role != Role.ADMIN:
        given = select(models.PatientAccess.patient_id).where(
            models.PatientAccess.user_id == user.id)
        query = query.where((models.Patient.created_by == user.id)
                            | models.Patient.id.in_(given))
    audit(db, user.username, "read", "patients")
    return list(db.scalars(query))


def calibrations_of(db: Session, patient_id: str) -> list[models.Calibration]:
    return list(db.scalars(select(models.Calibration).where(
        models.Calibration.patient_id == patient_id).order_by(models.Calibration.created_at)))


def add_profile(db: Session, user: models.User, patient_id: str,
                rig: dict[str, Any]) -> models.HandProfile:
    """A new hand-profile version from a caliper entry (docs/formats.md's rig); Invalid with the
    problems of a bad rig or one for the other hand."""
    patient = changeable_patient(db, user, patient_id)
    checked, problems = check_rig(rig)
    if checked is None:
        raise Invalid("; ".join(problems))
    if checked.hand != patient.hand:
        raise Invalid(f"hand: the rig is for a {checked.hand} hand, the patient's record says "
                      f"{patient.hand}")
    previous = latest_profile(db, patient.id)
    profile = models.HandProfile(patient_id=patient.id, rig=checked.to_dict(),
                                 version=(previous.version + 1) if previous else 1,
                                 created_by=user.id)
    db.add(profile)
    db.flush()
    audit(db, user.username, "update", f"patient:{patient.id}", f"hand profile v{profile.version}")
    return profile


def profiles_of(db: Session, user: models.User, patient_id: str) -> list[models.HandProfile]:
    patient = visible_patient(db, user, patient_id)
    audit(db, user.username, "read", f"patient:{patient.id}", "hand profiles")
    return list(db.scalars(select(models.HandProfile).where(
        models.HandProfile.patient_id == patient.id).order_by(models.HandProfile.version)))


def calibration(db: Session, user: models.User, patient_id: str,
                calibration_id: str) -> models.Calibration:
    patient = visible_patient(db, user, patient_id)
    cal = db.get(models.Calibration, calibration_id)
    if cal is None or cal.patient_id != patient.id:
        raise NotFound(f"no calibration '{calibration_id}'")
    audit(db, user.username, "read", f"calibration:{cal.id}")
    return cal


def grant(db: Session, user: models.User, patient_id: str, username: str) -> None:
    """Give another user (clinician or viewer) the patient."""
    patient = changeable_patient(db, user, patient_id)
    other = db.scalars(select(models.User).where(models.User.username == username)).first()
    if other is None:
        raise Invalid(f"username: no user '{username}'")
    if db.get(models.PatientAccess, (patient.id, other.id)) is None:
        db.add(models.PatientAccess(patient_id=patient.id, user_id=other.id, granted_by=user.id))
    audit(db, user.username, "grant", f"patient:{patient.id}", f"to {other.username}")
