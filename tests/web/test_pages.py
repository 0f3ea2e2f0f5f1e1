"""The clinician's pages in a real browser against a real server: log in, patient, caliper
rig, both wizards, a live session whose plots and 3D hand move, event marks, a share link that
stops working once revoked, stop, report, every export, the session history, users; no page
(nor the embedded 3D view) may raise a JavaScript error or log a console error."""

from __future__ import annotations

import csv
import io
import json
import re
from pathlib import Path
from typing import Any

import pytest

from tests.server.flow import wait_until
from tests.server.live_server import ADMIN, LiveServer
from tests.web.browser import (
    Errors,
    canvas_pixels,
    drawn_pixels,
    hand_region,
    needs_chromium,
    open_3d_view,
    shot,
    sync_api,
    wait_for_3d_motion,
)

pytestmark = [needs_chromium, pytest.mark.slow]


def rig_and_wizards(page: Any, server: LiveServer) -> str:
    """Creates a patient, enters the rig (a bad bone first), runs both wizards to acceptance."""
    page.get_by_label("Name").fill("Ada Browser")
    page.get_by_role("button", name="Create patient").click()
    sync_api.expect(page.get_by_role("heading", name="Ada Browser")).to_be_visible()
    patient_id: str = page.url.rsplit("/", 1)[1]

    page.get_by_role("button", name="Enter hand dimensions").click()
    bone = page.get_by_label("index proximal (mm)")
    sim = server.client(server.token()).get("/api/devices/sim").json()["suggested_rig"]
    # prefilled as a caliper reads it: to 0.1 mm
    assert float(bone.input_value()) == pytest.approx(sim["fingers"]["index"]["bones_mm"][0],
                                                      abs=0.051)
    bone.fill("500")
    page.get_by_role("button", name="Save hand profile").click()
    err = page.locator('[data-error-for="fingers.index.bones_mm[0]"]')
    sync_api.expect(err).to_contain_text("outside")
    sync_api.expect(bone).to_have_attribute("aria-invalid", "true")
    page.locator('[data-finger="index"]').evaluate("e => e.scrollIntoView()")
    shot(page, "rig-entry")
    bone.fill(str(sim["fingers"]["index"]["bones_mm"][0]))
    page.get_by_role("button", name="Save hand profile").click()
    sync_api.expect(page.get_by_text("Saved: hand profile v1")).to_be_visible()
    stored = server.client(server.token()).get(f"/api/patients/{patient_id}").json()["rig"]
    assert stored["fingers"]["index"]["bones_mm"][0] == pytest.approx(
        sim["fingers"]["index"]["bones_mm"][0])

    for kind, title in (("iron", "Figure-eight iron calibration"),
                        ("gesture", "MCP-90° fitting gesture")):
        page.goto(f"{server.url}/#/patients/{patient_id}/wizard/{kind}")
        sync_api.expect(page.get_by_role("heading", name=title)).to_be_visible()
        page.get_by_role("button", name="Start").click()
        if kind == "iron":  # the spheres fill in as the bracket turns
            sphere = page.locator('[data-sensor="s0"] canvas.sphere')
            sync_api.expect(sphere).to_have_attribute("data-visited", re.compile(r"^[1-9]"))
            early = int(sphere.get_attribute("data-visited") or 0)
        sync_api.expect(page.get_by_role("button", name="Finish")).to_be_enabled(timeout=60_000)
        if kind == "iron":
            fill = page.locator('[data-sensor="s0"] [role=meter]').get_attribute("aria-valuenow")
            assert fill is not None and float(fill) >= 0.5
            assert int(sphere.get_attribute("data-visited") or 0) > early
        else:  # the knuckle trace showed the bend the wearer was asked for (90°)
            peak = page.locator("canvas[data-knuckle-max]").get_attribute("data-knuckle-max")
            assert peak is not None and 70.0 <= float(peak) <= 110.0, peak
        shot(page, f"wizard-{kind}")
        page.get_by_role("button", name="Finish").click()
        sync_api.expect(page.get_by_text("Accepted: the calibration is stored.")).to_be_visible(
            timeout=90_000)
        page.get_by_role("button", name="Back to the patient").click()
        sync_api.expect(page.get_by_role("heading", name="Ada Browser")).to_be_visible()
    kinds = [c["kind"] for c in
             server.client(server.token()).get(f"/api/patients/{patient_id}").json()
             ["calibrations"]]
    assert kinds == ["iron", "fit"]
    return patient_id


def test_clinic_day_in_the_browser(server: LiveServer, browser: Any) -> None:
    ctx = browser.new_context(viewport={"width": 1280, "height": 900}, accept_downloads=True)
    page = ctx.new_page()
    page.set_default_timeout(60_000)
    errors = Errors(page, provoked=("/api/auth/token", "/rig"))

    # log in through the form; a wrong password is shown first
    page.goto(server.url + "/")
    page.get_by_label("Username").fill(ADMIN[0])
    page.get_by_label("Password").fill("wrong-password")
    page.get_by_role("button", name="Log in").click()
    sync_api.expect(page.get_by_role("alert")).to_contain_text("Log in failed")
    page.get_by_label("Password").fill(ADMIN[1])
    page.get_by_role("button", name="Log in").click()
    sync_api.expect(page.get_by_role("heading", name="Patients")).to_be_visible()
    assert page.evaluate("sessionStorage.getItem('maghand.token')")

    patient_id = rig_and_wizards(page, server)

    # a live session: the plots and the 3D hand move; the device drops and comes back
    page.get_by_role("button", name="Start a live session").click()
    page.get_by_role("button", name="Start session").click()
    sync_api.expect(page.locator("#live-state")).to_have_text("live")
    session_id = page.url.rsplit("/", 1)[1]
    plot = 'canvas[data-finger="index"]'
    page.wait_for_selector(plot)
    page.wait_for_timeout(500)
    before = canvas_pixels(page, plot)
    page.wait_for_timeout(700)
    assert canvas_pixels(page, plot) != before
    sync_api.expect(page.locator('[data-joint="index.mcp"]')).to_contain_text("°")
    view = open_3d_view(page)
    assert drawn_pixels(hand_region(view)) > 2000  # the hand is drawn, not an empty canvas
    assert wait_for_3d_motion(view) > 0, "the 3D hand did not move while the finger moved"
    c = server.client(server.token())
    assert c.post("/api/devices/sim/simulate", json={"drop_s": 1.5}).status_code == 204
    # the lost state may last less than a poll of expect(): the page's event log keeps it
    sync_api.expect(page.locator('#events [data-event="device_lost"]')).to_have_count(1)
    sync_api.expect(page.locator('#events [data-event="device_resumed"]')).to_have_count(1)
    sync_api.expect(page.locator("#live-state")).to_have_text("live")

    # an event mark: stored at the stream's time, listed, and drawn on the plots
    page.get_by_label("Event").fill("pain at full flexion")
    page.get_by_role("button", name="Mark an event").click()
    sync_api.expect(page.locator('#marks [data-mark="pain at full flexion"]')).to_have_count(1)
    stored = c.get(f"/api/sessions/{session_id}/marks").json()
    assert [m["label"] for m in stored] == ["pain at full flexion"] and stored[0]["t"] > 0

    # a share link: a fresh context (no login) sees live plots and the 3D hand, no controls
    page.get_by_role("button", name="Share a read-only link").click()
    url = page.locator("#share-link").get_attribute("href")
    assert url and "/view/" in url
    viewer_ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    viewer = viewer_ctx.new_page()
    viewer_errors = Errors(viewer)
    viewer.goto(url)
    sync_api.expect(viewer.locator("#state")).to_have_text("live", timeout=20_000)
    viewer.wait_for_selector(plot)
    viewer.wait_for_timeout(400)
    first = canvas_pixels(viewer, plot)
    viewer.wait_for_timeout(700)
    assert canvas_pixels(viewer, plot) != first
    shared_view = open_3d_view(viewer)
    assert drawn_pixels(hand_region(shared_view)) > 2000
    # nothing to change the session with: the only button enlarges the 3D view
    buttons = viewer.locator("main").get_by_role("button")
    assert [buttons.nth(i).inner_text() for i in range(buttons.count())] == ["Full screen"]
    assert viewer.evaluate("sessionStorage.length") == 0
    shot(viewer, "share-view")
    # the clinician revokes it: the viewer's page says so at once and keeps nothing live
    share_item = page.locator("[data-share]").first
    sync_api.expect(share_item).to_contain_text("active")
    share_item.get_by_role("button", name="Revoke").click()
    sync_api.expect(page.locator("[data-share]").first).to_contain_text("revoked")
    sync_api.expect(viewer.locator("#state")).to_have_text("the share link ended")
    sync_api.expect(viewer.locator("iframe.viewer")).to_have_count(0)
    assert viewer.goto(url).status == 401
    viewer_errors.seen = [e for e in viewer_errors.seen if "401" not in e]  # the refused reload
    viewer_errors.check()
    viewer_ctx.close()

    page.wait_for_timeout(1500)
    page.locator("h1").scroll_into_view_if_needed()
    shot(page, "live-session")
    page.get_by_role("button", name="Stop session").click()

    # the report: ROM bars against the normal ranges, TAM, the mark, every export
    sync_api.expect(page.get_by_role("heading", name=re.compile("Range of motion report"))
                    ).to_be_visible()
    assert page.locator('[data-rom="index.mcp"] .bar .reached').count() == 1
    assert page.locator('[data-rom="index.mcp"] .bar .normal').count() == 1
    sync_api.expect(page.locator(".tam")).to_contain_text("TAM")
    report = c.get(f"/api/sessions/{session_id}/report").json()
    assert report["fingers"]["index"]["tam"]["grade"] in page.locator(".tam").inner_text()
    straight = page.locator('[data-rom="index.mcp"] .straight').inner_text()  # sign stated
    assert re.search(r"(hyperextends \d+\.\d°|extension deficit \d+\.\d°|reaches straight: 0°) "
                     r"\((±\d+\.\d°|uncertainty unknown)\)", straight), straight
    sync_api.expect(page.locator("#report-marks")).to_contain_text("pain at full flexion")
    shot(page, "report")
    # the exports use the final (offline) poses once they exist: wait for them, so that every
    # format below is made from the same poses
    wait_until(lambda: c.get(f"/api/sessions/{session_id}").json()["poses"] == "final")
    # the report page switches to them by itself (no reload): no export is clicked mid-switch
    sync_api.expect(page.locator("#estimate-status [data-poses=final]")).to_be_visible(
        timeout=60_000)
    downloads = {}
    for fmt in ("CSV", "JSON", "BVH", "C3D", "FHIR"):
        with page.expect_download() as info:
            page.get_by_role("button", name=f"Export {fmt}").click()
        downloads[fmt] = (info.value.suggested_filename, Path(info.value.path()).read_bytes())
    rows = list(csv.DictReader(io.StringIO(downloads["CSV"][1].decode())))
    assert rows and "index_mcp" in rows[0] and "t" in rows[0]
    exported = json.loads(downloads["JSON"][1])
    assert exported["session"]["id"] == session_id and "index" in exported["fingers"]
    assert exported["poses"] == "final" and len(exported["frames"]) == len(rows)
    assert downloads["BVH"][1].startswith(b"HIERARCHY")
    assert downloads["C3D"][1][1] == 0x50  # a C3D file's second byte
    assert json.loads(downloads["FHIR"][1])["resourceType"] == "Bundle"
    for fmt, (name, _) in downloads.items():
        assert f".{fmt.lower()}" in name and name.startswith(f"session-{session_id}"), name

    # the session history: the table links the report; the progress plots are drawn
    page.goto(f"{server.url}/#/patients/{patient_id}/progress")
    sync_api.expect(page.get_by_role("heading", level=1, name=re.compile("Session history"))
                    ).to_be_visible()
    sync_api.expect(page.locator(f'#history [data-session="{session_id}"]')).to_contain_text("°")
    blank = page.evaluate("() => { const c = document.createElement('canvas'); c.width = 10; "
                          "return c.toDataURL(); }")
    assert canvas_pixels(page, 'canvas[data-arcs="index"]') != blank
    shot(page, "history")

    # admin: create a user and give them the patient; the devices page opens
    page.goto(f"{server.url}/#/users")
    page.get_by_label("New username").fill("clin1")
    page.get_by_label("New password").fill("clinician-pw-1")
    page.get_by_role("button", name="Create user").click()
    sync_api.expect(page.get_by_text("Created clin1.")).to_be_visible()
    page.goto(f"{server.url}/#/patients/{patient_id}")
    page.get_by_label("Give this patient to user").fill("clin1")
    page.get_by_role("button", name="Give access").click()
    sync_api.expect(page.get_by_text("clin1 may now see this patient.")).to_be_visible()
    clin = server.client(server.token("clin1", "clinician-pw-1"))
    assert [p["id"] for p in clin.get("/api/patients").json()] == [patient_id]
    page.goto(f"{server.url}/#/devices")
    sync_api.expect(page.get_by_role("heading", level=1, name="Devices")).to_be_visible()
    sync_api.expect(page.locator("[data-device=sim] .status")).not_to_be_empty()
    errors.check()
    ctx.close()


def test_api_and_docs_still_answer_with_the_pages_mounted(server: LiveServer) -> None:
    """The static mount at / is last: the API, the docs and a share page keep their routes."""
    c = server.client()
    assert c.get("/api/health").json() == {"status": "ok"}
    assert c.get("/api/patients").status_code == 401
    assert c.get("/docs").status_code == 200
    assert c.get("/view/not-a-token").status_code == 401
    index = c.get("/")
    assert index.status_code == 200 and "<title>MagHand</title>" in index.text
