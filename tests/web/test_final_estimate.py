"""The report page right after Stop: it says it shows the live poses and why they are fewer
than the frames, shows the final estimate's progress as a bar, and switches to the final
estimate when it is done, without a reload."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from tests.server.flow import live_session, new_patient, wait_until
from tests.server.live_server import LiveServer
from tests.web.browser import Errors, log_in, needs_chromium, shot, sync_api

pytestmark = [needs_chromium, pytest.mark.slow]


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """The glove's clock at 30 × real time: five minutes of session in ten seconds, whose
    final estimate runs for a few seconds."""
    srv = LiveServer(tmp_path_factory.mktemp("web-final") / "d", None, sim_speed=30).start()
    yield srv
    srv.stop()


def test_report_shows_progress_then_the_final_estimate_without_reload(
        server: LiveServer, browser: Any) -> None:
    page = browser.new_page()
    errors = Errors(page)
    log_in(page, server)
    with server.client(server.token()) as c:
        patient = new_patient(c, "Long Session")
        sid = live_session(c, patient["id"])
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["frame_count"] > 30000)
        assert c.post(f"/api/sessions/{sid}/stop").status_code == 200
        page.evaluate("window.__sameDocument = true")  # gone if the page reloads
        page.goto(server.url + f"/#/report/{sid}")
        status = page.locator("#estimate-status")
        sync_api.expect(status.locator("[data-poses=live]")).to_have_text("the live poses")
        sync_api.expect(page.locator("#final-progress")).to_be_visible()
        shot(page, "report-final-progress")
        session = c.get(f"/api/sessions/{sid}").json()
    if session["live_skipped"]:  # the live estimate fell behind a glove at 30 × real time
        sync_api.expect(page.locator("#frames-note")).to_contain_text(
            f"{session['live_skipped']} were skipped while the live estimate fell behind")
    # the bar moves while the estimate runs (30 000 frames: several seconds), percent beside it
    page.wait_for_function("() => { const p = document.querySelector('#final-progress');"
                           " return p !== null && p.value > 0; }", timeout=60_000)
    sync_api.expect(page.locator("#final-progress-text")).to_contain_text("%")
    sync_api.expect(status.locator("[data-poses=final]")).to_contain_text(
        "the final estimate", timeout=120_000)
    sync_api.expect(page.locator("#final-progress")).to_have_count(0)
    assert page.evaluate("window.__sameDocument") is True
    sync_api.expect(page.get_by_text("final poses")).to_be_visible()
    errors.check()
