"""The server's layers, read from its imports: the domain (services, live sessions, jobs,
devices, storage) does not speak HTTP — it raises server.errors, and only server/api/, the 3D
view's routes and the app turn those into status codes."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.imports import ROOT, imported, sources

SERVER = ROOT / "server"
DOMAIN = [p for folder in ("services", "live", "jobs", "devices", "storage")
          for p in sources(SERVER / folder)] + [SERVER / "wizards.py", SERVER / "reports.py"]


@pytest.mark.parametrize("path", DOMAIN, ids=lambda p: str(p.relative_to(SERVER)))
def test_the_domain_does_not_speak_http(path: Path) -> None:
    names = imported(path)
    assert not any(n == "fastapi" or n.startswith(("fastapi.", "starlette", "server.api"))
                   for n in names), sorted(names)


def test_the_check_sees_imports() -> None:
    """The parse finds what a route module imports (a check that finds nothing passes)."""
    names = imported(SERVER / "api" / "sessions.py")
    assert "fastapi" in names and any(n.startswith("server.services") for n in names)
