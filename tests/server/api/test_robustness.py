"""Bad requests change nothing; a device drop loses no received frame; a server killed with
SIGKILL keeps what it had committed and shows the session as interrupted."""

from __future__ import annotations

import time
from typing import Any

import pytest
from sqlalchemy import text

from tests.server.flow import database, live_session, new_patient, wait_until
from tests.server.in_process import AnyServer
from tests.server.live_server import LiveServer


def stored_frames(server: AnyServer, session_id: str) -> list[int]:
    engine = database(server)
    with engine.connect() as conn:
        seqs = [r[0] for r in conn.execute(text(
            "SELECT seq FROM raw_frames WHERE recording_id = :id ORDER BY seq"),
            {"id": session_id})]
    engine.dispose()
    return seqs


def test_bad_requests_get_clear_4xx_and_change_nothing(server: AnyServer) -> None:
    with server.client(server.token()) as c:
        patient = new_patient(c, "Bad Input")
        pid = patient["id"]
        before = c.get(f"/api/patients/{pid}").json()
        rig = before["rig"]
        bad_rigs: list[tuple[dict[str, Any], str]] = [
            ({**rig, "fingers": {**rig["fingers"], "index": {
                **rig["fingers"]["index"], "bones_mm": [460.0, 26.0, 18.0]}}},
             "fingers.index.bones_mm[0]"),
            ({**rig, "magnet": {**rig["magnet"], "remanence_T": 12}}, "magnet.remanence_T"),
            ({k: v for k, v in rig.items() if k != "sensors"}, "sensors"),
            ({**rig, "hand": "left"}, "hand"),
            # the readers' own checks (issue 12), with the command line's message
            ({k: v for k, v in rig.items() if k != "magnets_on"}, "missing key 'magnets_on'"),
            ({**rig, "magnet": {**rig["magnet"], "remanence_T": 1000}},
             "key 'magnet.remanence_T' must be between 0 and 2 T"),
        ]
        for bad, field in bad_rigs:
            r = c.put(f"/api/patients/{pid}/rig", json=bad)
            assert r.status_code == 422, r.text
            assert field in r.json()["detail"]
        cases = [
            ("POST", "/api/patients", {"name": ""}, 422, "name"),
            ("POST", "/api/patients", {"name": "x", "hand": "both"}, 422, "hand"),
            ("POST", "/api/sessions", {"patient_id": pid, "device_id": "nope"}, 422, "device_id"),
            ("POST", "/api/sessions", {"patient_id": "missing", "device_id": "sim"}, 404,
             "patient"),
            ("POST", "/api/sessions", {"patient_id": pid}, 422, "device_id"),
            ("POST", "/api/sessions/unknown/stop", None, 404, "session"),
            ("POST", "/api/calibrations", {"kind": "magic", "patient_id": pid,
                                           "device_id": "sim"}, 422, "kind"),
            ("POST", "/api/users", {"username": "a b", "password": "12345678",
                                    "role": "admin"}, 422, "username"),
            ("POST", "/api/users", {"username": "ab", "password": "short",
                                    "role": "admin"}, 422, "password"),
            ("POST", "/api/users", {"username": "ab", "password": "12345678",
                                    "role": "king"}, 422, "role"),
        ]
        for method, path, body, code, word in cases:
            r = c.request(method, path, json=body)
            assert r.status_code == code, (path, body, r.text)
            assert word in r.json()["detail"], r.json()
        after = c.get(f"/api/patients/{pid}").json()
        assert after == before  # same rig version, no calibration added
        versions = c.get(f"/api/patients/{pid}/rigs").json()
        assert [v["version"] for v in versions] == [1]
        # a session on a patient without a rig: 409, and no recording left running
        bare = c.post("/api/patients", json={"name": "No Rig"}).json()
        r = c.post("/api/sessions", json={"patient_id": bare["id"], "device_id": "sim"})
        assert r.status_code == 409 and "rig" in r.json()["detail"]
        assert c.get("/api/devices/sim").json()["in_use_by"] is None
        # a second session on a busy device: 409
        first = c.post("/api/sessions", json={"patient_id": pid, "device_id": "sim"}).json()
        r = c.post("/api/sessions", json={"patient_id": pid, "device_id": "sim"})
        assert r.status_code == 409 and "in use" in r.json()["detail"]
        assert c.post(f"/api/sessions/{first['id']}/stop").status_code == 200
        assert c.post(f"/api/sessions/{first['id']}/stop").status_code == 409


def test_device_drop_and_reconnect_lose_no_received_frame(server: AnyServer) -> None:
    with server.client(server.token()) as c:
        patient = new_patient(c, "Dropped Link")
        session = c.post("/api/sessions", json={"patient_id": patient["id"],
                                                "device_id": "sim"}).json()
        sid = session["id"]
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["frame_count"] > 100)
        assert c.post("/api/devices/sim/simulate", json={"drop_s": 1.0}).status_code == 204
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["state"] == "device_lost",
                   timeout=5, every=0.05)
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["state"] == "running", timeout=10)
        before = c.get(f"/api/sessions/{sid}").json()["frame_count"]
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["frame_count"] > before + 100)
        done = c.post(f"/api/sessions/{sid}/stop").json()
        delivered = c.get("/api/devices/sim").json()["delivered"]
    assert done["device_gaps"] > 50  # frames the glove sent during the drop never arrived
    seqs = stored_frames(server, sid)
    assert len(seqs) == delivered == done["frame_count"]  # every received frame is stored
    assert seqs == list(range(delivered))


@pytest.mark.slow
@pytest.mark.parametrize("fresh_server", ["sqlite", "postgresql"], indirect=True)
def test_sigkill_keeps_committed_frames_and_marks_the_session_interrupted(
        fresh_server: LiveServer) -> None:
    server = fresh_server.start()
    with server.client(server.token()) as c:
        patient = new_patient(c, "Killed Server")
        sid = live_session(c, patient["id"])
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["frame_count"] > 600)
        received = c.get(f"/api/sessions/{sid}").json()["frame_count"]
    server.kill()
    seqs = stored_frames(server, sid)
    rate = 100.0 * 3  # the test server's simulated glove: 100 Hz at three times the speed
    assert len(seqs) >= received - 1.5 * rate  # at most about the last second is lost
    assert seqs == list(range(len(seqs)))
    server.start()
    with server.client(server.token()) as c:
        after = c.get(f"/api/sessions/{sid}").json()
        assert after["state"] == "interrupted"
        assert after["frame_count"] <= len(seqs)
        assert c.post(f"/api/sessions/{sid}/stop").status_code == 409
        r = c.get(f"/api/sessions/{sid}/export", params={"format": "csv"})
        assert r.status_code == 200  # the live poses committed before the kill
        assert len(r.text.strip().splitlines()) > 100
    time.sleep(0.1)
