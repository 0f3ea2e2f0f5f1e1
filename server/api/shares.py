"""Share links: revoke one (its open viewers are disconnected at once), and the viewer page
(live plots, the 3D hand, ROM so far and marks; no controls)."""

from __future__ import annotations

import asyncio
import html

from fastapi import APIRouter, status
from fastapi.responses import HTMLResponse

from server.api.deps import DatabaseDep, DbDep, ManagerDep, UserDep
from server.audit import audit
from server.errors import Unauthorized
from server.services.access import SHARE_GONE, active_share
from server.services.sessions import revoke_share

router = APIRouter(tags=["shares"])


@router.delete("/api/shares/{share_id}", status_code=status.HTTP_204_NO_CONTENT)
async def revoke(share_id: str, database: DatabaseDep, user: UserDep,
                 manager: ManagerDep) -> None:
    """Revoked in the database first, then its open viewers are closed (on the event loop,
    where the hub lives)."""
    await asyncio.to_thread(revoke_share, database, user, share_id)
    manager.hub.close("revoked", share_id=share_id)


VIEW_PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>MagHand — shared session</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="/favicon.svg" type="image/svg+xml"><link rel="stylesheet" href="/css/style.css"></head>
<body><header class="top"><strong class="brand">MagHand</strong></header>
<main id="share" data-token="{token}" data-session="{session}">
<h1>Shared session (read-only) <span id="state">connecting…</span></h1>
<div class="row"><section class="card"><h2>Joint angles (°)</h2><div id="plots" class="row"></div></section>
<section class="card"><h2>3D hand</h2><div class="viewer-slot"><iframe class="viewer"
 title="3D hand" allow="fullscreen" src="/viewer/{session}/?token={token}"></iframe></div></section></div>
<section class="card"><h2>Range of motion so far</h2><div id="rom"></div></section>
<section class="card"><h2>Marked events</h2><ul id="marks"></ul></section>
</main><script type="module" src="/js/share.js"></script></body></html>
"""


@router.get("/view/{token}", response_class=HTMLResponse, include_in_schema=False)
def view(token: str, db: DbDep) -> HTMLResponse:
    share = active_share(db, token)
    if share is None:
        raise Unauthorized(SHARE_GONE)
    audit(db, f"share:{share.id}", "view", f"session:{share.recording_id}")
    return HTMLResponse(VIEW_PAGE.format(token=html.escape(token),
                                         session=html.escape(share.recording_id)))
