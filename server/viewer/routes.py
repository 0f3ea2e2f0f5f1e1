"""GET /viewer/{id}/: viser's client page; WS /viewer/{id}/ws: the authenticated proxy to the
loopback-only viser server (bridge.py), and the task that moves this viewer's hand."""

from __future__ import annotations

import asyncio
import contextlib
import logging
from datetime import datetime
from pathlib import Path
from typing import Any

import viser
import websockets
from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from fastapi.responses import HTMLResponse
from websockets.asyncio.client import ClientConnection

from server.api.deps import DatabaseDep, ManagerDep, SettingsDep, ViewerDep
from server.api.handshake import refuse, websocket_token
from server.errors import Conflict, DomainError, Malformed
from server.live.calibrated import load_inputs
from server.live.events import PoseEvent, PoseStatus
from server.live.fanout import CLOSE, Subscriber
from server.services.access import still_shared, watching
from server.states import RecordingState
from server.viewer.bridge import build_scene
from server.viewer.hand import HandGeometry, hand_geometry

router = APIRouter(tags=["viewer"])
log = logging.getLogger("maghand.viewer")
CLIENT_PAGE = Path(viser.__file__).parent / "client" / "build" / "index.html"
#: the hand is redrawn at most this often (s); a viewer behind skips to the newest pose
MIN_INTERVAL = 1 / 60
#: the hub's events that change what the 3D view says of the glove
DEVICE_EVENTS = (RecordingState.DEVICE_LOST, "device_resumed")
#: viser's client connects to `?websocket=`; point it at this session's proxy, with the
#: page's token, before the (deferred, module) client script runs
WEBSOCKET_PARAM = (
    "<script>(function(){var p=new URLSearchParams(location.search);"
    "if(p.has('websocket'))return;"
    "var base=location.href.split('?')[0].split('#')[0].replace(/^http/,'ws');"
    "if(!base.endsWith('/'))base+='/';"
    "p.set('websocket',base+'ws?token='+encodeURIComponent(p.get('token')||''));"
    "p.delete('token');"
    "history.replaceState(null,'',location.pathname+'?'+p.toString());})();</script>")


@router.get("/viewer/{session_id}/", response_class=HTMLResponse)
def viewer_page(session_id: str) -> HTMLResponse:
    """viser's built client (one self-contained file). It holds no session data: the
    websocket checks the `?token=` the page passes on."""
    html = CLIENT_PAGE.read_text(encoding="utf-8")
    return HTMLResponse(html.replace("<head>", "<head>" + WEBSOCKET_PARAM, 1),
                        headers={"Cache-Control": "no-store", "Referrer-Policy": "no-referrer"})


@router.websocket("/viewer/{session_id}/ws")
async def viewer_socket(websocket: WebSocket, session_id: str, db: DatabaseDep,
                        settings: SettingsDep, manager: ManagerDep, bridge: ViewerDep,
                        token: str | None = None) -> None:
    """Auth as the live stream's (a user or this session's share token, `?token=` or an
    Authorization header); refused → an HTTP denial (401/404) at the handshake. Then frames
    are proxied both ways to viser with the client's `viser-v<version>` subprotocol. A share
    viewer is closed (4401) when its share is revoked or expires."""
    token = websocket_token(websocket, token)

    def authorise() -> tuple[str | None, datetime | None, HandGeometry]:
        with db.session() as s:
            caller, rec = watching(s, settings, token, session_id)  # rolled back on a 409
            try:
                rig = load_inputs(s, rec.profile_id, None, None).rig
            except LookupError as exc:
                raise Conflict(str(exc)) from exc
            return caller.share_id, caller.expires_at, hand_geometry(rig)
    try:
        share_id, expires_at, hand = await asyncio.to_thread(authorise)
    except DomainError as exc:
        await refuse(websocket, exc)
        return
    offered = [p for p in websocket.scope.get("subprotocols", []) if p.startswith("viser-v")]
    if not offered:
        await refuse(websocket, Malformed("the viser client's 'viser-v<version>' "
                                          "subprotocol is missing"))
        return
    nonce, client_future = bridge.expect()
    try:
        upstream = await websockets.connect(bridge.upstream_url(nonce), subprotocols=[
            websockets.Subprotocol(offered[0])], max_size=None, compression=None)
    except (OSError, websockets.InvalidHandshake):
        bridge.forget(nonce)
        await websocket.close(code=1011, reason="the 3D viewer is not available")
        return
    await websocket.accept(subprotocol=upstream.subprotocol)
    sub = (manager.hub.subscribe(session_id, share_id, expires_at)
           if session_id in manager.running else None)
    revoked = share_id is not None and not await asyncio.to_thread(still_shared, db, token or "")
    pumps = [asyncio.create_task(_browser_to_viser(websocket, upstream)),
             asyncio.create_task(_viser_to_browser(upstream, websocket))]
    running = manager.running.get(session_id)
    lost = running is not None and running.state == RecordingState.DEVICE_LOST
    driver = asyncio.create_task(_drive(client_future, hand, sub, lost))
    tasks: list[asyncio.Task[Any]] = [*pumps, driver]
    try:
        if not revoked:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            ended = _reason(driver) if driver.done() else None
            revoked = ended in ("revoked", "expired")
            if ended and not revoked:  # the session ended: keep showing its last pose
                await asyncio.wait(pumps, return_when=asyncio.FIRST_COMPLETED)
        if revoked:
            with contextlib.suppress(RuntimeError, WebSocketDisconnect):
                await websocket.close(code=4401, reason="the share link was revoked or expired")
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        await upstream.close()
        bridge.forget(nonce)
        if sub is not None:
            manager.hub.unsubscribe(sub)
        with contextlib.suppress(RuntimeError, WebSocketDisconnect):
            await websocket.close()


async def _browser_to_viser(websocket: WebSocket, upstream: ClientConnection) -> None:
    with contextlib.suppress(WebSocketDisconnect, RuntimeError, websockets.ConnectionClosed):
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
            data: Any = message.get("bytes")
            await upstream.send(data if data is not None else message.get("text", ""))


async def _viser_to_browser(upstream: ClientConnection, websocket: WebSocket) -> None:
    with contextlib.suppress(WebSocketDisconnect, RuntimeError, websockets.ConnectionClosed):
        async for data in upstream:
            if isinstance(data, bytes):
                await websocket.send_bytes(data)
            else:
                await websocket.send_text(data)


async def _drive(client_future: asyncio.Future[viser.ClientHandle], hand: HandGeometry,
                 sub: Subscriber | None, lost: bool = False) -> str:
    """Build this viewer's scene once viser knows the client, then follow the session's poses
    (newest first when behind, at most every MIN_INTERVAL) and its device state (`lost` at
    the start; then the device_lost / device_resumed events). Returns why the stream ended."""
    client = await client_future
    scene = await asyncio.to_thread(build_scene, client, hand)
    if lost:
        scene.device_lost(True)
    if sub is None:  # not live: the hand stays at rest
        await asyncio.Event().wait()
    assert sub is not None
    while True:
        messages = [await sub.queue.get()]
        while not sub.queue.empty():
            messages.append(sub.queue.get_nowait())
        closing = any(m is CLOSE for m in messages)
        for m in messages:
            if isinstance(m, dict) and m.get("event") in DEVICE_EVENTS:
                scene.device_lost(m["event"] == RecordingState.DEVICE_LOST)
        pose = next((m for m in reversed(messages) if isinstance(m, PoseEvent)), None)
        fingers = {} if pose is None else {
            f.name: a for f in hand.fingers if (a := pose.angles_of(f.name)) is not None}
        if fingers:  # a misfit frame is disturbed on the 3D view too (as on the stream)
            scene.show(fingers, pose is not None and pose.status in (PoseStatus.DISTURBED,
                                                                     PoseStatus.MISFIT))
        if closing:
            return sub.closed_reason or "closed"
        await asyncio.sleep(MIN_INTERVAL)


def _reason(driver: asyncio.Task[str]) -> str:
    """Why the driver ended; a failure is logged, and the viewer keeps its last pose."""
    if driver.cancelled():
        return "cancelled"
    error = driver.exception()
    if error is not None:
        log.error("the 3D viewer's scene failed: %r", error)
        return "failed"
    return driver.result()

