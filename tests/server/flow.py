"""Steps of a clinic's day against a running server, shared by the API tests."""

from __future__ import annotations

import json
import threading
import time
from typing import Any

import httpx
from sqlalchemy import Engine, create_engine, text


def wait_until(predicate: Any, timeout: float = 120.0, every: float = 0.25) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(every)
    raise AssertionError("timed out waiting")


def new_patient(c: httpx.Client, name: str = "Ada Example") -> dict[str, Any]:
    r = c.post("/api/patients", json={"name": name, "hand": "right"})
    assert r.status_code == 201, r.text
    patient: dict[str, Any] = r.json()
    rig = c.get("/api/devices/sim").json()["suggested_rig"]
    r = c.put(f"/api/patients/{patient['id']}/rig", json=rig)
    assert r.status_code == 200, r.text
    return patient


def live_session(c: httpx.Client, patient_id: str) -> str:
    """Start a live session on the simulated glove; its id."""
    r = c.post("/api/sessions", json={"patient_id": patient_id, "device_id": "sim"})
    assert r.status_code == 201, r.text
    return str(r.json()["id"])


def take(c: httpx.Client, kind: str, patient_id: str, until_complete: bool = True
         ) -> httpx.Response:
    """Run a calibration take on the simulated glove until its steps are complete; finish."""
    r = c.post("/api/calibrations", json={"kind": kind, "patient_id": patient_id,
                                          "device_id": "sim"})
    assert r.status_code == 201, r.text
    take_id = r.json()["id"]
    if until_complete:
        def complete() -> bool:
            p = c.get(f"/api/calibrations/{take_id}").json()["progress"]
            return bool(p["complete"]) and (kind != "iron" or bool(p.get("ready")))
        wait_until(complete)
    return c.post(f"/api/calibrations/{take_id}/finish", params={"wait": True})


def calibrated_patient(c: httpx.Client) -> dict[str, Any]:
    patient = new_patient(c)
    for kind in ("iron", "gesture"):
        r = take(c, kind, patient["id"])
        assert r.status_code == 200, r.text
    return patient


def database(server: Any) -> Engine:
    """An engine on the server's own database (SQLite file or PostgreSQL URL); dispose it."""
    return create_engine(server.database_url
                         or f"sqlite:///{server.data_dir / 'maghand.sqlite3'}")


def expire_share(server: Any, share_id: str) -> None:
    """Age a share link in the database: an expiry in the past cannot be asked for."""
    engine = database(server)
    with engine.begin() as conn:
        conn.execute(text("UPDATE shares SET expires_at = :past WHERE id = :id"),
                     {"past": "2000-01-01 00:00:00+00:00", "id": share_id})
    engine.dispose()


class Viewer:
    """Every message of a session's stream, in a thread, until the server closes it."""

    def __init__(self, server: Any, session_id: str, token: str) -> None:
        self.messages: list[dict[str, Any]] = []
        self._thread = threading.Thread(target=self._watch, args=(server, session_id, token))
        self._thread.start()

    def _watch(self, server: Any, session_id: str, token: str) -> None:
        with server.connect(f"/api/sessions/{session_id}/stream?token={token}") as ws:
            for message in ws:
                self.messages.append(json.loads(message))

    def last_t(self) -> float:
        poses = [m for m in list(self.messages) if "seq" in m]
        return float(poses[-1]["t"]) if poses else -1.0

    def events(self, name: str) -> list[dict[str, Any]]:
        return [m for m in self.messages if m.get("event") == name]

    def join(self) -> None:
        self._thread.join(30)
