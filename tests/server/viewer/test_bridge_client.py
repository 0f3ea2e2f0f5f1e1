"""The bridge sees a 3D client connecting: viser's connect callback finds the proxy's one-time
nonce in the connection's request (a viser without the connection table the bridge reads
would leave every viewer without its hand, silently)."""

from __future__ import annotations

import asyncio
import logging

import pytest
import viser
import websockets

from server.viewer.bridge import ViewerBridge
from tests.server.viewer.client import PROTOCOL, camera_message

SECONDS = 10.0


async def _connect(url: str) -> websockets.ClientConnection:
    ws = await websockets.connect(url, subprotocols=[websockets.Subprotocol(PROTOCOL)],
                                  max_size=None, compression=None)
    await ws.send(camera_message())  # viser creates the client on the first camera message
    return ws


def test_a_client_through_the_proxy_url_reaches_its_waiter() -> None:
    bridge = ViewerBridge()
    bridge.start()

    async def run() -> viser.ClientHandle:
        nonce, future = bridge.expect()
        ws = await _connect(bridge.upstream_url(nonce))
        try:
            return await asyncio.wait_for(future, SECONDS)
        finally:
            await ws.close()
    try:
        client = asyncio.run(run())
    finally:
        bridge.stop()
    assert isinstance(client, viser.ClientHandle)


def test_a_client_without_a_nonce_is_ignored(caplog: pytest.LogCaptureFixture) -> None:
    bridge = ViewerBridge()
    bridge.start()

    async def run() -> bool:
        nonce, future = bridge.expect()
        ws = await _connect(f"ws://127.0.0.1:{bridge.port}/")
        try:
            for _ in range(int(SECONDS / 0.05)):
                if any("did not come through the proxy" in r.message for r in caplog.records):
                    break
                await asyncio.sleep(0.05)
            return future.done()
        finally:
            await ws.close()
            bridge.forget(nonce)
    with caplog.at_level(logging.WARNING, logger="maghand.viewer"):
        try:
            settled = asyncio.run(run())
        finally:
            bridge.stop()
    assert not settled
    assert any("did not come through the proxy" in r.message for r in caplog.records)
