"""Settings that choose what the server exposes: the folder of pages it serves."""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from server.settings import Settings


def test_an_empty_web_dir_means_the_default(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MAGHAND_WEB_DIR", "")
    assert Settings().web_dir is None
    monkeypatch.setenv("MAGHAND_WEB_DIR", "/opt/pages")
    assert Settings().web_dir == Path("/opt/pages")


def test_a_folder_without_pages_is_never_served(tmp_path: Path) -> None:
    """A web dir pointing at the data folder (say) must not hand out its database or key."""
    data = tmp_path / "data"
    data.mkdir()
    (data / "secret.key").write_text("signing key")
    app = create_app(Settings(data_dir=data, web_dir=data))
    with TestClient(app) as client:
        assert client.get("/secret.key").status_code == 404
        assert client.get("/api/health").json() == {"status": "ok"}
    pages = tmp_path / "pages"
    pages.mkdir()
    (pages / "index.html").write_text("<!doctype html><title>pages</title>")
    with TestClient(create_app(Settings(data_dir=data, web_dir=pages))) as client:
        assert "<title>pages</title>" in client.get("/").text
