"""The fast tier's real server, once per database: uvicorn in a subprocess answers HTTP,
records a live session from the simulated glove, streams its poses over a real WebSocket,
stores every frame and exports the poses. The slow tier runs every API test this way."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.server.flow import live_session, new_patient, wait_until
from tests.server.live_server import LiveServer, database_url


@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_a_real_server_records_streams_and_exports_a_session(backend: str, tmp_path: Path
                                                             ) -> None:
    live = LiveServer(tmp_path / "data", database_url(backend)).start()
    try:
        token = live.token()
        with live.client(token) as c:
            patient = new_patient(c, "Smoke Test")
            sid = live_session(c, patient["id"])
            with live.connect(f"/api/sessions/{sid}/stream?token={token}") as ws:
                subscribed = json.loads(ws.recv(10))
                poses = [m for m in (json.loads(ws.recv(10)) for _ in range(20)) if "seq" in m]
            assert subscribed["event"] == "subscribed" and subscribed["fingers"] == ["index"]
            converged = [p for p in poses if p["status"] != "failed"]
            assert converged and set(converged[0]["fingers"]["index"]) == {"mcp", "pip", "dip", "abd"}
            wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["frame_count"] > 100)
            done = c.post(f"/api/sessions/{sid}/stop")
            assert done.status_code == 200, done.text
            assert done.json()["state"] == "stopped"
            export = c.get(f"/api/sessions/{sid}/export", params={"format": "csv"})
            assert export.status_code == 200
            assert len(export.text.strip().splitlines()) > 50
    finally:
        live.stop()
