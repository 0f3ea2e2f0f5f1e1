"""POST /api/users/me/password (docs/api.md): one's own password changes after the current
one is checked; every token the user had ends at once, the caller gets a new one; a wrong
current password is refused (403) and counted like a failed login (429 after too many)."""

from __future__ import annotations

from tests.server.in_process import AnyServer

ROUTE = "/api/users/me/password"


def _user(server: AnyServer, name: str, password: str) -> None:
    with server.client(server.token()) as c:
        r = c.post("/api/users", json={"username": name, "password": password,
                                       "role": "clinician"})
        assert r.status_code == 201, r.text


def test_a_new_password_ends_every_older_token(server: AnyServer) -> None:
    _user(server, "pat", "old-password-1")
    first, second = server.token("pat", "old-password-1"), server.token("pat", "old-password-1")
    with server.client(first) as c:
        r = c.post(ROUTE, json={"current_password": "old-password-1",
                                "new_password": "new-password-2"})
        assert r.status_code == 200, r.text
        fresh = r.json()["access_token"]
        assert r.json()["token_type"] == "bearer" and fresh not in (first, second)
        assert c.get("/api/users/me").status_code == 401  # this request's token ended too
    for ended in (first, second):
        with server.client(ended) as c:
            assert c.get("/api/patients").status_code == 401
    with server.client(fresh) as c:
        assert c.get("/api/users/me").json()["username"] == "pat"
    server.token("pat", "new-password-2")  # the new password logs in
    with server.client() as c:
        r = c.post("/api/auth/token", data={"username": "pat", "password": "old-password-1"})
        assert r.status_code == 401  # the old one no longer does


def test_a_wrong_current_password_changes_nothing(server: AnyServer) -> None:
    _user(server, "quinn", "quinn-password-1")
    token = server.token("quinn", "quinn-password-1")
    with server.client(token) as c:
        r = c.post(ROUTE, json={"current_password": "not-it", "new_password": "whatever-123"})
        assert r.status_code == 403 and "current password" in r.json()["detail"]
        r = c.post(ROUTE, json={"current_password": "quinn-password-1", "new_password": "short"})
        assert r.status_code == 422 and "new_password" in r.json()["detail"]
        r = c.post(ROUTE, json={"current_password": "quinn-password-1",
                                "new_password": "quinn-password-1"})
        assert r.status_code == 422
        assert c.get("/api/users/me").status_code == 200  # the token still works
    server.token("quinn", "quinn-password-1")  # and so does the password
    with server.client() as c:
        assert c.post(ROUTE, json={"current_password": "x",
                                   "new_password": "y" * 10}).status_code == 401


def test_guessing_the_current_password_is_limited(server: AnyServer) -> None:
    _user(server, "rene", "rene-password-1")
    with server.client(server.token("rene", "rene-password-1")) as c:
        codes = [c.post(ROUTE, json={"current_password": f"guess-{i}",
                                     "new_password": "rene-password-2"}).status_code
                 for i in range(6)]
        assert codes[:5] == [403] * 5 and codes[5] == 429, codes
        # locked out: even the right password waits
        r = c.post(ROUTE, json={"current_password": "rene-password-1",
                                "new_password": "rene-password-2"})
        assert r.status_code == 429 and "Retry-After" in r.headers
