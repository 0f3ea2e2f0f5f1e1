"""Fixtures: the server the API tests talk to. Each test runs on the app in this process
(TestClient, SQLite: the fast tier) and, in the slow tier, on a real uvicorn subprocess on
SQLite and on PostgreSQL where a server answers (CI always has one: `.ci/run` starts it)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.server.in_process import AnyServer, InProcessServer
from tests.server.live_server import LiveServer, database_url

#: the database backends a real server runs on; both in the slow tier
BACKENDS = [pytest.param("sqlite", marks=pytest.mark.slow),
            pytest.param("postgresql", marks=pytest.mark.slow)]


#: the in-process app's simulated glove: its clock ten times real time (a real server's runs at
#: three); a module whose viewers must keep up with every pose sets IN_PROCESS_GLOVE to fewer
#: frames per second as well (a viewer's queue holds fanout.QUEUE_SIZE poses)
IN_PROCESS_GLOVE: dict[str, float] = {"sim_speed": 10}


@pytest.fixture(scope="module", params=["in-process", *BACKENDS])
def server(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
           ) -> Iterator[AnyServer]:
    """A server shared by the tests of one module: in process, or real on each backend."""
    folder = tmp_path_factory.mktemp(f"server-{request.param}")
    srv: AnyServer
    if request.param == "in-process":
        srv = InProcessServer(folder, None, **{**IN_PROCESS_GLOVE,
                                               **getattr(request.module, "IN_PROCESS_GLOVE", {})}
                              ).start()
    else:
        srv = LiveServer(folder, database_url(request.param)).start()
    yield srv
    srv.stop()


@pytest.fixture(scope="module", params=BACKENDS)
def live_server(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
                ) -> Iterator[LiveServer]:
    """A real server for what only a socket shows (the 3D view's proxy), on each backend."""
    live = LiveServer(tmp_path_factory.mktemp(f"live-{request.param}"),
                      database_url(request.param)).start()
    yield live
    live.stop()


@pytest.fixture()
def fresh_server(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[LiveServer]:
    """A real server of its own (for tests that kill or restart it); backend from the test's
    `backend` parameter."""
    backend = getattr(request, "param", "sqlite")
    live = LiveServer(tmp_path / "data", database_url(backend))
    yield live
    live.stop()
