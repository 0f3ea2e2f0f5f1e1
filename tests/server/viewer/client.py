"""A viser client in Python for the tests: open the authenticated proxy, send the camera
message a browser sends first, and decode viser's server→client frames."""

from __future__ import annotations

import time
from typing import Any

import msgspec
import viser
import zstandard
from viser._messages import ViewerCameraMessage
from websockets.sync.client import ClientConnection, connect

from tests.server.live_server import LiveServer

PROTOCOL = f"viser-v{viser.__version__}"
JOINTS = ("/hand/index/mcp", "/hand/index/mcp/pip", "/hand/index/mcp/pip/dip")


def decode(frame: bytes) -> list[dict[str, Any]]:
    """viser's server→client frame: 8-byte raw size, 8-byte compressed size, zstd msgpack."""
    size = int.from_bytes(frame[:8], "little")
    compressed = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16:16 + compressed],
                                                    max_output_size=size)
    messages: list[dict[str, Any]] = msgspec.msgpack.decode(inner)["messages"]
    return messages


def camera_message() -> bytes:
    """What a browser sends first; viser creates the client (and our scene) on it."""
    msg = ViewerCameraMessage(wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.0, 0.0, 1.0), fov=1.0,
                              near=0.01, far=100.0, image_height=480, image_width=640,
                              look_at=(0.0, 0.0, 0.0), up_direction=(0.0, 0.0, 1.0))
    return bytes(msgspec.msgpack.encode(msg.as_serializable_dict()))


def open_viewer(server: LiveServer, session_id: str, token: str) -> ClientConnection:
    url = server.ws_url(f"/viewer/{session_id}/ws" + (f"?token={token}" if token else ""))
    ws = connect(url, subprotocols=[PROTOCOL], max_size=None)  # type: ignore[list-item]
    ws.send(camera_message())
    return ws




def collect(ws: ClientConnection, seconds: float) -> list[dict[str, Any]]:
    """Every viser message the viewer gets within `seconds`."""
    out: list[dict[str, Any]] = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            frame = ws.recv(timeout=max(0.05, deadline - time.monotonic()))
        except TimeoutError:
            break
        if isinstance(frame, bytes):
            out.extend(decode(frame))
    return out
