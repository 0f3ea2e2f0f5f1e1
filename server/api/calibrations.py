"""Calibration wizards: start a take on a device, follow its progress, finish (→ a stored
calibration with its quality, or 422 with the reason and what to do) or cancel it."""

from __future__ import annotations

import asyncio
from typing import Any

from fastapi import APIRouter, Response, status

from server.api.deps import DatabaseDep, ManagerDep, UserDep
from server.schemas import WizardStart
from server.services import takes
from server.services.recordings import begin_recording

router = APIRouter(prefix="/api/calibrations", tags=["calibrations"])


@router.post("", status_code=status.HTTP_201_CREATED)
async def start(body: WizardStart, database: DatabaseDep, manager: ManagerDep,
                user: UserDep) -> dict[str, Any]:
    """Starts a take. The simulated glove acts it out (magnets off for the figure-eight)."""
    rec_id = await begin_recording(database, manager, user, body.kind, body.patient_id,
                                   body.device_id, iron_id=body.iron_id)
    return await asyncio.to_thread(takes.read_take, database, manager, rec_id, None)


@router.get("/{take_id}")
async def progress(take_id: str, database: DatabaseDep, manager: ManagerDep,
                   user: UserDep) -> dict[str, Any]:
    return await asyncio.to_thread(takes.read_take, database, manager, take_id, user)


@router.post("/{take_id}/cancel")
async def cancel(take_id: str, database: DatabaseDep, manager: ManagerDep,
                 user: UserDep) -> dict[str, Any]:
    return await takes.cancel_take(database, manager, user, take_id)


@router.post("/{take_id}/finish")
async def finish_take(take_id: str, database: DatabaseDep, manager: ManagerDep,
                      response: Response, user: UserDep, wait: bool = False) -> dict[str, Any]:
    """Stops the take and computes its result; a rejected take answers 422 with the reason.
    The fit of a gesture or a tendon glide (made again with the profile's other one when it
    exists) takes seconds to a minute: unless `wait`, it answers 202 at once with the
    state `fitting` (and the seconds spent so far on each GET) until it is `done` or
    `rejected` (the reason in `message`)."""
    fitting, described = await takes.finish_take(database, manager, user, take_id, wait)
    if fitting:
        response.status_code = status.HTTP_202_ACCEPTED
    return described
