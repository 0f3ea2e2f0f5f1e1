"""The fast tier's browser test: in headless Chromium against a real server, a clinician logs
in, creates a patient and opens the patient's page, and no page logs a JavaScript error. The
slow tier walks a whole clinic day through the pages."""

from __future__ import annotations

from typing import Any

from tests.server.live_server import LiveServer
from tests.web.browser import Errors, log_in, needs_chromium, sync_api

pytestmark = needs_chromium


def test_log_in_and_create_a_patient(server: LiveServer, browser: Any) -> None:
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    page = ctx.new_page()
    errors = Errors(page)
    log_in(page, server)
    page.get_by_label("Name").fill("Ada Smoke")
    page.get_by_role("button", name="Create patient").click()
    sync_api.expect(page.get_by_role("heading", name="Ada Smoke")).to_be_visible()
    assert "/patients/" in page.url
    errors.check()
    ctx.close()
