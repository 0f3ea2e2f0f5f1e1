"""A session through a link drop on the simulated glove: every export keeps the session's
timeline (the gap's frames are in the files, the gap is listed) and holds the marks; the final
estimate shows its progress while it runs and is what the exports then use."""

from __future__ import annotations

import csv
import io
from typing import Any

import c3d
import numpy as np
import pytest
from bvh import Bvh
from fhir.resources.R4B.bundle import Bundle

from tests.server.flow import live_session, new_patient, wait_until
from tests.server.in_process import AnyServer

#: a drop of this many seconds of wall time (10 × as much device time in process, 3 × on a
#: real server)
DROP_S = 0.3


def export(c: Any, sid: str, fmt: str) -> Any:
    r = c.get(f"/api/sessions/{sid}/export", params={"format": fmt})
    assert r.status_code == 200, r.text
    return r


@pytest.fixture(scope="module")
def dropped(server: AnyServer) -> dict[str, Any]:
    """A stopped session with a link drop and two marks, its final estimate done; the
    progress values seen while it ran."""
    with server.client(server.token()) as c:
        patient = new_patient(c, "Link Drop")
        sid = live_session(c, patient["id"])
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["live_poses"] > 200,
                   every=0.05)
        assert c.post(f"/api/sessions/{sid}/marks", json={"label": "before"}).status_code == 201
        assert c.post("/api/devices/sim/simulate", json={"drop_s": DROP_S}).status_code == 204
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["state"] == "device_lost",
                   timeout=5, every=0.02)
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["state"] == "running",
                   timeout=10, every=0.05)
        before = c.get(f"/api/sessions/{sid}").json()["frame_count"]
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["frame_count"] > before + 300,
                   every=0.05)
        assert c.post(f"/api/sessions/{sid}/marks", json={"label": "after"}).status_code == 201
        stopped = c.post(f"/api/sessions/{sid}/stop").json()
        final = next(e for e in stopped["estimates"] if e["kind"] == "final")
        seen: list[dict[str, Any]] = []

        def done() -> bool:
            e = c.get(f"/api/sessions/{sid}/estimates/{final['id']}").json()
            seen.append(e)
            return bool(e["state"] == "done")
        wait_until(done, timeout=120, every=0.05)
        session = c.get(f"/api/sessions/{sid}").json()
        marks = c.get(f"/api/sessions/{sid}/marks").json()
    return {"sid": sid, "session": session, "seen": seen, "final": final, "marks": marks}


def test_the_final_estimate_shows_its_progress_and_is_used(server: AnyServer,
                                                          dropped: dict[str, Any]) -> None:
    seen = dropped["seen"]
    assert seen[-1]["state"] == "done" and seen[-1]["progress"] == 1.0
    assert all(0.0 <= e["progress"] <= 1.0 for e in seen)
    assert [e["progress"] for e in seen] == sorted(e["progress"] for e in seen)
    with server.client(server.token()) as c:
        listed = c.get(f"/api/sessions/{dropped['sid']}/estimates").json()
        r = export(c, dropped["sid"], "csv")
        missing = c.get(f"/api/sessions/{dropped['sid']}/estimates/nope")
    assert [e["kind"] for e in listed] == ["live", "final"]
    assert r.headers["x-maghand-estimate"] == dropped["final"]["id"]
    assert missing.status_code == 404 and "no estimate" in missing.json()["detail"]


def test_exports_keep_the_timeline_of_the_link_drop(server: AnyServer,
                                                    dropped: dict[str, Any]) -> None:
    session, sid = dropped["session"], dropped["sid"]
    assert session["device_gaps"] > 0
    with server.client(server.token()) as c:
        doc = export(c, sid, "json").json()
        bvh = Bvh(export(c, sid, "bvh").text)
        reader = c3d.Reader(io.BytesIO(export(c, sid, "c3d").content))
        table = list(csv.reader(io.StringIO(export(c, sid, "csv").text)))
        gap_rows = list(csv.DictReader(io.StringIO(export(c, sid, "gaps").text)))
        fhir = export(c, sid, "fhir").json()
    rows = len(doc["frames"])
    t = np.array([row[0] for row in doc["frames"]])
    lost = [g for g in doc["gaps"] if g["kind"] == "lost"]
    # the recording's own count of lost device frames is the timeline's gap, frame for frame
    assert sum(g["frames"] for g in lost) == session["device_gaps"]
    assert rows == session["frame_count"] + session["device_gaps"]
    assert bvh.nframes == rows and len(table) == rows + 1
    assert (bvh.nframes - 1) * bvh.frame_time == pytest.approx(t[-1] - t[0], abs=0.002)
    assert reader.last_frame - reader.first_frame + 1 == rows
    gap = lost[0]
    points = np.array([p for _, p, _ in reader.read_frames()])
    assert np.all(points[gap["first_row"]:gap["last_row"] + 1, :, 3] == -1)
    assert np.all(points[gap["first_row"] - 1, :4, 3] >= 0)  # the index finger's four points
    assert [r["kind"] for r in gap_rows if r["kind"] == "lost"] == ["lost"]
    status = table[0].index("status")
    assert {r[status] for r in table[1 + gap["first_row"]:2 + gap["last_row"]]} == {"lost"}
    assert table[0][:4] == ["t", "utc", "status", "residual_uT"] and "index_mcp_sd" in table[0]
    assert table[1][1].startswith(session["started_at"][:10])
    labels = [m["label"] for m in dropped["marks"]]
    assert labels == ["before", "after"]
    assert [m["label"] for m in doc["marks"]] == labels
    assert [s.strip() for s in reader.get("EVENT:LABELS").string_array] == labels
    Bundle.model_validate(fhir)
    fhir_marks = [e["resource"]["valueString"] for e in fhir["entry"]
                  if "valueString" in e["resource"]]
    assert fhir_marks == labels
