"""The MagHand app in this process: built with its own Settings and driven by FastAPI's
TestClient, with the same surface as LiveServer (client, token, connect, data_dir,
database_url) so the API's rules run without a server subprocess.

TestClient runs the app's lifespan (migrations, first admin, devices, the simulated glove) on
one event loop in a thread of its own; every client and WebSocket made here shares that loop.
"""

from __future__ import annotations

import contextlib
import queue
import threading
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol

from fastapi.testclient import TestClient
from starlette.testclient import WebSocketDenialResponse, WebSocketTestSession
from starlette.websockets import WebSocketDisconnect
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.frames import Close
from websockets.http11 import Response

from server.app import create_app
from server.settings import Settings
from tests.server.live_server import ADMIN, SIM_SETTINGS, LiveServer

BASE_URL = "http://testserver"


class _SharedLoopClient(TestClient):
    """A TestClient that sends on the running app's loop; entering and leaving it does not
    start or stop the app (the InProcessServer owns the lifespan)."""

    def __init__(self, owner: TestClient, headers: dict[str, str], timeout: float) -> None:
        super().__init__(owner.app, base_url=BASE_URL, headers=headers, follow_redirects=False)
        self.portal, self.timeout = owner.portal, timeout

    def __enter__(self) -> _SharedLoopClient:
        return self

    def __exit__(self, *exc: object) -> None:
        return None


class InProcessConnection:
    """A WebSocket to the in-process app with the part of websockets' sync Connection the
    tests use: recv(timeout) → str, send(str | bytes), close(), a context manager. A closed
    stream raises websockets' ConnectionClosed, as a real server's would."""

    _CLOSED = object()

    def __init__(self, session: WebSocketTestSession) -> None:
        self._session = session
        self._messages: queue.Queue[Any] = queue.Queue()
        self._close: Close | None = None
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        """Move every message the app sends into the queue (receive() blocks without a
        timeout, so it runs here); the end of the stream is the _CLOSED sentinel."""
        while True:
            try:
                message = self._session.receive()
            except Exception:
                self._messages.put(self._CLOSED)
                return
            if message["type"] == "websocket.close":
                self._close = Close(message.get("code", 1000), message.get("reason") or "")
                self._messages.put(self._CLOSED)
                return
            self._messages.put(message.get("text", message.get("bytes")))

    def recv(self, timeout: float | None = None) -> Any:
        try:
            message = self._messages.get(timeout=timeout)
        except queue.Empty:
            raise TimeoutError(f"no message within {timeout} s") from None
        if message is self._CLOSED:
            self._messages.put(self._CLOSED)  # every later recv fails too
            raise ConnectionClosed(self._close, None)
        return message

    def __iter__(self) -> Iterator[Any]:
        """Every message until the stream closes (as websockets' Connection iterates)."""
        while True:
            try:
                yield self.recv()
            except ConnectionClosed:
                return

    def send(self, message: str | bytes) -> None:
        if self._close is not None:
            raise ConnectionClosed(self._close, None)
        if isinstance(message, bytes):
            self._session.send_bytes(message)
        else:
            self._session.send_text(message)

    def close(self) -> None:
        with contextlib.suppress(Exception):  # the app may have ended the stream already
            self._session.__exit__(None, None, None)
        self._reader.join(5)

    def __enter__(self) -> InProcessConnection:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _refused(status: int, headers: Headers | None = None, body: bytes = b"") -> InvalidStatus:
    return InvalidStatus(Response(status, "refused", headers or Headers(), body))


class InProcessServer:
    """The app on its own Settings (data folder, the simulated glove of the API tests, an
    optional database URL), served by TestClient in this process."""

    url = BASE_URL

    def __init__(self, data_dir: Path, database_url: str | None, **settings: Any) -> None:
        self.data_dir, self.database_url = data_dir, database_url
        values: dict[str, Any] = {**SIM_SETTINGS, **settings}
        self.settings = Settings(data_dir=data_dir, database_url=database_url,
                                 admin_user=ADMIN[0], admin_password=ADMIN[1], **values)
        self.app = create_app(self.settings)
        #: as LiveServer's httpx clients: a redirect is an answer, not followed
        self._client = TestClient(self.app, base_url=BASE_URL, follow_redirects=False)

    def start(self) -> InProcessServer:
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self._client.__enter__()
        return self

    def stop(self) -> None:
        self._client.__exit__(None, None, None)

    def client(self, token: str | None = None, timeout: float = 120) -> TestClient:
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        return _SharedLoopClient(self._client, headers, timeout)

    def token(self, username: str = ADMIN[0], password: str = ADMIN[1]) -> str:
        r = self._client.post("/api/auth/token", data={"username": username, "password": password})
        assert r.status_code == 200, r.text
        return str(r.json()["access_token"])

    def connect(self, path: str) -> InProcessConnection:
        """A WebSocket on `path`; a refused handshake raises websockets' InvalidStatus with
        the status a real server answers (the app's denial, or 403 when closed unaccepted)."""
        session = self._client.websocket_connect(path)
        try:
            session.__enter__()
        except WebSocketDenialResponse as denial:
            raise _refused(denial.status_code, Headers(denial.headers.multi_items()),
                           denial.content) from None
        except WebSocketDisconnect:
            raise _refused(403) from None
        return InProcessConnection(session)


#: what the API tests run against: the app in process or a real server
AnyServer = InProcessServer | LiveServer


class Socket(Protocol):
    """What the tests use of a WebSocket, in process or to a real server."""

    def recv(self, timeout: float | None = None) -> Any: ...

    def send(self, message: str | bytes) -> None: ...

    def close(self) -> None: ...

    def __iter__(self) -> Iterator[Any]: ...
