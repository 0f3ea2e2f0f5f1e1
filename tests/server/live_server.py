"""A real MagHand server in a subprocess (uvicorn on a free port), on SQLite or PostgreSQL."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import Any

import httpx
import pytest
from websockets.sync.client import ClientConnection, connect

ROOT = Path(__file__).resolve().parents[2]
ADMIN = ("admin", "admin-password-1")
#: the simulated glove and login limit every API test's server runs with (a 3x clock, four
#: sensors, a magnet on the index)
SIM_SETTINGS: dict[str, Any] = {"sim_speed": 3, "sim_sensors": 4, "sim_fingers": "index",
                                "login_attempts": 5}
POSTGRES_ADMIN_URL = os.environ.get("MAGHAND_TEST_POSTGRES",
                                    "postgresql://postgres@127.0.0.1:5432/postgres")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def postgres_available() -> bool:
    try:
        import psycopg
        with psycopg.connect(POSTGRES_ADMIN_URL, connect_timeout=3):
            return True
    except Exception:
        return False


def new_postgres_database() -> str:
    """A fresh, empty database on the test server; its SQLAlchemy URL."""
    import psycopg
    name = f"maghand_test_{uuid.uuid4().hex[:12]}"
    with psycopg.connect(POSTGRES_ADMIN_URL, autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    base = POSTGRES_ADMIN_URL.rsplit("/", 1)[0].replace("postgresql://", "postgresql+psycopg://")
    return f"{base}/{name}"


def database_url(backend: str) -> str | None:
    """None for SQLite (the server's own file), else a fresh PostgreSQL database; skips the
    test where no PostgreSQL server answers."""
    if backend == "sqlite":
        return None
    if not postgres_available():
        pytest.skip("no PostgreSQL server answers (set MAGHAND_TEST_POSTGRES; CI starts one)")
    return new_postgres_database()


class LiveServer:
    def __init__(self, data_dir: Path, database_url: str | None, **settings: Any) -> None:
        self.data_dir, self.database_url = data_dir, database_url
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.env = {**os.environ, "MAGHAND_DATA_DIR": str(data_dir),
                    "MAGHAND_ADMIN_USER": ADMIN[0], "MAGHAND_ADMIN_PASSWORD": ADMIN[1],
                    **{f"MAGHAND_{k.upper()}": str(v)
                       for k, v in {**SIM_SETTINGS, **settings}.items()}}
        if database_url:
            self.env["MAGHAND_DATABASE_URL"] = database_url
        self.proc: subprocess.Popen[bytes] | None = None
        self.log = data_dir / "server.log"

    def start(self) -> LiveServer:
        self.data_dir.mkdir(parents=True, exist_ok=True)
        out = self.log.open("ab")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "server.cli", "serve", "--port", str(self.port)],
            cwd=ROOT, env=self.env, stdout=out, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"the server exited: {self.log.read_text()[-3000:]}")
            try:
                if httpx.get(self.url + "/api/health", timeout=1).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        raise RuntimeError(f"the server did not start: {self.log.read_text()[-3000:]}")

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc = None

    def kill(self) -> None:
        """SIGKILL: no shutdown handler runs."""
        assert self.proc is not None
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()
        self.proc = None

    def token(self, username: str = ADMIN[0], password: str = ADMIN[1]) -> str:
        r = httpx.post(self.url + "/api/auth/token",
                       data={"username": username, "password": password}, timeout=30)
        assert r.status_code == 200, r.text
        return str(r.json()["access_token"])

    def client(self, token: str | None = None) -> httpx.Client:
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        return httpx.Client(base_url=self.url, headers=headers, timeout=120)

    def ws_url(self, path: str) -> str:
        return f"ws://127.0.0.1:{self.port}{path}"

    def connect(self, path: str) -> ClientConnection:
        """A WebSocket on `path` (websockets' sync client)."""
        return connect(self.ws_url(path))
