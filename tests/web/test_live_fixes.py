"""Issue 33's bugs of the live page, the share page, the devices page and the 3D hand, each
as a therapist met it, in a real browser against a real server: device events and marks on
one clock (the stream's), plots with a time axis, whole mark labels and a break at a gap, the
device's real state while it records, the 3D hand framed from above with a device-lost
notice and full screen, a share page that shows earlier marks and forgets the patient once
revoked, and a warning before logging out while a session records."""

from __future__ import annotations

import json
import re
from typing import Any

import pytest

from server.viewer.bridge import LOST_TITLE
from tests.server.flow import live_session, new_patient, wait_until
from tests.server.live_server import LiveServer
from tests.web.browser import (
    Errors,
    drawn_box,
    hand_region,
    log_in,
    needs_chromium,
    open_3d_view,
    sync_api,
)

pytestmark = [needs_chromium, pytest.mark.slow]
LONG_MARK = "pain at full flexion, asked to rest a moment"
TIMED = re.compile(r"^\d+(\.\d+)?$")  # an event's stream time, once the page knows it


def _stream_t(server: LiveServer, sid: str) -> float:
    """The session's stream time now (s): its frames at the glove's 100 Hz."""
    frames = server.client(server.token()).get(f"/api/sessions/{sid}").json()["frame_count"]
    return float(frames) / 100.0


def test_live_page_clock_plots_3d_view_devices_and_logout(server: LiveServer,
                                                          browser: Any) -> None:
    c = server.client(server.token())
    patient = new_patient(c, "Ada Live")
    sid = live_session(c, patient["id"])
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    page = ctx.new_page()
    page.set_default_timeout(60_000)
    errors = Errors(page)
    try:
        # the page opens 20 s of stream time after the session began
        wait_until(lambda: _stream_t(server, sid) > 20.0)
        log_in(page, server)
        page.goto(f"{server.url}/#/live/{sid}")
        sync_api.expect(page.locator("#live-state")).to_have_text("live")

        # marks and device events count from the session's start, not from the page load
        view = open_3d_view(page)
        assert c.post("/api/devices/sim/simulate", json={"drop_s": 4.0}).status_code == 204
        lost = page.locator('#events [data-event="device_lost"]')
        sync_api.expect(lost).to_have_attribute("data-t", TIMED)
        # the 3D view says so too (viser's own badge keeps saying "Connected": its link)
        frame = page.frame_locator("iframe.viewer")
        sync_api.expect(frame.get_by_text(LOST_TITLE)).to_be_visible()
        resumed = page.locator('#events [data-event="device_resumed"]')
        sync_api.expect(resumed).to_have_attribute("data-t", TIMED)
        sync_api.expect(frame.get_by_text(LOST_TITLE)).to_have_count(0)
        t_lost = float(lost.get_attribute("data-t") or 0)
        t_resumed = float(resumed.get_attribute("data-t") or 0)
        # page-load times would be a few seconds; the session had run 20 s when it opened
        assert 20.0 < t_lost < t_resumed < t_lost + 30.0, (t_lost, t_resumed)

        # the line breaks where the poses of the drop are missing
        plot = page.locator('canvas[data-finger="index"]')
        sync_api.expect(plot).to_have_attribute("data-breaks", re.compile(r"^[1-9]"))

        page.get_by_label("Event").fill(LONG_MARK)
        page.get_by_role("button", name="Mark an event").click()
        mark = page.locator(f'#marks [data-mark="{LONG_MARK}"]')
        sync_api.expect(mark).to_have_count(1)
        assert float(mark.get_attribute("data-t") or 0) > t_resumed
        # the plot has a time axis (the session's clock) and the mark's label is whole; the
        # mark is timed on the glove's clock, and a busy browser's poses may lag it: the plot
        # draws it once its poses reach the mark's time
        sync_api.expect(plot).to_have_attribute("data-marks", re.compile(re.escape(LONG_MARK)))
        axis = plot.get_attribute("data-axis") or ""
        assert axis and all(label.endswith(" s") or ":" in label for label in axis.split(" ")), axis
        drawn = json.loads(plot.get_attribute("data-marks") or "[]")
        width = plot.evaluate("c => c.clientWidth")
        assert [m["label"] for m in drawn] == [LONG_MARK], drawn
        assert all(m["x0"] >= 0 and m["x1"] <= width for m in drawn), (drawn, width)

        # the hand fills a useful part of its frame (it was 150 px of 380, seen from the side)
        frame_h = view.bounding_box()["height"]
        w, h = drawn_box(hand_region(view))
        assert h >= 0.45 * frame_h and w >= 0.3 * frame_h, (w, h, frame_h)
        page.get_by_role("button", name="Full screen").click()
        assert page.evaluate("document.fullscreenElement && document.fullscreenElement.tagName") \
            == "IFRAME"
        page.keyboard.press("Escape")
        page.evaluate("document.fullscreenElement && document.exitFullscreen()")

        # the device list says the glove records, not "disconnected"
        page.get_by_role("link", name="Devices").click()
        sync_api.expect(page.locator("[data-device=sim] .status")).to_have_text("recording")

        # logging out while the session records asks first; declining stays logged in
        dialogs: list[str] = []

        def decline(dialog: Any) -> None:
            dialogs.append(dialog.message)
            dialog.dismiss()
        page.once("dialog", decline)
        page.get_by_role("button", name="Log out").click()
        page.wait_for_timeout(1000)
        assert dialogs and "still recording" in dialogs[0], dialogs
        sync_api.expect(page.get_by_role("button", name="Log out")).to_be_visible()
        page.once("dialog", lambda d: d.accept())
        page.get_by_role("button", name="Log out").click()
        sync_api.expect(page.get_by_label("Username")).to_be_visible()
        errors.check()
    finally:
        c.post(f"/api/sessions/{sid}/stop")
        ctx.close()


def test_the_share_page_shows_earlier_marks_and_forgets_the_patient_when_revoked(
        server: LiveServer, browser: Any) -> None:
    c = server.client(server.token())
    patient = new_patient(c, "Ada Share")
    sid = live_session(c, patient["id"])
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    page = ctx.new_page()
    errors = Errors(page)
    try:
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["live_poses"] > 20)
        assert c.post(f"/api/sessions/{sid}/marks", json={"label": "before the link"}
                      ).status_code == 201
        share = c.post(f"/api/sessions/{sid}/share", json={"expires_in_minutes": 60}).json()
        page.goto(share["url"])
        sync_api.expect(page.locator("#state")).to_have_text("live", timeout=20_000)
        sync_api.expect(page.locator('#marks [data-mark="before the link"]')).to_have_count(1)
        assert c.post(f"/api/sessions/{sid}/marks", json={"label": "while open"}
                      ).status_code == 201
        sync_api.expect(page.locator('#marks [data-mark="while open"]')).to_have_count(1)
        sync_api.expect(page.locator('[data-joint="index.mcp"]')).to_contain_text("°")
        assert page.locator("[data-mark]").count() == 2  # each once
        assert c.delete(f"/api/shares/{share['id']}").status_code == 204
        sync_api.expect(page.locator("#state")).to_have_text("the share link ended")
        for gone in ("#marks li", "#rom *", "#plots canvas", "iframe.viewer"):
            sync_api.expect(page.locator(gone)).to_have_count(0)
        errors.check()
    finally:
        c.post(f"/api/sessions/{sid}/stop")
        ctx.close()
