"""Issue 33's bugs of the caliper page, the wizards, the devices page and the account pages,
each as a therapist met it, in a real browser against a real server: rounded caliper values
in boxes wide enough and no red outline after a good save; an instruction before each
wizard's Start; readable results (labels with units, rounded, the page never wider than the
window), the environment check in a sentence, no second Accept and no Redo after acceptance
(so no duplicate calibration), the glide's trace drawn and a correct glide accepted even when
Finish comes late; the device shown recording; a viewer offered no button; the BLE scan's
missing Bluetooth in words; the favicon; changing one's password."""

from __future__ import annotations

import re
from typing import Any

import pytest

from server.devices.scan import NO_ADAPTER, NO_SERVICE
from tests.server.flow import new_patient
from tests.server.live_server import LiveServer
from tests.web.browser import Errors, log_in, needs_chromium, sync_api

pytestmark = [needs_chromium, pytest.mark.slow]
INTRO = {"iron": "magnets off", "gesture": "PIP joints straight", "glide": "hook fist",
         "check": "hold the hand still"}
#: what a result must not show: raw keys, or a float with more than 3 decimals
RAW = re.compile(r"residual_uT|noise_uT|_uT\b|\bgain\b|\btrue\b|\bfalse\b|\d\.\d{4,}")


@pytest.fixture()
def page(browser: Any) -> Any:
    ctx = browser.new_context(viewport={"width": 1024, "height": 800})
    p = ctx.new_page()
    p.set_default_timeout(60_000)
    yield p
    ctx.close()


def test_the_caliper_page_rounds_fits_and_clears_its_marks(server: LiveServer,
                                                            page: Any) -> None:
    errors = Errors(page, provoked=("/rig",))
    c = server.client(server.token())
    patient = c.post("/api/patients", json={"name": "Ada Caliper", "hand": "right"}).json()
    log_in(page, server)
    page.goto(f"{server.url}/#/patients/{patient['id']}/rig")
    bone = page.get_by_label("index proximal (mm)")
    sync_api.expect(bone).to_be_visible()
    values = page.eval_on_selector_all("input[type=number]", "es => es.map(e => e.value)")
    assert values and all(re.fullmatch(r"-?\d+(\.\d{1,2})?", v) for v in values), values
    overflowing = page.eval_on_selector_all(
        "input[type=number]", "es => es.filter(e => e.scrollWidth > e.clientWidth)"
        ".map(e => e.dataset.path + '=' + e.value)")
    assert overflowing == []
    good = bone.input_value()
    bone.fill("500")
    page.get_by_role("button", name="Save hand profile").click()
    sync_api.expect(bone).to_have_attribute("aria-invalid", "true")
    assert page.locator("input.invalid").count() >= 1
    bone.fill(good)
    page.get_by_role("button", name="Save hand profile").click()
    sync_api.expect(page.get_by_text("Saved: hand profile v1")).to_be_visible()
    assert page.locator("input.invalid").count() == 0
    assert page.locator("[aria-invalid]").count() == 0
    errors.check()


def _wizard(page: Any, server: LiveServer, patient_id: str, kind: str,
            late_s: float = 0.0) -> str:
    """Runs one wizard to its result through the page; the result's text."""
    page.goto(f"{server.url}/#/patients/{patient_id}/wizard/{kind}")
    intro = page.locator(".intro")
    sync_api.expect(intro).to_contain_text(INTRO[kind], ignore_case=True)
    page.get_by_role("button", name="Start").click()
    sync_api.expect(intro).to_be_hidden()
    # the device list says what the glove does now
    sync_api.expect(page.get_by_label("Device").locator("option:checked")).to_contain_text(
        "recording", timeout=20_000)
    finish = page.get_by_role("button", name="Finish")
    sync_api.expect(finish).to_be_enabled(timeout=90_000)
    if kind == "glide":
        points = page.locator("canvas.small").get_attribute("data-points")
        assert points is not None and int(points) > 50, points  # the canvas is drawn
    if late_s:
        page.wait_for_timeout(late_s * 1000)
    finish.click()
    result = page.locator(".result")
    sync_api.expect(result).to_contain_text("Accepted", timeout=120_000)
    return str(result.inner_text())


def test_wizards_explain_first_and_show_readable_results(server: LiveServer,
                                                         page: Any) -> None:
    errors = Errors(page)
    c = server.client(server.token())
    patient = new_patient(c, "Ada Wizards")
    log_in(page, server)
    texts = {}
    # the glide is finished late: at the glove's 3x clock 3 s of waiting are 9 s of take
    # past its end, where the simulated glove starts the exercise again (it was rejected
    # with "14 held poses that do not alternate")
    for kind, late in (("iron", 0.0), ("gesture", 0.0), ("glide", 3.0), ("check", 0.0)):
        texts[kind] = _wizard(page, server, patient["id"], kind, late)
        assert not RAW.search(texts[kind]), (kind, texts[kind])
        width = page.evaluate("document.documentElement.scrollWidth")
        assert width <= page.viewport_size["width"], (kind, width)
        # accepted means stored: no second Accept, and no Redo that would store another
        assert page.get_by_role("button", name="Accept").count() == 0
        assert page.get_by_role("button", name="Redo").count() == 0
        sync_api.expect(page.get_by_label("Device").locator("option:checked")).not_to_contain_text(
            "recording")
    assert "Earth's field measured" in texts["iron"] and "µT" in texts["iron"]
    assert "Fit residual" in texts["gesture"] and "Magnet strength factor" in texts["gesture"]
    assert "Fit made again with the glide" in texts["glide"]
    assert "The room is fine" in texts["check"] and "ok" not in texts["check"].split()
    kinds = [k["kind"] for k in c.get(f"/api/patients/{patient['id']}").json()["calibrations"]]
    assert kinds == ["iron", "fit", "glide", "fit", "check"], kinds  # once each, no duplicate
    page.get_by_role("button", name="Back to the patient").click()
    cell = page.locator("td.quality").first
    sync_api.expect(cell).to_contain_text("Field directions covered")
    assert not RAW.search(page.locator("main").inner_text())
    errors.check()


def test_a_viewer_reaching_a_wizard_or_the_live_page_by_url_gets_no_button(
        server: LiveServer, page: Any) -> None:
    c = server.client(server.token())
    patient = new_patient(c, "Ada Viewed")
    assert c.post("/api/users", json={"username": "viewer2", "password": "viewer-pw-2",
                                      "role": "viewer"}).status_code == 201
    c.post(f"/api/patients/{patient['id']}/access", json={"username": "viewer2"})
    errors = Errors(page)
    log_in(page, server, ("viewer2", "viewer-pw-2"))
    base = f"{server.url}/#/patients/{patient['id']}"
    for path, title in (("/wizard/iron", "Figure-eight iron calibration"),
                        ("/wizard/gesture", "MCP-90° fitting gesture"),
                        ("/live", "New live session"), ("/rig", "Hand dimensions")):
        page.goto(base + path)
        sync_api.expect(page.get_by_role("heading", level=1, name=re.compile(title))
                        ).to_be_visible()
        sync_api.expect(page.get_by_text("Read-only")).to_be_visible()
        assert page.locator("main").get_by_role("button").count() == 0, path
    errors.check()


def test_devices_favicon_and_password(server: LiveServer, page: Any) -> None:
    errors = Errors(page, provoked=("/api/devices/scan", "/api/users/me/password"))
    c = server.client(server.token())
    assert c.post("/api/users", json={"username": "pw-user", "password": "first-password",
                                      "role": "clinician"}).status_code == 201
    other = server.client(server.token("pw-user", "first-password"))  # another browser
    log_in(page, server, ("pw-user", "first-password"))
    icon = page.locator("link[rel=icon]").get_attribute("href")
    assert icon and c.get(icon).headers["content-type"].startswith("image/svg")

    # no Bluetooth here: the scan says so in words, not as a Python exception
    page.get_by_role("link", name="Devices").click()
    page.get_by_role("button", name="Scan for BLE gloves").click()
    alert = page.get_by_role("alert").filter(has_text="Bluetooth")
    sync_api.expect(alert).to_be_visible(timeout=30_000)
    assert alert.inner_text() in (NO_SERVICE, NO_ADAPTER), alert.inner_text()

    page.get_by_role("link", name="Change password").click()
    page.get_by_label("Current password").fill("not-it")
    page.get_by_label("New password", exact=True).fill("second-password")
    page.get_by_label("New password again").fill("second-password")
    page.get_by_role("button", name="Change password").click()
    sync_api.expect(page.get_by_role("alert")).to_have_text("The current password is wrong.")
    page.get_by_label("Current password").fill("first-password")
    page.get_by_label("New password", exact=True).fill("second-password")
    page.get_by_label("New password again").fill("second-password")
    page.get_by_role("button", name="Change password").click()
    sync_api.expect(page.get_by_text("Password changed")).to_be_visible()
    assert other.get("/api/users/me").status_code == 401  # the other browser must log in
    page.get_by_role("link", name="Patients").click()  # this tab goes on with its new token
    sync_api.expect(page.get_by_role("heading", name="Patients")).to_be_visible()
    server.token("pw-user", "second-password")
    errors.check()
