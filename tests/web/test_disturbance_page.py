"""The live page in a real browser while steel is brought near the simulated glove: a banner
says so while it lasts, its stretch is shaded on the plots, the live range of motion leaves it
out, and its start and end are logged; a share view opened meanwhile shows the banner too; a
session without its calibrations shows the misfit warning; no JavaScript error."""

from __future__ import annotations

from typing import Any

import pytest

from tests.server.flow import calibrated_patient, live_session, new_patient
from tests.server.live_server import LiveServer
from tests.web.browser import Errors, log_in, needs_chromium, shot, sync_api

pytestmark = [needs_chromium, pytest.mark.slow]
#: the shade's colour and alpha on the canvas (rgba(231, 111, 81, 0.18); the canvas itself is
#: transparent, its white is the page's)
SHADE = (231, 111, 81, 46)


def shaded_pixels(page: Any, selector: str) -> int:
    """The canvas pixels of the shade's colour (a grid line or a curve over it changes it)."""
    return int(page.eval_on_selector(selector, """(c, [r, g, b, a]) => {
        const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
        let n = 0;
        for (let i = 0; i < d.length; i += 4)
          if (Math.abs(d[i] - r) <= 6 && Math.abs(d[i + 1] - g) <= 6 && Math.abs(d[i + 2] - b) <= 6
              && Math.abs(d[i + 3] - a) <= 4) n++;
        return n; }""", list(SHADE)))


def test_the_live_page_shows_a_disturbance(server: LiveServer, browser: Any) -> None:
    c = server.client(server.token())
    patient = calibrated_patient(c)
    session_id = live_session(c, patient["id"])
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    page = ctx.new_page()
    errors = Errors(page)
    log_in(page, server)
    page.goto(f"{server.url}/#/live/{session_id}")
    sync_api.expect(page.locator("#live-state")).to_have_text("live")
    plot = 'canvas[data-finger="index"]'
    page.wait_for_selector(plot)
    banner = page.locator("#disturbance")
    sync_api.expect(banner).to_be_hidden()
    page.wait_for_timeout(1500)  # the detector's baseline: the first second of the session
    assert shaded_pixels(page, plot) == 0

    assert c.post("/api/devices/sim/simulate", json={"disturbance_uT": 100}).status_code == 204
    sync_api.expect(banner).to_be_visible()
    sync_api.expect(banner).to_contain_text("Magnetic disturbance")
    sync_api.expect(page.locator('#events [data-event="disturbance"]')).to_have_count(1)
    sync_api.expect(page.locator(plot)).to_have_attribute("data-disturbed", "1")
    page.wait_for_timeout(1000)
    assert shaded_pixels(page, plot) > 500
    # the filter bends the fingers to their bounds meanwhile: the live ROM does not take them
    rom = page.locator('[data-joint="index.mcp"]').text_content() or ""
    shot(page, "live-disturbance")
    # a colleague who opens a share link meanwhile is told at once (the subscribed message)
    share = c.post(f"/api/sessions/{session_id}/share", json={}).json()["url"]
    viewer = ctx.new_page()
    viewer_errors = Errors(viewer)
    viewer.goto(share if share.startswith("http") else server.url + share)
    sync_api.expect(viewer.locator("#disturbance")).to_be_visible()
    sync_api.expect(viewer.locator("#disturbance")).to_contain_text("Magnetic disturbance")

    assert c.post("/api/devices/sim/simulate", json={"disturbance_uT": 0}).status_code == 204
    sync_api.expect(banner).to_be_hidden()
    sync_api.expect(viewer.locator("#disturbance")).to_be_hidden()
    viewer_errors.check()
    sync_api.expect(page.locator('#events [data-event="disturbance-end"]')).to_have_count(1)
    sync_api.expect(page.locator('#events [data-event="disturbance-end"]')).to_contain_text(
        "left out")
    assert float(rom.split("–")[0]) > -10.0, f"a hyperextension from the steel: {rom}"
    assert c.post(f"/api/sessions/{session_id}/stop").status_code == 200

    # no calibration at all: the model fits nothing, the page says what to redo
    uncalibrated = live_session(c, new_patient(c, "Uncalibrated Browser")["id"])
    page.goto(f"{server.url}/#/live/{uncalibrated}")
    warning = page.locator("#misfit-warning")
    sync_api.expect(warning).to_be_visible()
    sync_api.expect(warning).to_contain_text("the calibration fits poorly")
    sync_api.expect(warning).to_have_attribute("data-culprit", "offsets")
    sync_api.expect(page.locator("#disturbance")).to_be_hidden()
    assert c.post(f"/api/sessions/{uncalibrated}/stop").status_code == 200
    errors.check()
    ctx.close()
