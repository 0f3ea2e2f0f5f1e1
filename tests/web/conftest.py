"""The browser every web test module shares: Debian's Chromium, headless, one per module."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from tests.server.live_server import LiveServer
from tests.web.browser import ARGS, CHROMIUM, sync_api

# Playwright's assertions wait 5 s by default. The pages answer within a second, but with the
# machine's two cores busy elsewhere (a benchmark beside the suite) the 3D view's websocket and
# a page's first fetch were seen taking longer, and two tests failed. Wait up to 20 s.
sync_api.expect.set_options(timeout=20_000)


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """A real server on SQLite with the simulated glove, one per module (a module that needs
    other settings defines its own)."""
    srv = LiveServer(tmp_path_factory.mktemp("web") / "d", None).start()
    yield srv
    srv.stop()
