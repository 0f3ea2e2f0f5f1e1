"""The fast tier's browser test: in headless Chromium against a real server, the menu is hidden
until a clinician logs in, who creates a patient, opens the patient's page and logs out (the
menu and the name go), and no page logs a JavaScript error. The slow tier walks a whole clinic
day through the pages."""

from __future__ import annotations

from typing import Any

from tests.server.live_server import LiveServer
from tests.web.browser import Errors, log_in, needs_chromium, sync_api

pytestmark = needs_chromium


def test_log_in_and_create_a_patient(server: LiveServer, browser: Any) -> None:
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    page = ctx.new_page()
    errors = Errors(page)
    page.goto(server.url + "/#/login")
    sync_api.expect(page.get_by_label("Username")).to_be_visible()
    sync_api.expect(page.get_by_role("button", name="Log out")).to_be_hidden()  # no menu yet
    log_in(page, server)
    sync_api.expect(page.get_by_role("button", name="Log out")).to_be_visible()
    sync_api.expect(page.locator("#who")).to_contain_text("admin")
    page.get_by_label("Name").fill("Ada Smoke")
    page.get_by_role("button", name="Create patient").click()
    sync_api.expect(page.get_by_role("heading", name="Ada Smoke")).to_be_visible()
    assert "/patients/" in page.url
    page.get_by_role("button", name="Log out").click()
    sync_api.expect(page.get_by_label("Username")).to_be_visible()
    sync_api.expect(page.get_by_role("button", name="Log out")).to_be_hidden()
    assert page.locator("#who").text_content() == ""  # nobody's name stays on the page
    errors.check()
    ctx.close()
