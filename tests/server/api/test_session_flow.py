"""A clinic's whole day against a running server, on SQLite and on PostgreSQL: caliper entry,
the wizards, a live session watched by several viewers, stop, the final offline estimate,
every export read back by its own reader, the report, a re-estimate."""

from __future__ import annotations

import csv
import io
import json
import threading
from typing import Any

import c3d
import numpy as np
import pytest
from bvh import Bvh
from fhir.resources.R4B.bundle import Bundle

from tests.server.flow import calibrated_patient, take, wait_until
from tests.server.in_process import AnyServer

#: in process, the glove's clock runs ten times real time at 30 frames a second: 300 poses a
#: second, as a real server's glove at three times 100 Hz, which three viewers keep up with
IN_PROCESS_GLOVE = {"sim_speed": 10, "sim_rate_hz": 30}

def watch(server: AnyServer, session_id: str, token: str, out: list[dict[str, Any]]) -> None:
    """A viewer: every message until the server closes the stream."""
    with server.connect(f"/api/sessions/{session_id}/stream?token={token}") as ws:
        for text in ws:
            out.append(json.loads(text))


def leave_early(server: AnyServer, session_id: str, token: str) -> None:
    """A viewer that leaves after a few poses: the others must not notice."""
    with server.connect(f"/api/sessions/{session_id}/stream?token={token}") as ws:
        for _ in range(20):
            ws.recv(30)


@pytest.fixture(scope="module")
def finished(server: AnyServer) -> dict[str, Any]:
    """A calibrated patient, a session of ~4 s watched by three viewers, stopped."""
    token = server.token()
    with server.client(token) as c:
        patient = calibrated_patient(c)
        glide = take(c, "glide", patient["id"])
        assert glide.status_code == 200, glide.text
        check = take(c, "check", patient["id"])
        assert check.status_code == 200, check.text
        r = c.post("/api/sessions", json={"patient_id": patient["id"], "device_id": "sim"})
        assert r.status_code == 201, r.text
        session = r.json()
        assert session["state"] == "running"
        assert session["calibration"]["fit_id"] and session["calibration"]["iron_id"]
        viewers: list[list[dict[str, Any]]] = [[], [], []]
        threads = [threading.Thread(target=watch, args=(server, session["id"], token, v))
                   for v in viewers]
        threads.append(threading.Thread(target=leave_early, args=(server, session["id"], token)))
        for th in threads:
            th.start()
        # more than the 300 poses each viewer must get: the viewers subscribe a little late
        wait_until(lambda: c.get(f"/api/sessions/{session['id']}").json()["live_poses"] > 400)
        stopped = c.post(f"/api/sessions/{session['id']}/stop")
        assert stopped.status_code == 200, stopped.text
        for th in threads:
            th.join(30)
        final = wait_until(lambda: c.get(f"/api/sessions/{session['id']}").json()
                           if c.get(f"/api/sessions/{session['id']}").json()["poses"] == "final"
                           else None, timeout=300)
        return {"patient": patient, "session": final, "viewers": viewers, "token": token,
                "check": check.json(), "stopped": stopped.json()}


def test_wizards_store_calibrations_with_quality(server: AnyServer,
                                                 finished: dict[str, Any]) -> None:
    with server.client(finished["token"]) as c:
        patient = c.get(f"/api/patients/{finished['patient']['id']}").json()
    kinds = [cal["kind"] for cal in patient["calibrations"]]
    # the tendon glide after the gesture makes the fit again from both
    assert kinds == ["iron", "fit", "glide", "fit", "check"]
    iron, fit, glide, refit = patient["calibrations"][:4]
    assert min(iron["quality"]["coverage"].values()) >= 0.35
    assert fit["quality"]["residual_uT"] < 2.0 and fit["quality"]["with_glide"] is False
    assert glide["quality"]["holds"] == 6 and glide["quality"]["refit"] is True
    assert refit["quality"]["with_glide"] is True and refit["quality"]["residual_uT"] < 2.0
    assert finished["session"]["calibration"]["fit_id"] == refit["id"]  # the newest fit
    assert finished["check"]["quality"]["ok"] is True
    assert max(finished["check"]["quality"]["deviation_uT"].values()) < 5.0


def test_every_viewer_gets_every_pose_in_order(finished: dict[str, Any]) -> None:
    session = finished["session"]
    for messages in finished["viewers"]:
        poses = [m for m in messages if "seq" in m]
        assert len(poses) > 300
        seqs = [m["seq"] for m in poses]
        gaps = int(np.sum(np.diff(seqs) - 1))
        assert np.all(np.diff(seqs) >= 1)  # in order
        # a gap only where the estimator said it skipped frames live, by exactly that many
        first = next(i for i, m in enumerate(messages) if "seq" in m)
        told = sum(m["skipped"] for m in messages[first:] if m.get("event") == "behind")
        assert gaps == told
        assert seqs[-1] >= session["frame_count"] - 1 - told
        assert all(m["status"] in ("converged", "bounded", "failed") for m in poses)
        good = [m for m in poses if m["status"] != "failed"]
        assert len(good) > 0.9 * len(poses)
        assert set(good[0]["fingers"]) == set(session["estimates"][0]["fingers"])
        assert set(good[0]["fingers"]["index"]) == {"mcp", "pip", "dip", "abd"}
        assert messages[-1].get("event") == "stopped"
    assert session["live_skipped"] + session["live_poses"] == session["frame_count"]


def test_final_estimate_covers_every_frame_and_exports_use_it(
        server: AnyServer, finished: dict[str, Any]) -> None:
    session = finished["session"]
    n = session["frame_count"]
    assert n > 300
    final = [e for e in session["estimates"] if e["kind"] == "final"]
    assert final and final[0]["state"] == "done" and final[0]["progress"] == 1.0
    with server.client(finished["token"]) as c:
        r = c.get(f"/api/sessions/{session['id']}/export", params={"format": "csv"})
        assert r.status_code == 200 and r.headers["x-maghand-poses"] == "final"
        rows = list(csv.reader(io.StringIO(r.text)))
        assert rows[0][:8] == ["t", "utc", "status", "residual_uT", "index_mcp", "index_pip",
                               "index_dip", "index_abd"]
        assert len(rows) == n + 1
        mcp = np.array([float(x[4]) if x[4] else np.nan for x in rows[1:]])
        assert np.nanmax(mcp) > 40  # the session flexes the index to 65°
        r = c.get(f"/api/sessions/{session['id']}/export", params={"format": "csv", "raw": True})
        header = next(csv.reader(io.StringIO(r.text)))
        assert "s0_x" in header and "s3_z" in header
        raw_rows = list(csv.reader(io.StringIO(r.text)))[1:]
        assert len(raw_rows) == n
        live = c.get(f"/api/sessions/{session['id']}/export",
                     params={"format": "csv", "estimate": session["estimates"][0]["id"]})
        assert live.headers["x-maghand-poses"] == "live"
        doc = c.get(f"/api/sessions/{session['id']}/export", params={"format": "json"}).json()
        assert json.dumps(doc)  # plain JSON
        bvh_text = c.get(f"/api/sessions/{session['id']}/export", params={"format": "bvh"}).text
        parsed = Bvh(bvh_text)
        assert parsed.nframes == n
        blob = c.get(f"/api/sessions/{session['id']}/export", params={"format": "c3d"}).content
        reader = c3d.Reader(io.BytesIO(blob))
        assert reader.last_frame - reader.first_frame + 1 == n
        assert any("INDEX" in label for label in reader.point_labels)
        fhir = c.get(f"/api/sessions/{session['id']}/export", params={"format": "fhir"})
        bundle = Bundle.model_validate(fhir.json())
        assert bundle.entry and len(bundle.entry) >= 4


def test_report_and_progress(server: AnyServer, finished: dict[str, Any]) -> None:
    session = finished["session"]
    with server.client(finished["token"]) as c:
        report = c.get(f"/api/sessions/{session['id']}/report").json()
        progress = c.get(f"/api/patients/{finished['patient']['id']}/progress")
    assert report["poses"] == "final" and report["n_frames"] == session["frame_count"]
    mcp = report["fingers"]["index"]["joints"]["mcp"]
    assert 45 < mcp["arc"] < 85  # the simulated index flexes its MCP to 65° from straight
    assert mcp["normal"]["source"]
    assert progress.status_code == 200, progress.text
    assert session["id"] in json.dumps(progress.json())


def test_reestimate_with_another_model(server: AnyServer, finished: dict[str, Any]) -> None:
    session = finished["session"]
    with server.client(finished["token"]) as c:
        r = c.post(f"/api/sessions/{session['id']}/estimates", json={"model": "dipole"})
        assert r.status_code == 202, r.text
        est = r.json()
        done = wait_until(lambda: next(
            (e for e in c.get(f"/api/sessions/{session['id']}").json()["estimates"]
             if e["id"] == est["id"] and e["state"] in ("done", "failed")), None), timeout=300)
        assert done["state"] == "done", done["message"]
        r = c.get(f"/api/sessions/{session['id']}/export",
                  params={"format": "csv", "estimate": est["id"]})
        assert r.status_code == 200 and r.headers["x-maghand-estimate"] == est["id"]
        assert len(r.text.strip().splitlines()) == session["frame_count"] + 1
