"""Calibration takes: their progress while recording, and their result once stopped (a stored
calibration with its quality, or the rejection with the reason and what to do)."""

from __future__ import annotations

import asyncio
from dataclasses import replace
from datetime import UTC, datetime
from typing import Any

import numpy as np
from sqlalchemy import select

from estimator.io.recording import Recording
from server.audit import audit
from server.errors import Invalid, NotFound
from server.live.calibrated import Inputs, load_inputs
from server.live.manager import Manager
from server.services.access import visible_recording
from server.services.recordings import stop_recording
from server.states import RecordingState
from server.storage import models
from server.storage.db import Database
from server.storage.frames import load_recording
from server.wizards import Result, finish, live_progress

KINDS = ("iron", "gesture", "glide", "check")
#: what a take of each kind produces
CALIBRATION_KIND = {"iron": "iron", "gesture": "fit", "glide": "glide", "check": "check"}


def _inputs(s: Any, rec: models.Recording) -> Inputs | None:
    if rec.profile_id is None:
        return None
    return load_inputs(s, rec.profile_id, rec.iron_id, rec.fit_id)


def _frames(manager: Manager, rec: models.Recording) -> Recording | None:
    live = manager.running.get(rec.id)
    if live is None or live.frames is None:
        return None
    frames = list(live.frames)
    if not frames:
        return Recording(np.zeros(0), np.zeros((0, len(rec.sensor_ids), 3)), list(rec.sensor_ids))
    return Recording(np.array([f.t for f in frames]), np.stack([f.raw for f in frames]),
                     list(rec.sensor_ids), None, f"{rec.kind} take")


def describe(s: Any, manager: Manager, rec: models.Recording) -> dict[str, Any]:
    live = manager.running.get(rec.id)
    out: dict[str, Any] = {"id": rec.id, "kind": rec.kind, "patient_id": rec.patient_id,
                           "device_id": rec.device_id,
                           "state": RecordingState.RECORDING if live is not None else rec.state,
                           "started_at": rec.started_at.isoformat(), "message": rec.message,
                           "iron_id": rec.iron_id, "fit_id": rec.fit_id}
    if live is not None:
        taken = _frames(manager, rec)
        inputs = _inputs(s, rec)
        assert taken is not None
        out["progress"] = live_progress(rec.kind, taken, inputs.rig if inputs else None,
                                        inputs.iron if inputs else None)
    if rec.state == RecordingState.FITTING and rec.stopped_at is not None:
        out["fitting_s"] = round((datetime.now(UTC) - rec.stopped_at).total_seconds(), 1)
    cal = s.query(models.Calibration).filter(models.Calibration.recording_id == rec.id).first()
    if cal is not None:
        out["calibration_id"] = cal.id
        out["quality"] = cal.quality
    return out


def read_take(db: Database, manager: Manager, rec_id: str,
              user: models.User | None) -> dict[str, Any]:
    with db.session() as s:
        rec = (visible_recording(s, user, rec_id, kind=None) if user is not None
               else s.get(models.Recording, rec_id))
        if rec is None or rec.kind not in KINDS:
            raise NotFound(f"no calibration take '{rec_id}'")
        return describe(s, manager, rec)


#: how the wizard's messages name a take
SOURCES = {"iron": "the figure-eight", "gesture": "the fitting gesture",
           "glide": "the tendon glide", "check": "the environment check"}
#: the take the fit pairs with each kind: a gesture with a glide, a glide with a gesture
PAIRED = {"gesture": "glide", "glide": "gesture"}


def _other_take(s: Any, rec: models.Recording) -> Recording | None:
    """The accepted take of the paired kind for the same hand profile, newest first."""
    kind = PAIRED.get(rec.kind)
    if kind is None or rec.profile_id is None:
        return None
    other = s.scalars(select(models.Recording).where(
        models.Recording.kind == kind, models.Recording.state == RecordingState.DONE,
        models.Recording.profile_id == rec.profile_id)
        .order_by(models.Recording.started_at.desc())).first()
    if other is None:
        return None
    return replace(load_recording(s, other), source=SOURCES[kind])


#: fits running in the background (kept referenced until they end)
_fits: set[asyncio.Task[Any]] = set()


def set_state(db: Database, take_id: str, state: RecordingState, message: str) -> None:
    with db.session() as s:
        rec = s.get(models.Recording, take_id)
        assert rec is not None
        rec.state, rec.message = state, message


def compute(db: Database, manager: Manager, take_id: str,
             user: models.User) -> tuple[Result, dict[str, Any]]:
    """The take's result, stored: a calibration with its quality, or the rejection."""
    with db.session() as s:
        rec = s.get(models.Recording, take_id)
        assert rec is not None
        taken = replace(load_recording(s, rec), source=SOURCES.get(rec.kind, rec.kind))
        inputs = _inputs(s, rec)
        other = _other_take(s, rec)
    try:
        result = finish(rec.kind, taken, inputs.rig if inputs else None,
                        inputs.iron if inputs else None, inputs.fit if inputs else None, other)
    except Exception as exc:  # a crash in the fit must not leave the take "fitting"
        result = Result(None, {}, f"the calibration failed: {exc}")
    with db.session() as s:
        rec = s.get(models.Recording, take_id)
        assert rec is not None
        if result.data is not None:
            s.add(models.Calibration(patient_id=rec.patient_id, kind=CALIBRATION_KIND[rec.kind],
                                     profile_id=rec.profile_id, recording_id=rec.id,
                                     data=result.data, quality=result.quality,
                                     created_by=user.id))
        if result.refit is not None:  # the glide made the fit again, with the gesture
            s.add(models.Calibration(patient_id=rec.patient_id, kind="fit",
                                     profile_id=rec.profile_id, recording_id=rec.id,
                                     data=result.refit[0], quality=result.refit[1],
                                     created_by=user.id))
        rec.state = RecordingState.REJECTED if result.rejected else RecordingState.DONE
        rec.message = result.rejected or "accepted"
        audit(s, user.username, "calibrate", f"{rec.kind}:{rec.id}", rec.message)
        s.flush()
        return result, describe(s, manager, rec)


async def stop_take(db: Database, manager: Manager, user: models.User, take_id: str) -> str:
    """Stops the take; its kind."""
    return await stop_recording(db, manager, user, take_id, KINDS, "calibration take")


async def cancel_take(db: Database, manager: Manager, user: models.User,
                      take_id: str) -> dict[str, Any]:
    await stop_take(db, manager, user, take_id)

    def mark() -> dict[str, Any]:
        with db.session() as s:
            rec = s.get(models.Recording, take_id)
            assert rec is not None
            rec.state, rec.message = RecordingState.CANCELLED, "cancelled"
            audit(s, user.username, "cancel", f"{rec.kind}:{rec.id}")
            return describe(s, manager, rec)
    return await asyncio.to_thread(mark)


async def finish_take(db: Database, manager: Manager, user: models.User, take_id: str,
                      wait: bool) -> tuple[bool, dict[str, Any]]:
    """Stops the take and computes its result (Invalid with the reason when rejected). A
    gesture's or a glide's fit runs in the background unless `wait`: then the take is
    described `fitting` at once. Returns whether the fit is still running, and the take."""
    kind = await stop_take(db, manager, user, take_id)
    if kind in PAIRED and not wait:
        await asyncio.to_thread(set_state, db, take_id, RecordingState.FITTING,
                                f"fitting {SOURCES[kind]}")
        # described before the fit starts: a take it rejects at once (no flexion) would
        # otherwise be described `rejected` here, racing the fit thread
        accepted = await asyncio.to_thread(read_take, db, manager, take_id, None)
        task = asyncio.create_task(asyncio.to_thread(compute, db, manager, take_id, user))
        _fits.add(task)
        task.add_done_callback(_fits.discard)
        return True, accepted
    result, described = await asyncio.to_thread(compute, db, manager, take_id, user)
    if result.rejected:
        raise Invalid(f"{described['kind']} take rejected: {result.rejected}")
    return False, described
