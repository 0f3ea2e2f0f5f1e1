"""BLE gloves from the server (docs/ble.md), against a real server whose bleak talks to a fake
radio (tests/server/devices/fake_radio.py: a v1 glove at 100 Hz, -48 dBm, and an RFduino one at
50 Hz, -71 dBm): scan, add, check (data rate, lost frames, signal), a live session on an added
glove, the rules (roles, busy devices, bad input), and a server without Bluetooth."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from bleak import BleakScanner

from server.devices.scan import NO_ADAPTER, NO_SERVICE
from tests.server.devices.fake_radio import LEGACY, SPEC, V1
from tests.server.flow import new_patient, wait_until
from tests.server.live_server import LiveServer

BACKEND = SPEC
V1_ID, LEGACY_ID = "ble-aabbcc000001", "ble-aabbcc000002"


@pytest.fixture(scope="module")
def radio(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """A server on the fake radio, with an admin's and a viewer's token."""
    server = LiveServer(tmp_path_factory.mktemp("radio"), None, ble_backend=BACKEND).start()
    admin = server.token()
    with server.client(admin) as c:
        r = c.post("/api/users", json={"username": "vic", "password": "password-vic",
                                       "role": "viewer"})
        assert r.status_code == 201, r.text
    yield {"server": server, "admin": admin, "viewer": server.token("vic", "password-vic")}
    server.stop()


@pytest.fixture(scope="module")
def gloves(radio: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Both fake gloves added (after a scan, so their names and signals are known)."""
    out = {}
    with radio["server"].client(radio["admin"]) as c:
        assert c.post("/api/devices/scan", json={"timeout_s": 0.5}).status_code == 200
        for bracket, legacy in ((V1, False), (LEGACY, True)):
            r = c.post("/api/devices", json={"address": bracket.address, "legacy": legacy})
            assert r.status_code == 201, r.text
            out[r.json()["id"]] = r.json()
    return out


def admin(radio: dict[str, Any]) -> httpx.Client:
    return radio["server"].client(radio["admin"])  # type: ignore[no-any-return]


def test_scan_hears_both_gloves_strongest_first(radio: dict[str, Any]) -> None:
    with admin(radio) as c:
        known = {d["id"] for d in c.get("/api/devices").json()}
        r = c.post("/api/devices/scan", json={"timeout_s": 0.5})
        assert r.status_code == 200, r.text
        found = r.json()["found"]
    assert [f["address"] for f in found] == [V1.address, LEGACY.address]  # -48 before -71 dBm
    v1, legacy = found
    assert (v1["name"], v1["rssi_dbm"], v1["legacy"]) == ("MagHand-A", -48, False)
    assert (legacy["name"], legacy["rssi_dbm"], legacy["legacy"]) == ("RFduino", -71, True)
    assert v1["device_id"] == (V1_ID if V1_ID in known else None)


def test_scans_take_turns(radio: dict[str, Any]) -> None:
    """Two scans at once: the second waits for the first, so together they take twice as long."""
    results: list[float] = []

    def one() -> None:
        with admin(radio) as c:
            r = c.post("/api/devices/scan", json={"timeout_s": 1.0})
            assert r.status_code == 200 and len(r.json()["found"]) == 2, r.text
            results.append(r.elapsed.total_seconds())

    threads = [threading.Thread(target=one) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(results) == 2 and max(results) >= 1.9  # one of them waited a full scan


def test_added_gloves_are_listed_and_named_by_the_scan(radio: dict[str, Any],
                                                       gloves: dict[str, dict[str, Any]]) -> None:
    v1 = gloves[V1_ID]
    assert (v1["kind"], v1["name"], v1["address"], v1["signal_dbm"]) == (
        "ble", "MagHand-A", V1.address, -48)
    assert v1["status"] == "disconnected" and v1["in_use_by"] is None and v1["rate_hz"] is None
    with admin(radio) as c:
        listed = {d["id"]: d for d in c.get("/api/devices").json()}
        assert listed[V1_ID]["kind"] == "ble" and listed[LEGACY_ID]["name"] == "RFduino"
        assert listed["sim"]["address"] is None and listed["sim"]["signal_dbm"] is None
        found = c.post("/api/devices/scan", json={"timeout_s": 0.5}).json()["found"]
        assert {f["address"]: f["device_id"] for f in found} == {V1.address: V1_ID,
                                                                LEGACY.address: LEGACY_ID}
        r = c.post("/api/devices", json={"address": V1.address.lower()})
        assert r.status_code == 409 and V1_ID in r.json()["detail"]


def test_addresses_are_validated(radio: dict[str, Any]) -> None:
    with admin(radio) as c:
        for bad in ("AA:BB:CC", "GG:BB:CC:00:00:01", "AA-BB-CC-00-00-01", ""):
            r = c.post("/api/devices", json={"address": bad})
            assert r.status_code == 422, (bad, r.text)
            assert "address" in r.json()["detail"] and "six hex pairs" in r.json()["detail"]
        uuid = "1b2c3d4e-0000-4000-8000-00000000abcd"  # macOS names peripherals by UUID
        r = c.post("/api/devices", json={"address": uuid, "name": "Mac glove"})
        assert r.status_code == 201, r.text
        assert r.json()["id"] == f"ble-{uuid}" and r.json()["address"] == uuid.upper()


def test_check_ble_gloves_rate_and_signal(radio: dict[str, Any],
                                          gloves: dict[str, dict[str, Any]]) -> None:
    with admin(radio) as c:
        r = c.post(f"/api/devices/{V1_ID}/check", json={"seconds": 2})
        assert r.status_code == 200, r.text
        check = r.json()
        assert check["device_id"] == V1_ID and check["frames"] > 0 and check["lost"] == 0
        assert check["rate_hz"] == pytest.approx(V1.rate_hz, rel=0.15)
        assert check["signal_dbm"] == -48 and check["sensor_ids"] == ["s0", "s1", "s2", "s3"]
        assert check["status"] == "connected" and check["message"] is None
        after = c.get(f"/api/devices/{V1_ID}").json()
        assert after["rate_hz"] == check["rate_hz"] and after["status"] == "disconnected"
        r = c.post(f"/api/devices/{LEGACY_ID}/check", json={"seconds": 1})
        assert r.status_code == 200, r.text
        assert r.json()["frames"] > 0 and r.json()["signal_dbm"] == -71
        assert r.json()["rate_hz"] == pytest.approx(LEGACY.rate_hz, rel=0.15)


def test_check_simulated_glove(radio: dict[str, Any]) -> None:
    with admin(radio) as c:
        r = c.post("/api/devices/sim/check")  # no body: 2 s
        assert r.status_code == 200, r.text
        check = r.json()
        assert check["frames"] > 0 and check["rate_hz"] > 0 and check["signal_dbm"] is None
        assert c.get("/api/devices/sim").json()["rate_hz"] == check["rate_hz"]
        assert c.post("/api/devices/nope/check").status_code == 404
        r = c.post("/api/devices/sim/check", json={"seconds": 60})
        assert r.status_code == 422 and "seconds" in r.json()["detail"]


def test_live_session_on_an_added_ble_glove(radio: dict[str, Any],
                                            gloves: dict[str, dict[str, Any]]) -> None:
    with admin(radio) as c:
        patient = new_patient(c, "Bea Bluetooth")
        assert c.post(f"/api/devices/{V1_ID}/check", json={"seconds": 0.5}).status_code == 200
        r = c.post("/api/sessions", json={"patient_id": patient["id"], "device_id": V1_ID})
        assert r.status_code == 201, r.text
        session_id = r.json()["id"]
        try:
            wait_until(lambda: c.get(f"/api/sessions/{session_id}").json()["frame_count"] > 50,
                       timeout=30)
            device = wait_until(lambda: (d := c.get(f"/api/devices/{V1_ID}").json())["rate_hz"]
                                and d, timeout=10)
            assert device["in_use_by"] == session_id and device["status"] == "connected"
            assert device["rate_hz"] > 0
            r = c.post(f"/api/devices/{V1_ID}/check", json={"seconds": 0.5})
            assert r.status_code == 409 and session_id in r.json()["detail"]
        finally:
            stopped = c.post(f"/api/sessions/{session_id}/stop")
        assert stopped.status_code == 200 and stopped.json()["frame_count"] > 50
        assert c.get(f"/api/devices/{V1_ID}").json()["in_use_by"] is None


def test_a_viewer_may_not_scan_add_or_check(radio: dict[str, Any]) -> None:
    with radio["server"].client(radio["viewer"]) as c:
        for path, body in (("/api/devices/scan", {"timeout_s": 0.5}),
                           ("/api/devices", {"address": "AA:BB:CC:00:00:09"}),
                           ("/api/devices/sim/check", {"seconds": 0.5})):
            r = c.post(path, json=body)
            assert r.status_code == 403, (path, r.text)
            assert "viewer" in r.json()["detail"]
        assert c.get("/api/devices").status_code == 200  # reading is allowed


def bluetooth_reachable() -> bool:
    """Whether bleak can reach a Bluetooth stack on this machine (it cannot on the CI box)."""
    async def probe() -> None:
        await BleakScanner.discover(0.1)
    try:
        asyncio.run(asyncio.wait_for(probe(), 10))
    except Exception:
        return False
    return True


def test_without_bluetooth_scan_and_connect_answer_503(tmp_path: Path) -> None:
    if bluetooth_reachable():
        pytest.skip("this machine has a Bluetooth stack: the 503 cannot be shown here")
    server = LiveServer(tmp_path / "plain", None).start()
    try:
        with server.client(server.token()) as c:
            r = c.post("/api/devices/scan", json={"timeout_s": 0.5})
            assert r.status_code == 503, r.text
            detail = r.json()["detail"]  # in words, not a Python exception (issue 33)
            assert detail in (NO_SERVICE, NO_ADAPTER) \
                or detail.startswith("Bluetooth is not available on this server"), detail
            assert "Error" not in detail and "Errno" not in detail, detail
            r = c.post("/api/devices", json={"address": V1.address})
            assert r.status_code == 201 and r.json()["signal_dbm"] is None
            r = c.post(f"/api/devices/{V1_ID}/check", json={"seconds": 0.5})
            assert r.status_code == 503 and "could not connect" in r.json()["detail"]
            assert c.get(f"/api/devices/{V1_ID}").json()["status"] == "disconnected"
    finally:
        server.stop()


def test_a_bad_backend_stops_the_start(tmp_path: Path) -> None:
    server = LiveServer(tmp_path / "bad", None, ble_backend="tests.server.devices.nowhere:radio")
    with pytest.raises(RuntimeError, match="MAGHAND_BLE_BACKEND"):
        server.start()
    server.stop()
