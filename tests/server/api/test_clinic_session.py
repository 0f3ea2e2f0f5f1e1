"""Issue 33's whole session, through a real server and its simulated glove (four fingers, eight
sensors): calibrated through the wizards (figure-eight, fitting gesture, tendon glide), the
glove's therapy motion (each finger to MCP 65° / PIP 45°, a fist twice to 80° / 95°, a spread;
never past straight), steel near the bracket for a few seconds while single fingers move, a
short link drop during the spread, two marks. Then the report, the stream and the exports are
held to the truth of the motion the glove plays:
- the stream announced the disturbance (start and end) and its poses were `disturbed`;
- the report charts no hyperextension, each fist peak lies within its own 2 sd, and the
  disturbed and lost seconds are left out and stated;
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

import pytest

from estimator.disturbance import SMOOTHER_REACH_S
from tests.server.flow import Viewer, new_patient, take, wait_until
from tests.server.live_server import LiveServer

pytestmark = [pytest.mark.slow, pytest.mark.accuracy]
GLOVE = {"sim_sensors": 8, "sim_fingers": "index,middle,ring,pinky", "sim_speed": 4}
FIST = {"mcp": 80.0, "pip": 95.0}
STEEL = (12.0, 15.0)  # s of session time: the third finger moves alone
DROP_AT_S = 35.0  # during the spread
END_S = 40.5  # one pass of the glove's 40 s therapy motion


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
            wait_until(lambda: viewer.last_t() >= 22.0, every=0.05)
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
        yield {"viewer": viewer, "report": report, "exports": exports}
    finally:
        server.stop()


def test_the_stream_announced_the_steel(session: dict[str, Any]) -> None:
    messages = session["viewer"].messages
    events = [m for m in messages if m.get("event") == "disturbance"]
    assert [e["state"] for e in events] == ["start", "end"], events
    start, end = events
    assert STEEL[0] <= start["t"] <= STEEL[0] + 0.5
    assert STEEL[1] <= end["t"] <= STEEL[1] + 1.0
    inside = {m["status"] for m in messages if "seq" in m and start["t"] <= m["t"] < end["t"]}
    assert inside == {"disturbed"}


def test_the_report_charts_nothing_that_is_not_there(session: dict[str, Any]) -> None:
    report = session["report"]
    assert report["uncertainty"] != "unknown" and report["poses"] == "final"
    for finger, entry in report["fingers"].items():
        for joint in ("mcp", "pip", "dip"):
            j = entry["joints"][joint]
            assert j["past_straight"] != "hyperextension", (finger, joint, j["statement"])
        for joint, peak in FIST.items():
            j = entry["joints"][joint]
            assert abs(j["max"] - peak) <= 2.0 * j["max_sd"], (finger, joint, j["max"],
                                                               j["max_sd"])


def test_the_report_states_the_seconds_it_left_out(session: dict[str, Any]) -> None:
    gone = session["report"]["left_out"]
    disturbed = [i for i in gone["intervals"] if i["kind"] == "disturbed"]
    assert len(disturbed) == 1, gone
    # the steel comes when the viewer has seen STEEL[0] (the glove is up to 0.5 s ahead); the
    # final estimate widens the stretch by the smoother's reach on both sides
    early, late = SMOOTHER_REACH_S + 0.5, SMOOTHER_REACH_S + 1.0
    assert STEEL[0] - early <= disturbed[0]["start"] <= STEEL[0] + 0.5
    assert STEEL[1] <= disturbed[0]["end"] <= STEEL[1] + late
    assert re.search(r"magnetic disturbance at 00:1[0-2]–00:1[5-7]", gone["text"]), gone["text"]
    assert any(i["kind"] == "missing" and DROP_AT_S <= i["start"] <= DROP_AT_S + 1.0
               for i in gone["intervals"]), gone


def test_the_exports_keep_the_gap_and_the_marks(session: dict[str, Any],
                                                tmp_path: Path) -> None:
    doc = session["exports"]["json"].json()
    lost = [g for g in doc["gaps"] if g["kind"] == "lost"]
    assert len(lost) == 1 and DROP_AT_S <= lost[0]["t_start"] <= DROP_AT_S + 1.0
    assert [m["label"] for m in doc["marks"]] == ["fist", "end"]
    rows = list(csv.DictReader(io.StringIO(session["exports"]["csv"].text)))
    statuses = {r["status"] for r in rows}
    assert {"disturbed", "lost"} <= statuses
    disturbed_t = [float(r["t"]) for r in rows if r["status"] == "disturbed"]
    reach = SMOOTHER_REACH_S + 1.0
    assert STEEL[0] - reach <= min(disturbed_t) and max(disturbed_t) <= STEEL[1] + reach
    assert "lost" in session["exports"]["gaps"].text
