"""The 3D viewer through the real server: the client page, a refused proxy for the wrong or no
token, and for a right one viser's own messages (decoded with zstandard + msgpack) building the
session's hand and moving the index while the simulated glove moves it."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus

from tests.server.flow import new_patient, wait_until
from tests.server.live_server import LiveServer
from tests.server.viewer.client import JOINTS, PROTOCOL, decode, open_viewer


@pytest.fixture(scope="module")
def server(live_server: LiveServer) -> LiveServer:
    """The 3D view's proxy is a WebSocket relay to viser's own port: a real server."""
    return live_server


@pytest.fixture(scope="module")
def world(server: LiveServer) -> dict[str, Any]:
    """Session A (stopped, shared), session B (running), a revoked share of B."""
    admin = server.token()
    with server.client(admin) as c:
        patient = new_patient(c)
        first = c.post("/api/sessions", json={"patient_id": patient["id"], "device_id": "sim"})
        assert first.status_code == 201, first.text
        a = first.json()["id"]
        share_a = c.post(f"/api/sessions/{a}/share", json={"expires_in_minutes": 30}).json()
        assert c.post(f"/api/sessions/{a}/stop").status_code == 200
        second = c.post("/api/sessions", json={"patient_id": patient["id"], "device_id": "sim"})
        assert second.status_code == 201, second.text
        b = second.json()["id"]
        revoked = c.post(f"/api/sessions/{b}/share", json={"expires_in_minutes": 30}).json()
        assert c.delete(f"/api/shares/{revoked['id']}").status_code == 204
        wait_until(lambda: c.get(f"/api/sessions/{b}").json()["live_poses"] > 5)
    return {"admin": admin, "a": a, "b": b, "share_a": share_a["token"],
            "revoked": revoked["token"]}


def test_page_is_viser_client_pointed_at_the_proxy(server: LiveServer,
                                                   world: dict[str, Any]) -> None:
    with server.client() as c:
        r = c.get(f"/viewer/{world['b']}/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert "'websocket'" in r.text and "ws?token=" in r.text  # our redirect of the socket
    assert len(r.text) > 100_000 and "<script" in r.text  # viser's single-file build


@pytest.mark.parametrize("who, code", [("nobody", 401), ("share_a", 404), ("revoked", 401),
                                       ("garbage", 401)])
def test_proxy_refuses_without_the_right_to_the_session(
        server: LiveServer, world: dict[str, Any], who: str, code: int) -> None:
    token = {"nobody": "", "garbage": "not-a-token"}[who] if who in ("nobody", "garbage") \
        else world[who]
    with pytest.raises(InvalidStatus) as refused:
        open_viewer(server, world["b"], token).close()
    assert refused.value.response.status_code == code


def test_viewer_sees_its_session_hand_move(server: LiveServer, world: dict[str, Any]) -> None:
    with open_viewer(server, world["b"], world["admin"]) as ws:
        assert ws.subprotocol == PROTOCOL
        created: dict[str, dict[str, Any]] = {}
        pip_wxyz: list[tuple[float, ...]] = []
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and len(set(pip_wxyz)) < 3:
            frame = ws.recv(timeout=10)
            assert isinstance(frame, bytes)
            for m in decode(frame):
                if "name" in m and m["type"] != "SetOrientationMessage":
                    created.setdefault(m["name"], m)
                elif m["type"] == "SetOrientationMessage" and m["name"] == (
                        "/hand/index/mcp/pip"):
                    pip_wxyz.append(tuple(m["wxyz"]))
    assert created["/hand/index/mcp"]["type"] == "FrameMessage"
    assert created["/hand/palm"]["type"] == "BoxMessage"
    assert "/hand/index/mcp/pip/dip/magnet" in created  # the rig puts a magnet on the index
    assert {"/bracket/s0", "/hand/thumb/mcp"} <= set(created)
    assert len(set(pip_wxyz)) >= 3, pip_wxyz  # the simulated index flexes
    q = np.array(pip_wxyz)  # PIP: a pure flexion about the finger's y, within 0..110°
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(q[:, [1, 3]], 0.0, atol=1e-9)
    theta = np.degrees(2 * np.arctan2(q[:, 2], q[:, 0]))
    assert np.all((theta > -1.0) & (theta < 111.0)), theta


def test_two_viewers_each_get_their_own_scene(server: LiveServer,
                                              world: dict[str, Any]) -> None:
    """The stopped session's share opens its own (still) hand while B's viewer moves."""
    with open_viewer(server, world["a"], world["share_a"]) as ws:
        names: set[str] = set()
        moved: list[dict[str, Any]] = []
        pip = "/hand/index/mcp/pip"  # a node the scene creates
        # watch for 2 s once the scene has come (a slow machine may take a while to send it)
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline:
            try:
                frame = ws.recv(timeout=1)
            except TimeoutError:
                continue
            assert isinstance(frame, bytes)
            for m in decode(frame):
                name = str(m.get("name", ""))
                if name == pip:
                    deadline = min(deadline, time.monotonic() + 2)
                names.add(name)
                if m["type"] == "SetOrientationMessage" and m["name"] in JOINTS:
                    moved.append(m)  # (creation sets non-identity ones, e.g. the thumb's)
    assert pip in names
    assert not moved, moved[:3]  # not live: nothing drives it


def test_revoking_the_share_closes_its_viewer(server: LiveServer, world: dict[str, Any]) -> None:
    with server.client(world["admin"]) as c:
        share = c.post(f"/api/sessions/{world['b']}/share",
                       json={"expires_in_minutes": 30}).json()
    with open_viewer(server, world["b"], share["token"]) as ws:
        assert isinstance(ws.recv(timeout=10), bytes)  # it works until revoked
        with server.client(world["admin"]) as c:
            assert c.delete(f"/api/shares/{share['id']}").status_code == 204
        with pytest.raises(ConnectionClosed) as closed:
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                ws.recv(timeout=10)
    assert closed.value.rcvd is not None and closed.value.rcvd.code == 4401
