"""Wizard rejections: a take that cannot calibrate says why and what to do, and stores nothing;
the environment check reports steel near the bracket; live progress while recording."""

from __future__ import annotations

from tests.server.flow import new_patient, take, wait_until
from tests.server.in_process import AnyServer


def test_wizards_reject_bad_takes_with_the_reason(server: AnyServer) -> None:
    with server.client(server.token()) as c:
        patient = new_patient(c, "Wizard Rejections")
        pid = patient["id"]
        r = c.post("/api/calibrations", json={"kind": "iron", "patient_id": pid,
                                              "device_id": "sim"})
        take_id = r.json()["id"]
        progress = wait_until(lambda: c.get(f"/api/calibrations/{take_id}").json()["progress"]
                              if c.get(f"/api/calibrations/{take_id}").json()["progress"]
                              ["frames"] > 50 else None)
        assert set(progress["coverage"]) == {"s0", "s1", "s2", "s3"}
        assert progress["steps"][0]["instruction"].startswith("magnets off")
        early = c.post(f"/api/calibrations/{take_id}/finish")  # far too little of the sphere
        assert early.status_code == 422
        assert "turn the hand" in early.json()["detail"] or "too short" in early.json()["detail"]
        assert c.get(f"/api/patients/{pid}").json()["calibrations"] == []
        # the check needs an iron calibration first
        r = take(c, "check", pid)
        assert r.status_code == 422 and "figure-eight first" in r.json()["detail"]
        assert take(c, "iron", pid).status_code == 200
        # a gesture stopped during the rest phase shows no flexion
        r = c.post("/api/calibrations", json={"kind": "gesture", "patient_id": pid,
                                              "device_id": "sim"})
        gid = r.json()["id"]
        # the rest phase is the glove's first 2 s: poll often, so the take stops inside it
        wait_until(lambda: c.get(f"/api/calibrations/{gid}").json()["progress"]["frames"] > 100,
                   every=0.02)
        r = c.post(f"/api/calibrations/{gid}/finish")  # the fit runs in the background
        assert r.status_code == 202 and r.json()["state"] == "fitting", r.text
        ended = wait_until(lambda: c.get(f"/api/calibrations/{gid}").json()
                           if c.get(f"/api/calibrations/{gid}").json()["state"] != "fitting"
                           else None)
        assert ended["state"] == "rejected" and "no flexion" in ended["message"]
        r = take(c, "gesture", pid)
        assert r.status_code == 200 and r.json()["state"] == "done"
        assert take(c, "check", pid).status_code == 200
        # steel near the bracket
        assert c.post("/api/devices/sim/simulate", json={"disturbance_uT": 30}).status_code == 204
        try:
            r = take(c, "check", pid)
        finally:
            c.post("/api/devices/sim/simulate", json={"disturbance_uT": 0})
        assert r.status_code == 422
        assert "steel" in r.json()["detail"] and "sensor" in r.json()["detail"]
        # a phone near the bracket: noisy readings
        assert c.post("/api/devices/sim/simulate", json={"interference_uT": 3}).status_code == 204
        try:
            r = take(c, "check", pid)
        finally:
            c.post("/api/devices/sim/simulate", json={"interference_uT": 0})
        assert r.status_code == 422 and "noisy" in r.json()["detail"], r.text
        kinds = [cal["kind"] for cal in c.get(f"/api/patients/{pid}").json()["calibrations"]]
        assert kinds.count("iron") == 1 and kinds.count("fit") == 1
        # cancel leaves nothing behind
        r = c.post("/api/calibrations", json={"kind": "glide", "patient_id": pid,
                                              "device_id": "sim"})
        cancelled = c.post(f"/api/calibrations/{r.json()['id']}/cancel").json()
        assert cancelled["state"] == "cancelled"
        assert c.get("/api/devices/sim").json()["in_use_by"] is None
