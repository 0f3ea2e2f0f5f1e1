"""Event marks and a session's share list through the real server: stored at the device time,
streamed to viewers, listed in time order and in the report; bad marks are refused, viewers
may read but not mark; the share list shows a revoked link and never a token."""

from __future__ import annotations

import json
from datetime import UTC, datetime
from typing import Any

from tests.server.flow import expire_share, live_session, new_patient, wait_until
from tests.server.in_process import AnyServer


def test_marks_during_and_after_a_session(server: AnyServer) -> None:
    with server.client(server.token()) as c:
        patient = new_patient(c, "Mark Example")
        sid = live_session(c, patient["id"])
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["live_poses"] > 20)
        with server.connect(f"/api/sessions/{sid}/stream?token={server.token()}") as ws:
            assert json.loads(ws.recv())["event"] == "subscribed"
            now = c.post(f"/api/sessions/{sid}/marks", json={"label": "  pain at 60°  "})
            assert now.status_code == 201, now.text
            mark = now.json()
            assert mark["label"] == "pain at 60°" and mark["created_by"] == "admin"
            assert mark["t"] > 0.0
            seen: list[dict[str, Any]] = []
            while not any(m.get("event") == "mark" for m in seen):
                seen.append(json.loads(ws.recv(timeout=10)))
            streamed = next(m for m in seen if m.get("event") == "mark")
            assert streamed == {"event": "mark", "t": mark["t"], "label": "pain at 60°"}
            last_pose_t = max(m["t"] for m in seen if "seq" in m)
            assert abs(mark["t"] - last_pose_t) < 1.0  # the device clock, not the wall clock
        early = c.post(f"/api/sessions/{sid}/marks", json={"label": "start of exercise", "t": 0.5})
        assert early.status_code == 201
        for bad, field in (({"label": ""}, "label"), ({"label": "x", "t": -1}, "t"),
                           ({"label": "x" * 201}, "label"), ({"t": 1.0}, "label")):
            r = c.post(f"/api/sessions/{sid}/marks", json=bad)
            assert r.status_code == 422 and field in r.text, (bad, r.text)
        assert c.post(f"/api/sessions/{sid}/stop").status_code == 200
        r = c.post(f"/api/sessions/{sid}/marks", json={"label": "afterwards"})
        assert r.status_code == 409 and "'t'" in r.json()["detail"]
        assert c.post(f"/api/sessions/{sid}/marks",
                      json={"label": "afterwards", "t": 2.0}).status_code == 201
        marks = c.get(f"/api/sessions/{sid}/marks").json()
        # time order, and creation order where two marks share a time (the live mark can
        # land on 2.0 s)
        made = [(mark["t"], 0, "pain at 60°"), (0.5, 1, "start of exercise"),
                (2.0, 2, "afterwards")]
        assert [(m["t"], m["label"]) for m in marks] == [(t, lab) for t, _, lab in sorted(made)]
        wait_until(lambda: c.get(f"/api/sessions/{sid}/report").status_code == 200)
        report = c.get(f"/api/sessions/{sid}/report").json()
        assert [m["label"] for m in report["marks"]] == [m["label"] for m in marks]
        assert c.get("/api/sessions/nope/marks").status_code == 404

        c.post("/api/users", json={"username": "markviewer", "password": "viewer-pw-1",
                                   "role": "viewer"})
        c.post(f"/api/patients/{patient['id']}/access", json={"username": "markviewer"})
    with server.client(server.token("markviewer", "viewer-pw-1")) as v:
        assert len(v.get(f"/api/sessions/{sid}/marks").json()) == len(marks)
        assert v.post(f"/api/sessions/{sid}/marks", json={"label": "x", "t": 1}).status_code == 403
        assert v.get(f"/api/sessions/{sid}/shares").status_code == 403


def test_share_list_shows_state_and_no_token(server: AnyServer) -> None:
    with server.client(server.token()) as c:
        patient = new_patient(c, "Share List")
        sid = live_session(c, patient["id"])
        keep = c.post(f"/api/sessions/{sid}/share", json={"expires_in_minutes": 60}).json()
        short = c.post(f"/api/sessions/{sid}/share", json={"expires_in_minutes": 0.1}).json()
        gone = c.post(f"/api/sessions/{sid}/share").json()
        assert c.delete(f"/api/shares/{gone['id']}").status_code == 204
        assert c.post(f"/api/sessions/{sid}/share",
                      json={"expires_in_minutes": 0.01}).status_code == 422
        listed = {s["id"]: s for s in c.get(f"/api/sessions/{sid}/shares").json()}
        assert set(listed) == {keep["id"], short["id"], gone["id"]}
        assert listed[keep["id"]]["active"] and not listed[gone["id"]]["active"]
        assert listed[gone["id"]]["revoked_at"] is not None
        assert "token" not in json.dumps(list(listed.values()))
        left = (datetime.fromisoformat(short["expires_at"]) - datetime.now(UTC)).total_seconds()
        assert 0 < left <= 6.0  # 0.1 minutes, as asked
        expire_share(server, short["id"])  # its six seconds passed (the browser test waits)
        assert not {s["id"]: s for s in c.get(f"/api/sessions/{sid}/shares").json()
                    }[short["id"]]["active"]
        assert c.get(f"/api/sessions/{sid}", headers={
            "Authorization": f"Bearer {short['token']}"}).status_code == 401
        c.post(f"/api/sessions/{sid}/stop")
