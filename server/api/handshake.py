"""The handshake of the WebSockets (the live stream, the 3D view): the caller's token, and a
refusal with an HTTP status and a JSON detail."""

from __future__ import annotations

from fastapi import WebSocket

from server.api.errors import error_response
from server.errors import DomainError


def websocket_token(websocket: WebSocket, token: str | None) -> str | None:
    """`?token=` (browsers cannot set headers on a WebSocket), else a Bearer header."""
    header = websocket.headers.get("authorization", "")
    return token or (header[7:] if header.lower().startswith("bearer ") else None)


async def refuse(websocket: WebSocket, exc: DomainError) -> None:
    """Refuse the handshake with the error's HTTP status and `{"detail": message}`."""
    denial = error_response(exc)
    try:
        await websocket.send_denial_response(denial)
    except RuntimeError:  # a server without the denial extension: a close code instead
        await websocket.close(code=4000 + denial.status_code, reason=exc.message[:120])
