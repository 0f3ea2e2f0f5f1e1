"""The report route on stored sessions with known poses and sd: each extreme with its
uncertainty, no hyperextension charted from noise, the disturbance and the link drop left out
and listed, ROM per marked phase, the change since the previous session, session notes
(PATCH), progress with sd; bad notes are refused, viewers may read but not write."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
import pytest

from tests.server.flow import new_patient
from tests.server.in_process import AnyServer
from tests.server.stored import hand_angles, store_session

RATE = 50.0
DAY = datetime(2026, 3, 2, 9, 0, tzinfo=UTC)


@pytest.fixture(scope="module")
def stored(server: AnyServer) -> dict[str, Any]:
    """A patient with two sessions a week apart: the first to MCP 60°, the second (40 s,
    1.5° noise, sd 1.5°) to MCP 75° / PIP 90° with 2.4 s of magnetic disturbance at 00:10 (the
    steel reads −50°) and a 1 s link drop at 00:20."""
    with server.client(server.token()) as c:
        patient = new_patient(c, "Report Example")
    t = np.arange(0.0, 40.0, 1.0 / RATE)
    first = store_session(server, patient["id"], DAY, t, hand_angles(t, (0.0, 60.0), (0.0, 80.0)),
                          np.full((t.size, 4, 4), 1.5))
    angles = hand_angles(t, (0.0, 75.0), (0.0, 90.0))
    angles += np.random.default_rng(3).normal(0.0, 1.5, angles.shape)
    angles[:, :, 2] = 2.0 / 3.0 * angles[:, :, 1]
    status = ["converged"] * t.size
    steel = (t >= 10.0) & (t < 12.4 - 1e-9)
    angles[steel, :, 0] = -50.0
    for i in np.flatnonzero(steel):
        status[i] = "disturbed"
    keep = ~((t >= 20.0) & (t < 21.0))
    sd = np.full(angles.shape, 1.5)
    sd[:, :, 2] = 1.0
    second = store_session(server, patient["id"], DAY + timedelta(days=7), t[keep], angles[keep],
                           sd[keep], [s for s, k in zip(status, keep, strict=True) if k],
                           np.arange(t.size)[keep])
    no_sd = store_session(server, patient["id"], DAY + timedelta(days=14), t,
                          hand_angles(t, (0.0, 70.0), (0.0, 85.0)))
    return {"patient": patient, "first": first, "second": second, "no_sd": no_sd}


def test_the_report_of_a_stored_session(server: AnyServer, stored: dict[str, Any]) -> None:
    with server.client(server.token()) as c:
        r = c.get(f"/api/sessions/{stored['second']}/report")
    assert r.status_code == 200, r.text
    report = r.json()
    assert report["poses"] == "final" and report["uncertainty"] != "unknown"
    assert report["duration_s"] == pytest.approx(40.0) and report["duration"] == "00:40"
    for finger in report["fingers"].values():
        mcp = finger["joints"]["mcp"]
        assert abs(mcp["max"] - 75.0) <= 2 * mcp["max_sd"] and mcp["max_sd"] == 1.5
        for joint in ("mcp", "pip", "dip"):  # noise below straight is not hyperextension
            assert finger["joints"][joint]["past_straight"] == "straight"
        assert finger["joints"]["dip"]["derived"] and finger["tam"]["sd"] is not None
        assert finger["joints"]["abd"]["radial"] == pytest.approx(6.0, abs=2 * 1.5)
    gone = report["left_out"]
    assert gone["seconds"] == pytest.approx(2.4 + 1.0, abs=0.01)
    assert [(i["kind"], i["at"]) for i in gone["intervals"]] == [("disturbed", "00:10–00:12"),
                                                                ("missing", "00:20–00:21")]
    assert gone["text"].startswith("3.4 s left out: magnetic disturbance at 00:10–00:12")
    assert "radial deviation" in report["sign_convention"]
    previous = report["previous"]
    assert previous["session_id"] == stored["first"]
    arc = previous["fingers"]["index"]["joints"]["mcp"]["arc"]
    assert arc["change"] == pytest.approx(15.0, abs=2 * arc["change_sd"])
    assert arc["beyond_uncertainty"] is True


def test_no_sd_stored_says_uncertainty_unknown(server: AnyServer, stored: dict[str, Any]) -> None:
    with server.client(server.token()) as c:
        report = c.get(f"/api/sessions/{stored['no_sd']}/report").json()
        first = c.get(f"/api/sessions/{stored['first']}/report").json()
    assert report["uncertainty"] == "unknown"
    mcp = report["fingers"]["index"]["joints"]["mcp"]
    assert mcp["max_sd"] is None and "uncertainty unknown" in mcp["flexion_statement"]
    assert report["previous"]["session_id"] == stored["second"]
    assert report["previous"]["fingers"]["index"]["joints"]["mcp"]["arc"]["beyond_uncertainty"] \
        is None
    assert first["previous"] is None  # the patient's first session


def test_phases_between_marks_and_notes(server: AnyServer, stored: dict[str, Any]) -> None:
    sid = stored["second"]
    with server.client(server.token()) as c:
        for t, label in ((2.0, "warm-up"), (16.0, "fist"), (30.0, "rest")):
            assert c.post(f"/api/sessions/{sid}/marks", json={"t": t, "label": label}
                          ).status_code == 201
        r = c.patch(f"/api/sessions/{sid}", json={"notes": "Pain at full fist, 3/10."})
        assert r.status_code == 200, r.text
        assert r.json()["notes"] == "Pain at full fist, 3/10."
        assert c.get(f"/api/sessions/{sid}").json()["notes"] == "Pain at full fist, 3/10."
        report = c.get(f"/api/sessions/{sid}/report").json()
        for bad in ({"notes": "x" * 20_001}, {"notes": 3}, {"state": "stopped"}, {}):
            r = c.patch(f"/api/sessions/{sid}", json=bad)
            assert r.status_code == 422 and r.json()["detail"], (bad, r.text)
        assert c.patch("/api/sessions/nope", json={"notes": ""}).status_code == 404
    assert report["notes"] == "Pain at full fist, 3/10."
    first, second = report["phases"]
    assert (first["label"], first["at"]) == ("warm-up → fist", "00:02–00:16")
    assert first["left_out_s"] == pytest.approx(2.4, abs=0.01)  # the disturbance
    assert second["label"] == "fist → rest"
    assert second["left_out_s"] == pytest.approx(1.0, abs=0.01)  # the link drop
    mcp = second["fingers"]["middle"]["joints"]["mcp"]
    assert abs(mcp["max"] - 75.0) <= 2 * mcp["max_sd"]


def test_viewers_read_the_report_but_write_no_notes(server: AnyServer,
                                                    stored: dict[str, Any]) -> None:
    with server.client(server.token()) as c:
        assert c.post("/api/users", json={"username": "report-viewer", "password": "viewer-pw-1",
                                          "role": "viewer"}).status_code == 201
        assert c.post(f"/api/patients/{stored['patient']['id']}/access",
                      json={"username": "report-viewer"}).status_code == 204
    with server.client(server.token("report-viewer", "viewer-pw-1")) as v:
        assert v.get(f"/api/sessions/{stored['first']}/report").status_code == 200
        r = v.patch(f"/api/sessions/{stored['first']}", json={"notes": "no"})
        assert r.status_code == 403 and r.json()["detail"]


def test_progress_carries_the_uncertainty(server: AnyServer, stored: dict[str, Any]) -> None:
    with server.client(server.token()) as c:
        r = c.get(f"/api/patients/{stored['patient']['id']}/progress")
    assert r.status_code == 200, r.text
    progress = r.json()
    assert [s["session_id"] for s in progress["sessions"]] == [
        stored["first"], stored["second"], stored["no_sd"]]
    mcp = progress["fingers"]["index"]["joints"]["mcp"]
    assert mcp["arc_sd"][0] is not None and mcp["arc_sd"][2] is None
    assert mcp["arc_change_since_last"][1] == pytest.approx(15.0, abs=4 * mcp["arc_sd"][1])
    assert progress["sessions"][1]["left_out_s"] == pytest.approx(3.4, abs=0.01)
