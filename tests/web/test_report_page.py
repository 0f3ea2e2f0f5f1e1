"""The report page in Chromium on a stored session with known poses and sd: ab/adduction as
radial/ulnar deviation, the session's duration, DIP marked derived, each extreme with its
uncertainty (and its whisker on the bar), the left-out disturbance and link drop, the change
since the previous session, notes saved from the page; no JavaScript or console error."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
import pytest

from tests.server.flow import new_patient
from tests.server.live_server import LiveServer
from tests.server.stored import hand_angles, store_session
from tests.web.browser import Errors, log_in, needs_chromium, shot, sync_api

pytestmark = [needs_chromium, pytest.mark.slow]
DAY = datetime(2026, 3, 2, 9, 0, tzinfo=UTC)


def stored_sessions(server: LiveServer) -> str:
    """A patient, a first session to MCP 60°, and a second one a week later to MCP 75° with
    sd 1.5°, 2.4 s of disturbance at 00:10 and a 1 s link drop at 00:20."""
    patient = new_patient(server.client(server.token()), "Ada Report")
    t = np.arange(0.0, 40.0, 0.02)
    store_session(server, patient["id"], DAY, t, hand_angles(t, (0.0, 60.0), (0.0, 80.0)),
                  np.full((t.size, 4, 4), 1.5))
    status = np.where((t >= 10.0) & (t < 12.4 - 1e-9), "disturbed", "converged")
    keep = ~((t >= 20.0) & (t < 21.0))
    second = store_session(server, patient["id"], DAY + timedelta(days=7), t[keep],
                           hand_angles(t, (0.0, 75.0), (0.0, 90.0))[keep],
                           np.full((int(keep.sum()), 4, 4), 1.5), list(status[keep]),
                           np.arange(t.size)[keep])
    return second


def test_the_report_page(server: LiveServer, browser: Any) -> None:
    sid = stored_sessions(server)
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    page = ctx.new_page()
    errors = Errors(page)
    log_in(page, server)
    page.goto(f"{server.url}/#/report/{sid}")
    expect = sync_api.expect
    expect(page.get_by_role("heading", name="Range of motion report — Ada Report")).to_be_visible()
    expect(page.locator("#session-facts")).to_contain_text("duration 00:40")
    expect(page.locator("#sign-convention")).to_contain_text("radial deviation (towards the thumb)")
    abd = page.locator('[data-rom="index.abd"]')
    expect(abd.locator("th")).to_have_text("Ab/adduction")
    expect(abd.locator(".straight")).to_contain_text("radial deviation 6.0° (±3.0°)")
    expect(page.locator('[data-rom="index.dip"] th')).to_contain_text("derived: 2/3 of PIP")
    mcp = page.locator('[data-rom="index.mcp"]')
    expect(mcp.locator(".range")).to_have_text("0.0° (±3.0°) to 75.0° (±3.0°)")
    expect(mcp.locator(".straight")).to_contain_text("reaches straight: 0° (±3.0°)")
    assert mcp.locator(".bar .whisker").count() == 2
    expect(page.locator('[data-finger="index"] .tam')).to_contain_text("DIP derived")
    gone = page.locator("#left-out")
    expect(gone.locator(".summary")).to_have_text(
        "3.4 s left out: magnetic disturbance at 00:10–00:12, no frames (link lost or frames "
        "skipped) at 00:20–00:21")
    assert gone.locator(".timeline .gone").count() == 2
    since = page.locator('#since-last [data-finger="index"]')
    expect(since).to_contain_text("+15.0°")
    assert since.locator("td.changed").count() >= 1  # beyond its uncertainty: bold
    shot(page, "report-uncertainty")
    page.get_by_label("Session notes").fill("Pain at full fist, 3/10.")
    page.get_by_role("button", name="Save notes").click()
    expect(page.get_by_text("Notes saved.")).to_be_visible()
    assert server.client(server.token()).get(f"/api/sessions/{sid}").json()["notes"] == \
        "Pain at full fist, 3/10."
    errors.check()
    ctx.close()
