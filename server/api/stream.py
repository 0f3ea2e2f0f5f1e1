"""WS /api/sessions/{id}/stream: live poses (docs/api.md's messages) to any number of viewers."""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
from datetime import datetime
from typing import Any

import numpy as np
from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from estimator.io.poses import JOINTS
from server.api.deps import DatabaseDep, ManagerDep, SettingsDep
from server.api.handshake import refuse, websocket_token
from server.errors import DomainError
from server.live.events import FloatArray, Message, PoseEvent, PoseStatus
from server.live.fanout import CLOSE, deliver
from server.services.access import still_shared, watching

router = APIRouter(tags=["sessions"])


def pose_json(pose: PoseEvent) -> dict[str, Any]:
    """docs/api.md's live pose message: t to 0.1 ms, the residual to 1 nT (null for a failed frame
    or a residual that is not finite), the angles and their `sd` to 0.01° (`sd` only when the
    estimator judged every angle); a failed frame has no fingers. A misfit frame is `disturbed`
    on the wire: docs/api.md knows one status for a frame the model cannot explain."""
    failed = pose.failed
    status = PoseStatus.DISTURBED if pose.status == PoseStatus.MISFIT else pose.status
    out: dict[str, Any] = {"seq": pose.seq, "t": round(float(pose.t), 4),
                           "status": str(status),
                           "residual_uT": None if failed or not math.isfinite(pose.residual_ut)
                           else round(float(pose.residual_ut), 3)}
    out["fingers"] = {} if failed else _per_finger(pose.fingers, pose.angles_deg)
    sd = pose.sd_deg
    if not failed and sd is not None and bool(np.all(np.isfinite(sd))):
        out["sd"] = _per_finger(pose.fingers, sd)
    return out


def _per_finger(fingers: tuple[str, ...], values: FloatArray) -> dict[str, dict[str, float]]:
    return {f: {j: round(float(a), 2) for j, a in zip(JOINTS, values[k], strict=True)}
            for k, f in enumerate(fingers)}


def as_json(message: Message) -> dict[str, Any]:
    return pose_json(message) if isinstance(message, PoseEvent) else message


@router.websocket("/api/sessions/{session_id}/stream")
async def stream(websocket: WebSocket, session_id: str, db: DatabaseDep, settings: SettingsDep,
                 manager: ManagerDep, token: str | None = None) -> None:
    """Auth by `?token=` (a user or share token) or an Authorization header. A refused
    handshake gets an HTTP answer with docs/api.md's status (401 bad or expired token, 404 no such
    session) and a JSON `detail`. A share viewer is closed (code 4401) when its share is
    revoked or expires. A viewer may send `{"ack": seq}` now and then, the last pose it has
    shown; it then gets no new pose while fanout.IN_FLIGHT sent are unacknowledged (the poses
    meanwhile are missed: a gap in seq)."""
    token = websocket_token(websocket, token)

    def authorise() -> tuple[str | None, datetime | None, str]:
        with db.session() as s:
            caller, rec = watching(s, settings, token, session_id)
            return caller.share_id, caller.expires_at, rec.state
    try:
        share_id, expires_at, state = await asyncio.to_thread(authorise)
    except DomainError as exc:
        await refuse(websocket, exc)
        return
    await websocket.accept()
    live = manager.running.get(session_id)
    if live is None:
        await websocket.send_json({"event": state})
        await websocket.close()
        return
    sub = manager.hub.subscribe(session_id, share_id, expires_at)
    if share_id is not None and not await asyncio.to_thread(still_shared, db, token or ""):
        manager.hub.unsubscribe(sub)
        await websocket.close(code=4401, reason="the share link was revoked")
        return
    await websocket.send_json({"event": "subscribed", "state": live.state,
                               "fingers": list(live.estimator.fingers) if live.estimator else [],
                               **live.alerts.standing()})

    gone = asyncio.Event()

    async def client_gone() -> None:
        """Takes the viewer's acknowledgements until it leaves (or sends a close), then wakes
        the sender with a close of its own."""
        with contextlib.suppress(WebSocketDisconnect, RuntimeError):
            while (received := await websocket.receive())["type"] != "websocket.disconnect":
                with contextlib.suppress(ValueError):  # not JSON: ignored, as binary is
                    sub.acknowledge(json.loads(received.get("text") or "null"))
        gone.set()
        deliver(sub, CLOSE)

    watcher = asyncio.create_task(client_gone())
    try:
        while True:
            message = await sub.queue.get()
            if message is CLOSE:
                if gone.is_set():
                    break
                if sub.closed_reason in ("revoked", "expired"):
                    await websocket.send_json({"event": sub.closed_reason})
                    await websocket.close(code=4401, reason=f"the share link {sub.closed_reason}")
                else:
                    await websocket.close()
                break
            if sub.admits(message):
                await websocket.send_json(as_json(message))
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        manager.hub.unsubscribe(sub)
        watcher.cancel()

