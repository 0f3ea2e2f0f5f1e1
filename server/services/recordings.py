"""Starting and stopping a recording on a device, shared by live sessions and the calibration
wizards."""

from __future__ import annotations

import asyncio
from typing import Any

from sqlalchemy import update
from sqlalchemy.orm import Session

from estimator.solver import EstimateOptions
from estimator.streaming import StreamingEstimator
from server.audit import audit
from server.devices.base import Activity
from server.errors import Conflict, Invalid, NotFound, Unavailable
from server.live.calibrated import latest_calibration, latest_profile, load_inputs
from server.live.devices import Busy
from server.live.manager import Manager
from server.services.access import changeable_patient, changeable_recording
from server.states import EstimateKind, EstimateState, RecordingState
from server.storage import models
from server.storage.db import Database

ACTIVITY: dict[str, Activity] = {"session": "session", "iron": "figure8", "gesture": "gesture",
                                 "glide": "glide", "check": "still"}


def _prepare(db: Database, manager: Manager, user: models.User, kind: str, patient_id: str,
             device_id: str, iron_id: str | None, fit_id: str | None,
             model: str) -> tuple[str, str | None, Any]:
    """Checks and rows; returns the recording id, the live estimate id and the estimator."""
    device = manager.devices.get(device_id)
    with db.session() as s:
        patient = changeable_patient(s, user, patient_id)
        if device is None:
            raise Invalid(f"device_id: no device '{device_id}' (GET /api/devices)")
        busy = manager.devices.busy(device_id)
        if busy:
            raise Conflict(busy)
        profile = latest_profile(s, patient.id)
        if profile is None and kind != "iron":
            raise Conflict("the patient has no hand profile yet: "
                           f"enter the caliper dimensions (PUT /api/patients/{patient.id}/rig)")
        if profile is not None:
            rig_sensors = [x["id"] for x in profile.rig["sensors"]]
            missing = [x for x in rig_sensors if x not in device.sensor_ids]
            if missing:
                raise Conflict(f"device '{device_id}' has no sensor {', '.join(missing)} of "
                               "the patient's rig")
        chosen: dict[str, str | None] = {}
        for key, cal_kind, given in (("iron_id", "iron", iron_id), ("fit_id", "fit", fit_id)):
            if given:
                chosen[key] = check_calibration(s, patient.id, key, cal_kind, given)
            else:
                cal = latest_calibration(s, patient.id, cal_kind)
                usable = cal is not None and (cal_kind == "iron" or (
                    profile is not None and cal.profile_id == profile.id))
                chosen[key] = cal.id if cal is not None and usable else None
        if kind in ("iron", "gesture", "glide"):  # what this take calibrates is not used yet
            chosen["fit_id"] = None
        if kind == "iron":
            chosen["iron_id"] = None
        rec = models.Recording(kind=kind, patient_id=patient.id, device_id=device_id,
                               sensor_ids=list(device.sensor_ids),
                               profile_id=profile.id if profile else None,
                               iron_id=chosen["iron_id"], fit_id=chosen["fit_id"],
                               created_by=user.id)
        s.add(rec)
        s.flush()
        estimator = estimate_id = None
        if kind == "session":
            inputs = load_inputs(s, rec.profile_id, rec.iron_id, rec.fit_id)
            estimator = StreamingEstimator(inputs.rig, list(device.sensor_ids),
                                           EstimateOptions(model=model, prior="filter"),  # type: ignore[arg-type]
                                           iron=inputs.iron, fit=inputs.fit)
            est = models.Estimate(recording_id=rec.id, kind=EstimateKind.LIVE,
                                  state=EstimateState.RUNNING, model=model,
                                  profile_id=rec.profile_id, iron_id=rec.iron_id,
                                  fit_id=rec.fit_id, fingers=list(estimator.fingers))
            s.add(est)
            s.flush()
            estimate_id = est.id
        audit(s, user.username, "start", f"{kind}:{rec.id}",
              f"device {device_id}")
        return rec.id, estimate_id, estimator


def check_calibration(s: Session, patient_id: str, key: str, kind: str, cal_id: str) -> str:
    """A calibration named in a request must be the patient's and of the right kind (Invalid)."""
    cal = s.get(models.Calibration, cal_id)
    if cal is None or cal.patient_id != patient_id or cal.kind != kind:
        raise Invalid(f"{key}: no {kind} calibration '{cal_id}' of this patient")
    return cal_id


async def stop_recording(db: Database, manager: Manager, user: models.User, rec_id: str,
                         kinds: tuple[str, ...], what: str) -> str:
    """Stop a running recording the caller may change (NotFound / Forbidden / Conflict
    otherwise); its kind."""
    def check() -> str:
        with db.session() as s:
            rec = changeable_recording(s, user, rec_id,
                                       kind=kinds[0] if len(kinds) == 1 else None)
            if rec.kind not in kinds:
                raise NotFound(f"no {what} '{rec_id}'")
            if rec.id not in manager.running:
                raise Conflict(f"{what} '{rec_id}' is not running ({rec.state})")
            audit(s, user.username, "stop", f"{rec.kind}:{rec.id}")
            return rec.kind
    kind = await asyncio.to_thread(check)
    live = manager.running.get(rec_id)
    if live is not None:
        await live.stop()
    return kind


async def begin_recording(db: Database, manager: Manager, user: models.User, kind: str,
                          patient_id: str, device_id: str, iron_id: str | None = None,
                          fit_id: str | None = None, model: str = "cylinder") -> str:
    rec_id, estimate_id, estimator = await asyncio.to_thread(
        _prepare, db, manager, user, kind, patient_id, device_id, iron_id, fit_id, model)
    device = manager.devices.get(device_id)
    assert device is not None  # checked by _prepare; devices are never removed
    try:
        await manager.recordings.start(rec_id, device, ACTIVITY[kind], estimator, estimate_id,
                                       keep_frames=kind != "session")
    except Busy as exc:
        await asyncio.to_thread(_abandon, db, rec_id, "the device was taken by another recording")
        raise Conflict(f"device '{device_id}' is in use") from exc
    except Exception as exc:
        await asyncio.to_thread(_abandon, db, rec_id, f"the device failed to start: {exc}")
        raise Unavailable(f"device '{device_id}' could not start: {exc}") from exc
    return rec_id


def _abandon(db: Database, rec_id: str, message: str) -> None:
    """A recording that never started: stopped, and its live estimate failed."""
    with db.session() as s:
        rec = s.get(models.Recording, rec_id)
        if rec is not None:
            rec.state, rec.message = RecordingState.STOPPED, message
            rec.stopped_at = models.now()
        s.execute(update(models.Estimate).where(models.Estimate.recording_id == rec_id)
                  .values(state=EstimateState.FAILED, message=message))
