"""Two sessions live at once (the simulated glove and a BLE glove over the fake radio), for
two patients with different hands: each 3D viewer builds its own session's hand and moves
only with its own session's poses."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tests.server.devices import fake_radio
from tests.server.flow import new_patient, wait_until
from tests.server.live_server import LiveServer
from tests.server.viewer.client import JOINTS, collect, open_viewer

pytestmark = pytest.mark.slow  # a real server: the 3D view's proxy needs a socket

BLE = "ble-aabbcc000001"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    live = LiveServer(tmp_path_factory.mktemp("two") / "d", None,
                      ble_backend=fake_radio.SPEC).start()
    yield live
    live.stop()


def test_each_viewer_shows_its_own_session(server: LiveServer, tmp_path: Path) -> None:
    admin = server.token()
    with server.client(admin) as c:
        assert c.post("/api/devices/scan", json={"timeout_s": 1}).status_code == 200
        assert c.post("/api/devices", json={"address": "AA:BB:CC:00:00:01"}).status_code == 201
        assert c.post(f"/api/devices/{BLE}/check", json={"seconds": 0.5}).status_code == 200
        short, long = new_patient(c, "Short Index"), new_patient(c, "Long Index")
        rig = c.get(f"/api/patients/{long['id']}").json()["rig"]
        rig["fingers"]["index"]["bones_mm"][0] += 12.0
        assert c.put(f"/api/patients/{long['id']}/rig", json=rig).status_code == 200
        bones = {p["id"]: c.get(f"/api/patients/{p['id']}").json()["rig"]["fingers"]["index"]
                 ["bones_mm"][0] for p in (short, long)}
        a = c.post("/api/sessions", json={"patient_id": short["id"], "device_id": "sim"})
        b = c.post("/api/sessions", json={"patient_id": long["id"], "device_id": BLE})
        assert a.status_code == 201 and b.status_code == 201, (a.text, b.text)
        sessions = {short["id"]: a.json()["id"], long["id"]: b.json()["id"]}
        for sid in sessions.values():
            wait_until(lambda sid=sid: c.get(f"/api/sessions/{sid}").json()["live_poses"] > 5)
        try:
            seen = {}
            viewers = {pid: open_viewer(server, sid, admin) for pid, sid in sessions.items()}
            for pid, ws in viewers.items():
                seen[pid] = collect(ws, 2.0)
            for ws in viewers.values():
                ws.close()
        finally:
            for sid in sessions.values():
                c.post(f"/api/sessions/{sid}/stop")
    for pid, messages in seen.items():
        bone = [m for m in messages if m.get("name") == "/hand/index/mcp/bone"]
        assert bone, f"no index bone in the scene of patient {pid}"
        height = bone[0]["props"]["height"]
        assert height == pytest.approx(bones[pid] / 1000.0), (pid, height)  # its own rig
        turns = [m for m in messages
                 if m["type"] == "SetOrientationMessage" and m["name"] == JOINTS[0]]
        assert len(turns) >= 5, f"patient {pid}'s hand did not follow its session"
    # the two hands move differently: each follows its own glove
    last = {pid: np.array([m["wxyz"] for m in messages if m["type"] == "SetOrientationMessage"
                           and m["name"] == JOINTS[0]][-1]) for pid, messages in seen.items()}
    assert not np.allclose(last[short["id"]], last[long["id"]], atol=1e-3)
