"""Re-estimates default to the session's own calibration and the newest finished estimate is
what reports and exports use; a server killed with SIGKILL mid-session recovers the session on
restart: stopped at its last frame, its final estimate queued, run (with visible progress) and
used."""

from __future__ import annotations

import csv
import io
import time
from collections.abc import Iterator
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sqlalchemy import text

from tests.server.flow import calibrated_patient, database, live_session, wait_until
from tests.server.in_process import AnyServer
from tests.server.live_server import LiveServer, database_url


def index_mcp(c: Any, sid: str, estimate: str) -> np.ndarray:
    """The index MCP column (degrees, NaN where empty) of an estimate's CSV export."""
    r = c.get(f"/api/sessions/{sid}/export", params={"format": "csv", "estimate": estimate})
    assert r.status_code == 200, r.text
    rows = list(csv.reader(io.StringIO(r.text)))
    col = rows[0].index("index_mcp")
    return np.array([float(row[col]) if row[col] else np.nan for row in rows[1:]])


def finished(c: Any, sid: str, estimate_id: str, timeout: float = 120) -> dict[str, Any]:
    done: dict[str, Any] = wait_until(lambda: next(
        (e for e in [c.get(f"/api/sessions/{sid}/estimates/{estimate_id}").json()]
         if e["state"] in ("done", "failed")), None), timeout=timeout, every=0.1)
    assert done["state"] == "done", done["message"]
    return done


def defaults(c: Any, sid: str) -> tuple[str, str]:
    """The estimate the report and the CSV export use when none is named."""
    report = c.get(f"/api/sessions/{sid}/report").json()
    r = c.get(f"/api/sessions/{sid}/export", params={"format": "csv"})
    return report["estimate_id"], r.headers["x-maghand-estimate"]


@pytest.fixture(scope="module")
def calibrated(server: AnyServer) -> dict[str, Any]:
    """A calibrated patient's stopped session (index MCP flexed past 40°), final estimate done."""
    with server.client(server.token()) as c:
        patient = calibrated_patient(c)
        sid = live_session(c, patient["id"])
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["live_poses"] > 400, every=0.05)
        stopped = c.post(f"/api/sessions/{sid}/stop").json()
        final = next(e for e in stopped["estimates"] if e["kind"] == "final")
        finished(c, sid, final["id"])
        session = c.get(f"/api/sessions/{sid}").json()
    return {"sid": sid, "session": session, "final": final["id"]}


def test_a_reestimate_uses_the_sessions_own_calibration_and_becomes_the_default(
        server: AnyServer, calibrated: dict[str, Any]) -> None:
    sid, session = calibrated["sid"], calibrated["session"]
    calibration = session["calibration"]
    assert calibration["iron_id"] and calibration["fit_id"]
    with server.client(server.token()) as c:
        assert defaults(c, sid) == (calibrated["final"], calibrated["final"])
        r = c.post(f"/api/sessions/{sid}/estimates", json={})
        assert r.status_code == 202, r.text
        est = r.json()
        assert (est["iron_id"], est["fit_id"]) == (calibration["iron_id"], calibration["fit_id"])
        assert est["profile_id"] == calibration["profile_id"]
        assert est["model"] == session["estimates"][0]["model"]  # the live estimate's
        finished(c, sid, est["id"])
        assert defaults(c, sid) == (est["id"], est["id"])  # the newest finished estimate
        final, again = index_mcp(c, sid, calibrated["final"]), index_mcp(c, sid, est["id"])
        assert np.nanmax(again) > 40  # the glove's index flexes to 65°, not 0–1°
        assert np.nanmax(np.abs(again - final)) < 0.5  # the final estimate, made again
        # asked for explicitly: without the iron and the fit
        bare = c.post(f"/api/sessions/{sid}/estimates",
                      json={"iron_id": None, "fit_id": None}).json()
        assert bare["iron_id"] is None and bare["fit_id"] is None
        finished(c, sid, bare["id"])
        assert defaults(c, sid) == (bare["id"], bare["id"])
        assert np.nanmax(np.abs(index_mcp(c, sid, bare["id"]) - final)) > 5
        # an older one is still there when named
        assert index_mcp(c, sid, est["id"]).shape == final.shape
        r = c.post(f"/api/sessions/{sid}/estimates", json={"iron_id": "not-a-calibration"})
        assert r.status_code == 422 and "iron_id" in r.json()["detail"]


def last_frame_t(server: LiveServer, sid: str) -> tuple[float, int]:
    engine = database(server)
    with engine.connect() as conn:
        t, n = conn.execute(text("SELECT MAX(t), COUNT(*) FROM raw_frames WHERE "
                                 "recording_id = :id"), {"id": sid}).one()
    engine.dispose()
    return float(t), int(n)


#: the glove's clock at 30 × real time: a session of five minutes in ten seconds, whose final
#: estimate runs long enough to be seen running
FAST_GLOVE = {"sim_speed": 30}


@pytest.fixture(params=["sqlite", "postgresql"])
def fast_server(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[LiveServer]:
    live = LiveServer(tmp_path / "data", database_url(request.param), **FAST_GLOVE)
    yield live
    live.stop()


@pytest.mark.slow
def test_a_killed_session_recovers_on_restart(fast_server: LiveServer) -> None:
    server = fast_server.start()
    with server.client(server.token()) as c:
        patient = calibrated_patient(c)
        sid = live_session(c, patient["id"])
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["frame_count"] > 30000)
    server.kill()
    last_t, stored = last_frame_t(server, sid)
    server.start()
    with server.client(server.token()) as c:
        session = c.get(f"/api/sessions/{sid}").json()
        assert session["state"] == "interrupted" and session["frame_count"] == stored
        started = datetime.fromisoformat(session["started_at"])
        stopped = datetime.fromisoformat(session["stopped_at"])
        assert abs(stopped - (started + timedelta(seconds=last_t))) < timedelta(milliseconds=2)
        final = [e for e in session["estimates"] if e["kind"] == "final"]
        assert len(final) == 1, session["estimates"]
        assert (final[0]["iron_id"], final[0]["fit_id"]) == (
            session["calibration"]["iron_id"], session["calibration"]["fit_id"])
        seen = []
        while True:
            e = c.get(f"/api/sessions/{sid}/estimates/{final[0]['id']}").json()
            seen.append((e["state"], e["progress"]))
            if e["state"] in ("done", "failed"):
                break
            assert len(seen) < 3000, "the final estimate did not finish"
            time.sleep(0.05)
        assert e["state"] == "done", e["message"]
        assert any(state == "running" and 0 < p < 1 for state, p in seen), seen
        assert defaults(c, sid) == (final[0]["id"], final[0]["id"])
        # the final estimate covers every stored frame; the live one what was committed
        mcp = index_mcp(c, sid, final[0]["id"])
        assert mcp.shape[0] >= stored and np.nanmax(mcp) > 40
    server.stop()  # a second start queues nothing more
    server.start()
    with server.client(server.token()) as c:
        kinds = [e["kind"] for e in c.get(f"/api/sessions/{sid}").json()["estimates"]]
    assert kinds == ["live", "final"]
