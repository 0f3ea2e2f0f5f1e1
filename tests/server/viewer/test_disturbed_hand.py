"""The 3D hand shows a disturbed pose: through a real viser client, the palm turns the
disturbance colour and the warning label shows while the poses are disturbed, and both go back
when they are not."""

from __future__ import annotations

import asyncio
from typing import Any

import numpy as np
import websockets

from estimator.rig import default_rig
from server.viewer.bridge import DISTURBED, SKIN, ViewerBridge, build_scene
from server.viewer.hand import hand_geometry
from tests.server.viewer.client import PROTOCOL, camera_message, decode

LABEL = "/hand/disturbance"


async def _messages(ws: websockets.ClientConnection, quiet_s: float = 0.5
                    ) -> list[dict[str, Any]]:
    """What viser sends until it has been quiet for quiet_s."""
    out: list[dict[str, Any]] = []
    while True:
        try:
            frame = await asyncio.wait_for(ws.recv(), quiet_s)
        except TimeoutError:
            return out
        if isinstance(frame, bytes):
            out.extend(decode(frame))


def _state(messages: list[dict[str, Any]]) -> tuple[list[int] | None, bool | None]:
    """The palm's last colour and the label's last visibility among the messages."""
    colour, visible = None, None
    for m in messages:
        if m.get("name") == "/hand/palm" and m["type"] == "BoxMessage":
            colour = m["props"]["color"]
        elif m.get("name") == "/hand/palm" and m["type"] == "SceneNodeUpdateMessage":
            colour = m["updates"].get("color", colour)
        elif m.get("name") == LABEL and m["type"] == "SetSceneNodeVisibilityMessage":
            visible = m["visible"]
    return colour, visible


def test_the_hand_shows_a_disturbance_while_it_lasts() -> None:
    bridge = ViewerBridge()
    bridge.start()
    pose = {"index": np.array([30.0, 20.0, 13.3, 0.0])}

    async def run() -> list[tuple[list[int] | None, bool | None]]:
        nonce, future = bridge.expect()
        ws = await websockets.connect(bridge.upstream_url(nonce),
                                      subprotocols=[websockets.Subprotocol(PROTOCOL)],
                                      max_size=None, compression=None)
        try:
            await ws.send(camera_message())
            client = await asyncio.wait_for(future, 10)
            scene = await asyncio.to_thread(build_scene, client, hand_geometry(default_rig()))
            seen = [_state(await _messages(ws))]
            for disturbed in (True, True, False):
                scene.show(pose, disturbed)
                seen.append(_state(await _messages(ws)))
            return seen
        finally:
            await ws.close()
    try:
        built, on, again, off = asyncio.run(run())
    finally:
        bridge.stop()
    assert built == (list(SKIN), False)  # the label is there, hidden
    assert on == (list(DISTURBED), True)
    assert again == (None, None)  # nothing sent while it stays
    assert off == (list(SKIN), False)
