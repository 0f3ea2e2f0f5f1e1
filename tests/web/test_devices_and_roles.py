"""More of the pages in a real browser: the device page finding, adding and checking a BLE
glove (bleak's real API over a fake radio), the wizards' cancel, redo and rejections with the
reason shown, a viewer's read-only pages, a share link that expires while open, and the 3D
view refusing a page without a valid right."""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Any

import pytest

from tests.server.devices import fake_radio
from tests.server.flow import calibrated_patient, new_patient, wait_until
from tests.server.live_server import LiveServer
from tests.web.browser import Errors, log_in, needs_chromium, open_3d_view, shot, sync_api

pytestmark = [needs_chromium, pytest.mark.slow]
VIEWER = ("viewer1", "viewer-pw-1")


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    srv = LiveServer(tmp_path_factory.mktemp("web2") / "d", None,
                     ble_backend=fake_radio.SPEC).start()
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def patient(server: LiveServer) -> dict[str, Any]:
    with server.client(server.token()) as c:
        return calibrated_patient(c)


@pytest.fixture()
def page(browser: Any) -> Iterator[Any]:
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    p = ctx.new_page()
    p.set_default_timeout(60_000)
    yield p
    ctx.close()


def test_devices_page_scans_adds_and_checks_a_ble_glove(server: LiveServer, page: Any) -> None:
    errors = Errors(page)
    log_in(page, server)
    page.get_by_role("link", name="Devices").click()
    sync_api.expect(page.locator("[data-device=sim] .status")).to_have_text("disconnected")
    page.get_by_role("button", name="Scan for BLE gloves").click()
    sync_api.expect(page.locator("#scan-state")).to_have_text("2 gloves found.")
    v1 = page.locator('[data-found="AA:BB:CC:00:00:01"]')
    sync_api.expect(v1).to_contain_text("MagHand-A")
    sync_api.expect(v1.locator(".signal")).to_have_attribute("data-dbm", "-48")
    sync_api.expect(page.locator('[data-found="AA:BB:CC:00:00:02"]')).to_contain_text("RFduino")
    v1.get_by_role("button", name="Add").click()
    glove = page.locator("[data-device=ble-aabbcc000001]")
    sync_api.expect(glove).to_contain_text("MagHand-A")
    sync_api.expect(v1).to_contain_text("added as ble-aabbcc000001")
    glove.get_by_role("button", name="Check connection").click()
    result = page.locator("[data-check=ble-aabbcc000001]")
    sync_api.expect(result).to_contain_text("Hz", timeout=30_000)
    rate = float(re.search(r"([\d.]+) Hz", result.inner_text()).group(1))  # type: ignore[union-attr]
    assert 80 <= rate <= 120, result.inner_text()  # the fake bracket notifies at 100 Hz
    sync_api.expect(result).to_contain_text("signal -48 dBm")
    sync_api.expect(glove.locator(".rate")).to_contain_text("Hz")
    sync_api.expect(glove).to_contain_text("s0, s1, s2, s3")  # known after the check
    shot(page, "devices")
    listed = server.client(server.token()).get("/api/devices/ble-aabbcc000001").json()
    assert listed["kind"] == "ble" and listed["signal_dbm"] == -48
    errors.check()


def test_wizards_cancel_redo_and_show_why_a_take_was_rejected(
        server: LiveServer, page: Any, patient: dict[str, Any]) -> None:
    errors = Errors(page, provoked=("/finish",))  # a rejected take answers 422
    log_in(page, server)
    c = server.client(server.token())
    base = f"{server.url}/#/patients/{patient['id']}/wizard"

    # cancel a figure-eight half-way: nothing is stored, Start works again
    before = len(c.get(f"/api/patients/{patient['id']}").json()["calibrations"])
    page.goto(f"{base}/iron")
    page.get_by_role("button", name="Start").click()
    sync_api.expect(page.locator('[data-sensor="s0"] canvas.sphere')).to_be_visible()
    page.get_by_role("button", name="Cancel").click()
    sync_api.expect(page.get_by_text("Cancelled.")).to_be_visible()
    sync_api.expect(page.get_by_role("button", name="Start")).to_be_enabled()
    assert len(c.get(f"/api/patients/{patient['id']}").json()["calibrations"]) == before

    # the environment check: fine, then steel near the bracket is rejected with the reason
    page.goto(f"{base}/check")
    page.get_by_role("button", name="Start").click()
    page.get_by_role("button", name="Finish").click(timeout=60_000)
    sync_api.expect(page.get_by_text("Accepted: the calibration is stored.")).to_be_visible()
    assert c.post("/api/devices/sim/simulate", json={"disturbance_uT": 40.0}).status_code == 204
    # an accepted take offers no Redo (it would store a second check): a new take, then
    assert page.get_by_role("button", name="Redo").count() == 0
    page.get_by_role("button", name="Back to the patient").click()
    page.get_by_role("button", name="Environment check").click()
    page.get_by_role("button", name="Start").click()
    page.get_by_role("button", name="Finish").click(timeout=60_000)
    rejected = page.get_by_role("alert").filter(has_text="Rejected")
    sync_api.expect(rejected).to_contain_text("steel")
    shot(page, "wizard-rejected")
    assert c.post("/api/devices/sim/simulate", json={"disturbance_uT": 0.0}).status_code == 204

    # a fitting gesture with a phone next to the bracket: the unsteady rest is the reason
    assert c.post("/api/devices/sim/simulate", json={"interference_uT": 6.0}).status_code == 204
    try:
        page.goto(f"{base}/gesture")
        page.get_by_role("button", name="Start").click()
        sync_api.expect(page.get_by_text("hold the hand still at rest")).to_be_visible()
        page.get_by_role("button", name="Finish").click(timeout=60_000)
        sync_api.expect(page.get_by_role("alert").filter(has_text="Rejected")).to_contain_text(
            "still", timeout=90_000)
    finally:
        c.post("/api/devices/sim/simulate", json={"interference_uT": 0.0})
    page.get_by_role("button", name="Redo").click()
    sync_api.expect(page.get_by_role("button", name="Start")).to_be_enabled()
    cals = c.get(f"/api/patients/{patient['id']}").json()["calibrations"]
    # the rejected gesture stored nothing; both checks are kept as a record of the room
    assert [k["kind"] for k in cals].count("fit") == 1
    assert [k["quality"]["ok"] for k in cals if k["kind"] == "check"] == [True, False]

    # the tendon glide: accepted, and the fit is made again from the gesture and the glide
    page.goto(f"{base}/glide")
    sync_api.expect(page.get_by_role("heading", name="Tendon glide")).to_be_visible()
    page.get_by_role("button", name="Start").click()
    sync_api.expect(page.get_by_text("hook fist, hold").first).to_be_visible()
    page.get_by_role("button", name="Finish").click(timeout=90_000)
    sync_api.expect(page.get_by_text("Accepted: the calibration is stored.")).to_be_visible(
        timeout=120_000)
    sync_api.expect(page.locator("table.quality")).to_contain_text(
        "Fit made again with the glide")
    cals = c.get(f"/api/patients/{patient['id']}").json()["calibrations"]
    assert [k["kind"] for k in cals][-2:] == ["glide", "fit"]
    assert cals[-1]["quality"]["with_glide"] is True
    errors.check()


def test_a_viewer_reads_but_changes_nothing(server: LiveServer, browser: Any, page: Any,
                                            patient: dict[str, Any]) -> None:
    with server.client(server.token()) as c:
        c.post("/api/users", json={"username": VIEWER[0], "password": VIEWER[1],
                                   "role": "viewer"})
        assert c.post(f"/api/patients/{patient['id']}/access",
                      json={"username": VIEWER[0]}).status_code in (200, 201, 204)
        sid = c.post("/api/sessions", json={"patient_id": patient["id"],
                                            "device_id": "sim"}).json()["id"]
    errors = Errors(page)
    try:
        log_in(page, server, VIEWER)
        assert page.get_by_role("button", name="Create patient").count() == 0
        page.get_by_role("link", name=patient["name"]).click()
        sync_api.expect(page.get_by_role("heading", name=patient["name"])).to_be_visible()
        for hidden in ("Enter hand dimensions", "Figure-eight iron calibration",
                       "Start a live session", "Give access"):
            assert page.get_by_role("button", name=hidden).count() == 0, hidden
        page.locator(f'[data-session="{sid}"]').get_by_role("link", name="Live view").click()
        sync_api.expect(page.locator("#live-state")).to_have_text("live")
        sync_api.expect(page.get_by_text("Read-only: you may watch this session.")).to_be_visible()
        for hidden in ("Stop session", "Mark an event", "Share a read-only link"):
            assert page.get_by_role("button", name=hidden).count() == 0, hidden
        sync_api.expect(page.locator('[data-joint="index.mcp"]')).to_contain_text("°")
        page.get_by_role("link", name="Devices").click()
        sync_api.expect(page.locator("[data-device=sim]")).to_be_visible()
        assert page.get_by_role("button", name="Scan for BLE gloves").count() == 0
        assert page.get_by_role("button", name="Check connection").count() == 0
        errors.check()
    finally:
        server.client(server.token()).post(f"/api/sessions/{sid}/stop")


def test_a_share_link_stops_working_when_it_expires(server: LiveServer, page: Any,
                                                    patient: dict[str, Any]) -> None:
    with server.client(server.token()) as c:
        sid = c.post("/api/sessions", json={"patient_id": patient["id"],
                                            "device_id": "sim"}).json()["id"]
        # Long enough for a slow machine to load the page and connect the 3D view first (CI
        # once took more than 9 s; open_3d_view allows the viewer 60 s), short enough to watch
        # it end.
        share = c.post(f"/api/sessions/{sid}/share", json={"expires_in_minutes": 1.0}).json()
    errors = Errors(page)
    try:
        page.goto(share["url"])
        sync_api.expect(page.locator("#state")).to_have_text("live", timeout=20_000)
        open_3d_view(page)
        sync_api.expect(page.locator("#state")).to_have_text("the share link ended",
                                                             timeout=90_000)
        sync_api.expect(page.locator("iframe.viewer")).to_have_count(0)
        errors.check()
        assert page.goto(share["url"]).status == 401
    finally:
        server.client(server.token()).post(f"/api/sessions/{sid}/stop")


def test_the_3d_view_refuses_a_page_without_a_right_to_the_session(
        server: LiveServer, page: Any) -> None:
    with server.client(server.token()) as c:
        other = new_patient(c, "Someone Else")
        sid = c.post("/api/sessions", json={"patient_id": other["id"],
                                            "device_id": "sim"}).json()["id"]
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["live_poses"] > 3)
        c.post("/api/users", json={"username": "stranger", "password": "stranger-pw-1",
                                   "role": "clinician"})
    stranger = server.token("stranger", "stranger-pw-1")
    refused: list[str] = []
    page.on("websocket", lambda ws: ws.on("socketerror", lambda e: refused.append(str(e))))
    try:
        for token in ("not-a-token", stranger):
            refused.clear()
            page.goto(f"{server.url}/viewer/{sid}/?token={token}")
            page.wait_for_timeout(4000)
            assert page.get_by_text("Connected", exact=True).count() == 0
            assert page.evaluate("document.body.innerText").count("/hand") == 0
        admin = server.token()
        page.goto(f"{server.url}/viewer/{sid}/?token={admin}")  # the same page with a right
        sync_api.expect(page.get_by_text("Connected", exact=True)).to_be_visible()
    finally:
        server.client(server.token()).post(f"/api/sessions/{sid}/stop")
