"""Issue 33's whole session, through a real server and its simulated glove (four fingers, eight
sensors): calibrated through the wizards (figure-eight, fitting gesture, tendon glide), the
glove's therapy motion (each finger to MCP 65° / PIP 45°, a fist twice to 80° / 95°, a spread;
never past straight), steel near the bracket for a few seconds while single fingers move, a
short link drop during the spread, two marks. Then the report, the stream and the exports are
held to the truth of the motion the glove plays:
- the stream announced the disturbance (start and end) and its poses were `disturbed`;
- each fist peak of the report lies within its own 2 sd, and the disturbed and lost seconds
  are left out and stated;
- the exports keep the gap and the marks.
The report's sd at a fist is not yet at most 3°, the issue's ceiling: that target is held as
a strict xfail in tests/server/test_report_accuracy.py."""

from __future__ import annotations

import csv
import io
import json
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sqlalchemy.orm import Session

from estimator.disturbance import SMOOTHER_REACH_S
from server.storage import models
from server.storage.frames import load_recording
from tests.server.flow import Viewer, database, new_patient, take, wait_until
from tests.server.live_server import LiveServer

pytestmark = [pytest.mark.slow, pytest.mark.accuracy]
GLOVE = {"sim_sensors": 8, "sim_fingers": "index,middle,ring,pinky", "sim_speed": 4}
FIST = {"mcp": 80.0, "pip": 95.0}
STEEL = (12.0, 15.0)  # s of session time the viewer has seen: the third finger moves alone
#: the least jump (µT) at every sensor between two frames that is steel, not the fingers
JUMP_UT = 15.0
FIST_AT_S = 22.0  # the glove's fists begin (all fingers move at once)
DROP_AT_S = 35.0  # during the spread
END_S = 40.5  # one pass of the glove's 40 s therapy motion


def steel_edges(server: LiveServer, session_id: str) -> tuple[float, float]:
    """When the steel came and went on the glove's own clock, from the stored raw frames (the
    readings jump at every sensor): the viewer that paced the test lags the glove, the more so
    on a busy machine."""
    engine = database(server)
    with Session(engine) as s:
        rec = s.get(models.Recording, session_id)
        assert rec is not None
        raw = load_recording(s, rec)
    engine.dispose()
    jump = np.linalg.norm(np.diff(raw.raw, axis=0), axis=2).min(axis=1)
    edges = raw.t[1:][(jump > JUMP_UT) & (raw.t[1:] < FIST_AT_S)]  # the fist moves all four
    assert len(edges) == 2, f"the steel's arrival and removal, not {edges}"
    return float(edges[0]), float(edges[1])


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    server = LiveServer(tmp_path_factory.mktemp("clinic") / "d", None, **GLOVE).start()
    try:
        token = server.token()
        with server.client(token) as c:
            patient = new_patient(c)
            for kind in ("iron", "gesture", "glide"):
                r = take(c, kind, patient["id"])
                assert r.status_code == 200, r.text
            r = c.post("/api/sessions", json={"patient_id": patient["id"], "device_id": "sim"})
            assert r.status_code == 201, r.text
            sid = r.json()["id"]
            viewer = Viewer(server, sid, token)
            sim = "/api/devices/sim/simulate"
            wait_until(lambda: viewer.last_t() >= STEEL[0], every=0.02)
            assert c.post(sim, json={"disturbance_uT": 100}).status_code == 204
            wait_until(lambda: viewer.last_t() >= STEEL[1], every=0.02)
            assert c.post(sim, json={"disturbance_uT": 0}).status_code == 204
            wait_until(lambda: viewer.last_t() >= FIST_AT_S, every=0.05)
            assert c.post(f"/api/sessions/{sid}/marks", json={"label": "fist"}).status_code == 201
            wait_until(lambda: viewer.last_t() >= DROP_AT_S, every=0.02)
            assert c.post(sim, json={"drop_s": 0.5}).status_code == 204  # 2 s of glove time
            wait_until(lambda: viewer.last_t() >= END_S, every=0.05)
            assert c.post(f"/api/sessions/{sid}/marks", json={"label": "end"}).status_code == 201
            assert c.post(f"/api/sessions/{sid}/stop").status_code == 200
            viewer.join()
            wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["poses"] == "final",
                       timeout=600, every=1.0)
            report = c.get(f"/api/sessions/{sid}/report").json()
            exports = {f: c.get(f"/api/sessions/{sid}/export", params={"format": f})
                       for f in ("json", "csv", "gaps")}
        (server.data_dir / "report.json").write_text(json.dumps(report, indent=1))
        yield {"viewer": viewer, "report": report, "exports": exports,
               "steel": steel_edges(server, sid)}
    finally:
        server.stop()


def test_the_stream_announced_the_steel(session: dict[str, Any]) -> None:
    messages = session["viewer"].messages
    events = [m for m in messages if m.get("event") == "disturbance"]
    assert [e["state"] for e in events] == ["start", "end"], events
    start, end = events
    arrived, removed = session["steel"]
    assert arrived - 1e-3 <= start["t"] <= arrived + 0.5  # t travels rounded to 0.1 ms
    assert removed <= end["t"] <= removed + 1.0
    inside = {m["status"] for m in messages if "seq" in m and start["t"] <= m["t"] < end["t"]}
    assert inside == {"disturbed"}


def test_the_reports_fist_peaks_lie_within_their_uncertainty(session: dict[str, Any]) -> None:
    """Each fist peak within its 2 sd. Not held here: "no hyperextension that is not there".
    In one of three runs of this session one joint read 5.8° past straight for a moment (a PIP
    as the fist begins, with its sd 2.0° near straight): the sd is too narrow there
    (docs/notes/2026-12-24-uncertainty.md), issue 33's open part. The deterministic therapy
    session of tests/server/test_report_accuracy.py holds it."""
    report = session["report"]
    assert report["uncertainty"] != "unknown" and report["poses"] == "final"
    for finger, entry in report["fingers"].items():
        for joint, peak in FIST.items():
            j = entry["joints"][joint]
            assert abs(j["max"] - peak) <= 2.0 * j["max_sd"], (finger, joint, j["max"],
                                                               j["max_sd"])


def test_the_report_states_the_seconds_it_left_out(session: dict[str, Any]) -> None:
    gone = session["report"]["left_out"]
    disturbed = [i for i in gone["intervals"] if i["kind"] == "disturbed"]
    assert len(disturbed) == 1, gone
    # the final estimate widens the stretch by the smoother's reach on both sides
    arrived, removed = session["steel"]
    # (the smoother lifts the residual before the steel too: flagged 0.3-0.6 s early in CI)
    assert arrived - SMOOTHER_REACH_S - 1.0 <= disturbed[0]["start"] <= arrived + 0.5
    assert removed <= disturbed[0]["end"] <= removed + SMOOTHER_REACH_S + 1.0
    assert re.search(r"magnetic disturbance at 00:\d\d–00:\d\d", gone["text"]), gone["text"]
    missing = [i for i in gone["intervals"] if i["kind"] == "missing"]
    assert len(missing) == 1 and DROP_AT_S <= missing[0]["start"] <= END_S + 5.0, gone
    assert missing[0]["end"] - missing[0]["start"] == pytest.approx(2.0, abs=0.5)


def test_the_exports_keep_the_gap_and_the_marks(session: dict[str, Any],
                                                tmp_path: Path) -> None:
    doc = session["exports"]["json"].json()
    lost = [g for g in doc["gaps"] if g["kind"] == "lost"]
    assert len(lost) == 1 and DROP_AT_S <= lost[0]["t_start"] <= END_S + 5.0
    assert [m["label"] for m in doc["marks"]] == ["fist", "end"]
    rows = list(csv.DictReader(io.StringIO(session["exports"]["csv"].text)))
    statuses = {r["status"] for r in rows}
    assert {"disturbed", "lost"} <= statuses
    disturbed_t = [float(r["t"]) for r in rows if r["status"] == "disturbed"]
    arrived, removed = session["steel"]
    reach = SMOOTHER_REACH_S + 1.0
    assert arrived - reach <= min(disturbed_t) and max(disturbed_t) <= removed + reach
    assert "lost" in session["exports"]["gaps"].text
