"""Who may see and change what (docs/api.md): roles, 404 for the invisible, 403 for the read-only,
401 without a token, share links (one session, read-only, expiring, revocable), login limit."""

from __future__ import annotations

import json
from typing import Any

import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus

from tests.server.flow import database, expire_share, new_patient, wait_until
from tests.server.in_process import AnyServer


@pytest.fixture(scope="module")
def world(server: AnyServer) -> dict[str, Any]:
    admin = server.token()
    with server.client(admin) as c:
        for name, role in (("carla", "clinician"), ("chris", "clinician"), ("vera", "viewer")):
            r = c.post("/api/users", json={"username": name, "password": "password-" + name,
                                           "role": role})
            assert r.status_code == 201, r.text
            assert "password" not in r.text and "hash" not in r.text
    tokens = {n: server.token(n, "password-" + n) for n in ("carla", "chris", "vera")}
    tokens["admin"] = admin
    with server.client(tokens["carla"]) as c:
        patient = new_patient(c, "Private Patient")
        r = c.post("/api/sessions", json={"patient_id": patient["id"], "device_id": "sim"})
        assert r.status_code == 201, r.text
        session = r.json()
        wait_until(lambda: c.get(f"/api/sessions/{session['id']}").json()["live_poses"] > 20)
    return {"tokens": tokens, "patient": patient, "session": session}


def test_unauthenticated_requests_get_401(server: AnyServer, world: dict[str, Any]) -> None:
    sid = world["session"]["id"]
    with server.client() as c:
        assert c.get("/api/health").json() == {"status": "ok"}
        for method, path in (("GET", "/api/users/me"), ("GET", "/api/patients"),
                             ("GET", f"/api/sessions/{sid}"), ("POST", "/api/sessions"),
                             ("GET", "/api/devices"), ("GET", "/api/nonexistent"),
                             ("DELETE", "/api/shares/x")):
            r = c.request(method, path)
            assert r.status_code == 401, (method, path, r.text)
            assert "detail" in r.json()
        r = c.get("/api/patients", headers={"Authorization": "Bearer not-a-token"})
        assert r.status_code == 401


def test_roles_see_and_change_what_api_md_says(server: AnyServer, world: dict[str, Any]) -> None:
    t, pid, sid = world["tokens"], world["patient"]["id"], world["session"]["id"]
    with server.client(t["chris"]) as other:  # a clinician not given the patient
        assert other.get(f"/api/patients/{pid}").status_code == 404
        assert other.get(f"/api/sessions/{sid}").status_code == 404
        assert other.get(f"/api/sessions/{sid}/export").status_code == 404
        assert pid not in other.get("/api/patients").text
        assert other.post("/api/users", json={"username": "x", "password": "12345678",
                                              "role": "admin"}).status_code == 403
    with server.client(t["vera"]) as viewer:
        assert viewer.get(f"/api/patients/{pid}").status_code == 404
    with server.client(t["carla"]) as owner:
        assert owner.post(f"/api/patients/{pid}/access",
                          json={"username": "vera"}).status_code == 204
    with server.client(t["vera"]) as viewer:
        assert viewer.get(f"/api/patients/{pid}").status_code == 200
        assert viewer.get(f"/api/sessions/{sid}").status_code == 200
        assert viewer.get("/api/users/me").json() == {"username": "vera", "role": "viewer"}
        assert viewer.post(f"/api/sessions/{sid}/stop").status_code == 403
        assert viewer.put(f"/api/patients/{pid}/rig", json={}).status_code == 403
        assert viewer.post("/api/patients", json={"name": "x"}).status_code == 403
        assert viewer.post(f"/api/sessions/{sid}/share").status_code == 403
    with server.client(t["admin"]) as admin:
        assert admin.get(f"/api/patients/{pid}").status_code == 200


def test_share_link_opens_one_session_read_only_until_revoked(
        server: AnyServer, world: dict[str, Any]) -> None:
    t, pid, sid = world["tokens"], world["patient"]["id"], world["session"]["id"]
    with server.client(t["carla"]) as owner:
        assert owner.patch(f"/api/sessions/{sid}", json={"notes": "pain at 60°"}).status_code \
            == 200
        assert owner.get(f"/api/sessions/{sid}").json()["notes"] == "pain at 60°"
        r = owner.post(f"/api/sessions/{sid}/share", json={"expires_in_minutes": 30})
        assert r.status_code == 201, r.text
        share = r.json()
    assert share["url"].endswith(f"/view/{share['token']}")
    with server.client() as anyone:  # the link itself, as a browser opens it
        assert anyone.get(share["url"]).status_code == 200
    with server.client(t["carla"]) as owner:  # another session of the same clinician
        other = owner.post("/api/patients", json={"name": "Other"}).json()
        rig = owner.get(f"/api/patients/{pid}").json()["rig"]
        owner.put(f"/api/patients/{other['id']}/rig", json=rig)
    with server.client(share["token"]) as guest:
        seen = guest.get(f"/api/sessions/{sid}")
        assert seen.status_code == 200 and seen.json()["notes"] == ""  # not the clinician's
        assert guest.get(f"/api/sessions/{sid}/report").status_code == 401
        assert guest.get(f"/api/patients/{other['id']}").status_code == 401
        assert guest.get(f"/api/patients/{pid}").status_code == 401
        assert guest.get(f"/api/sessions/{sid}/export").status_code == 401
        assert guest.post(f"/api/sessions/{sid}/stop").status_code == 401
        assert guest.get("/api/patients").status_code == 401
    path = (f"/api/sessions/{sid}/stream?token={share['token']}")
    with server.connect(path) as ws:
        got = [json.loads(ws.recv(10)) for _ in range(5)]
        assert any("seq" in m for m in got)
        with server.client(t["carla"]) as owner:
            assert owner.delete(f"/api/shares/{share['id']}").status_code == 204
        with pytest.raises(ConnectionClosed):  # disconnected at once
            for _ in range(10000):
                ws.recv(10)
    with server.client(share["token"]) as guest:
        assert guest.get(f"/api/sessions/{sid}").status_code == 401
    with server.client() as anyone:
        assert anyone.get(share["url"]).status_code == 401
    with pytest.raises(InvalidStatus) as refused:  # a new viewer is refused at the handshake
        server.connect(path).close()
    assert refused.value.response.status_code == 401


def test_expired_share_is_refused(server: AnyServer, world: dict[str, Any]) -> None:
    """An expiry in the past cannot be asked for, so age one in the database."""
    sid = world["session"]["id"]
    with server.client(world["tokens"]["carla"]) as owner:
        share = owner.post(f"/api/sessions/{sid}/share", json={"expires_in_minutes": 1}).json()
        assert owner.post(f"/api/sessions/{sid}/share",
                          json={"expires_in_minutes": 0}).status_code == 422
    expire_share(server, share["id"])
    with server.client(share["token"]) as guest:
        assert guest.get(f"/api/sessions/{sid}").status_code == 401


def test_logins_are_rate_limited(server: AnyServer, world: dict[str, Any]) -> None:
    with server.client() as anyone:
        codes = [anyone.post("/api/auth/token",
                             data={"username": "chris", "password": "wrong"}).status_code
                 for _ in range(7)]
        assert codes[:5] == [401] * 5 and codes[5:] == [429, 429]
        r = anyone.post("/api/auth/token", data={"username": "chris", "password": "password-chris"})
        assert r.status_code == 429  # even the right password waits out the window


def test_audit_log_records_reads_and_refuses_rewrites(server: AnyServer,
                                                      world: dict[str, Any]) -> None:
    from sqlalchemy import text
    from sqlalchemy.exc import DBAPIError
    engine = database(server)
    with engine.connect() as conn:
        rows = conn.execute(text("SELECT actor, action, target FROM audit_log")).all()
    actors = {(a, act) for a, act, _ in rows}
    assert ("vera", "read") in actors and ("carla", "share") in actors
    assert ("chris", "login_failed") in actors and ("carla", "grant") in actors
    assert ("carla", "start") in actors and ("admin", "create") in actors
    assert any(a.startswith("share:") and act == "watch" for a, act in actors)
    assert any(target == f"patient:{world['patient']['id']}" for _, _, target in rows)
    for statement in ("UPDATE audit_log SET actor = 'nobody'", "DELETE FROM audit_log"):
        with pytest.raises(DBAPIError), engine.begin() as conn:
            conn.execute(text(statement))
    with engine.connect() as conn:
        assert conn.execute(text("SELECT count(*) FROM audit_log")).scalar_one() >= len(rows)
        assert conn.execute(text("SELECT count(*) FROM audit_log WHERE actor = 'nobody'")
                            ).scalar_one() == 0
    engine.dispose()
    with server.client(world["tokens"]["carla"]) as owner:
        assert owner.post(f"/api/sessions/{world['session']['id']}/stop").status_code == 200
