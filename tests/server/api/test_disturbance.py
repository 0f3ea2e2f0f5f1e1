"""Steel brought near the simulated glove mid-session: every viewer is told within 0.5 s of
session time (`{"event": "disturbance", "state": "start"}`), the poses meanwhile are
`disturbed`, the end is told after the steel is taken away, the stored live poses say the
same; the final estimate marks it and the report states it; a normal session of the same
length raises none, and one without calibrations warns of a misfit. The steel's arrival and
removal are read from the stored raw frames (the glove's own clock): the readings jump at
every sensor."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from sqlalchemy import select
from sqlalchemy.orm import Session

from estimator.disturbance import SMOOTHER_REACH_S
from server.storage import models
from server.storage.frames import load_poses, load_recording
from tests.server.flow import (
    Viewer,
    calibrated_patient,
    database,
    live_session,
    new_patient,
    wait_until,
)
from tests.server.in_process import AnyServer

#: in process the glove runs five times real time at 50 frames a second: the live estimate
#: keeps up with 250 frames a second, so the detector sees (nearly) every frame
IN_PROCESS_GLOVE = {"sim_speed": 5, "sim_rate_hz": 50}
STEEL_UT = 100.0
#: the least jump (µT) at every sensor between two frames that is steel, not the fingers
JUMP_UT = 15.0


@pytest.fixture(scope="module")
def patient(server: AnyServer) -> dict[str, Any]:
    """A patient calibrated through the wizards (figure-eight, fitting gesture)."""
    with server.client(server.token()) as c:
        return calibrated_patient(c)


def run(server: AnyServer, patient: dict[str, Any], steel: bool) -> dict[str, Any]:
    """A session of about 7 s of glove time; with steel near from about 2.5 s to 4.5 s."""
    token = server.token()
    with server.client(token) as c:
        sid = live_session(c, patient["id"])
        viewer = Viewer(server, sid, token)
        wait_until(lambda: viewer.last_t() > 2.5, timeout=60, every=0.02)
        if steel:
            r = c.post("/api/devices/sim/simulate", json={"disturbance_uT": STEEL_UT})
            assert r.status_code == 204, r.text
            near = viewer.last_t()
            wait_until(lambda: viewer.last_t() > near + 2.0, timeout=60, every=0.02)
            assert c.post("/api/devices/sim/simulate",
                          json={"disturbance_uT": 0}).status_code == 204
        wait_until(lambda: viewer.last_t() > 7.0, timeout=60, every=0.02)
        assert c.post(f"/api/sessions/{sid}/stop").status_code == 200
        viewer.join()
    engine = database(server)
    with Session(engine) as s:
        rec = s.get(models.Recording, sid)
        assert rec is not None
        raw = load_recording(s, rec)
        live = s.scalars(select(models.Estimate).where(models.Estimate.recording_id == sid,
                                                       models.Estimate.kind == "live")).one()
        stored = load_poses(s, live)
    engine.dispose()
    jump = np.linalg.norm(np.diff(raw.raw, axis=0), axis=2).min(axis=1)  # the least sensor's
    edges = raw.t[1:][jump > JUMP_UT]
    return {"viewer": viewer, "edges": edges, "stored": stored, "id": sid}


@pytest.fixture(scope="module")
def steel(server: AnyServer, patient: dict[str, Any]) -> dict[str, Any]:
    """The session with steel near for about 2 s, stopped."""
    return run(server, patient, steel=True)


def test_viewers_are_told_of_steel_within_half_a_second(steel: dict[str, Any]) -> None:
    done = steel
    viewer, edges = done["viewer"], done["edges"]
    assert len(edges) == 2, f"the steel's arrival and removal, not {edges}"
    arrived, removed = edges
    starts = [e for e in viewer.events("disturbance") if e["state"] == "start"]
    ends = [e for e in viewer.events("disturbance") if e["state"] == "end"]
    assert len(starts) == 1 and len(ends) == 1, viewer.events("disturbance")
    start, end = starts[0], ends[0]
    assert arrived - 1e-3 <= start["t"] <= arrived + 0.5  # t travels rounded to 0.1 ms
    assert removed < end["t"] <= removed + 1.0
    assert end["duration_s"] == pytest.approx(end["t"] - start["t"], abs=1e-3)
    # the poses the viewer got meanwhile are disturbed, and none outside
    poses = [m for m in viewer.messages if "seq" in m]
    inside = [p["status"] for p in poses if start["t"] <= p["t"] < end["t"]]
    assert inside and set(inside) == {"disturbed"}
    outside = [p["status"] for p in poses if p["t"] < arrived - 1e-3 or p["t"] >= end["t"]]
    assert outside and "disturbed" not in outside
    # the event came after the pose that started the disturbance, before the session ended
    order = [m.get("event", "pose") for m in viewer.messages]
    assert order.index("disturbance") < order.index("stopped")
    # the stored live poses say the same
    stored = done["stored"]
    t, status = stored.poses.t, np.array(stored.status)
    assert np.all(status[(t >= arrived + 0.5) & (t < removed)] == "disturbed")
    assert not np.any(status[(t < arrived - 1e-3) | (t >= removed + 1.0)] == "disturbed")


def test_the_final_estimate_and_the_report_leave_the_steel_out(server: AnyServer,
                                                               steel: dict[str, Any]) -> None:
    """The offline re-estimate after stop marks the same stretch; the report states it."""
    arrived, removed = steel["edges"]
    with server.client(server.token()) as c:
        wait_until(lambda: c.get(f"/api/sessions/{steel['id']}").json()["poses"] == "final",
                   timeout=60, every=0.1)
        r = c.get(f"/api/sessions/{steel['id']}/report")
    assert r.status_code == 200, r.text
    gone = r.json()["left_out"]
    disturbed = [i for i in gone["intervals"] if i["kind"] == "disturbed"]
    assert len(disturbed) == 1, gone
    # the smoother runs both ways: the steel pulls the poses of the frames around it too, and
    # the final estimate leaves out SMOOTHER_REACH_S more on both sides
    assert arrived - SMOOTHER_REACH_S - 0.25 <= disturbed[0]["start"] <= arrived + 0.5
    assert removed <= disturbed[0]["end"] <= removed + SMOOTHER_REACH_S + 1.0
    assert "magnetic disturbance" in gone["text"]


def test_a_normal_session_raises_no_disturbance(server: AnyServer,
                                                patient: dict[str, Any]) -> None:
    done = run(server, patient, steel=False)
    viewer, stored = done["viewer"], done["stored"]
    assert len(done["edges"]) == 0
    assert viewer.events("disturbance") == [] and viewer.events("misfit") == []
    assert "disturbed" not in stored.status and len(stored.status) > 200
    assert viewer.events("stopped")


def test_a_session_without_its_calibrations_warns_of_a_misfit(server: AnyServer) -> None:
    """No iron calibration and no fit: the readings carry the glove's hard iron, the model fits
    nothing from the first frame; viewers get the misfit warning (culprit: the offsets), not a
    disturbance."""
    token = server.token()
    with server.client(token) as c:
        sid = live_session(c, new_patient(c, "Uncalibrated Example")["id"])
        viewer = Viewer(server, sid, token)
        wait_until(lambda: viewer.events("misfit"), timeout=60, every=0.05)
        assert c.post(f"/api/sessions/{sid}/stop").status_code == 200
        viewer.join()
    warning = viewer.events("misfit")[0]
    assert warning["state"] == "start" and warning["culprit"] == "offsets"
    assert warning["ratio"] > 10 and "figure-eight" in warning["message"]
    assert viewer.events("disturbance") == []
