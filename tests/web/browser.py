"""What the browser tests share: Debian's Chromium, a page's JavaScript and console errors,
screenshots for the README, and pixels of a canvas or of the embedded 3D view."""

from __future__ import annotations

import io
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import pytest
from PIL import Image, ImageChops

from tests.server.live_server import ADMIN, LiveServer

sync_api = pytest.importorskip("playwright.sync_api")
CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking"]
#: where the browser tests save their screenshots: MAGHAND_SCREENSHOTS=docs/screenshots
#: refreshes the README's; by default a temporary folder, so a test run changes no tracked file
SHOTS = Path(os.environ.get("MAGHAND_SCREENSHOTS")
             or Path(tempfile.gettempdir()) / "maghand-screenshots")
needs_chromium = pytest.mark.skipif(not os.path.exists(CHROMIUM), reason="no Chromium at /usr/bin")


class Errors:
    """JavaScript errors and console errors of a page and its frames (the 3D view included)."""

    def __init__(self, page: Any, provoked: tuple[str, ...] = ()) -> None:
        """`provoked`: URL endings whose failed load the test causes on purpose (a wrong
        password, a bad rig); Chromium logs those as console errors."""
        self.seen: list[str] = []
        self.provoked = provoked
        page.on("pageerror", lambda e: self.seen.append(f"pageerror: {e}"))
        page.on("console", self._console)

    def _console(self, msg: Any) -> None:
        where = (msg.location or {}).get("url", "")
        expected = msg.text.startswith("Failed to load resource") and where.endswith(self.provoked)
        if msg.type == "error" and not expected:
            self.seen.append(f"console: {msg.text} at {where}")

    def check(self) -> None:
        assert self.seen == [], self.seen


def log_in(page: Any, server: LiveServer, user: tuple[str, str] = ADMIN) -> None:
    page.goto(server.url + "/#/login")
    page.get_by_label("Username").fill(user[0])
    page.get_by_label("Password").fill(user[1])
    page.get_by_role("button", name="Log in").click()
    sync_api.expect(page.get_by_role("heading", name="Patients")).to_be_visible()


def shot(page: Any, name: str) -> None:
    SHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SHOTS / f"{name}.png"))


def canvas_pixels(page: Any, selector: str) -> str:
    return str(page.eval_on_selector(selector, "c => c.toDataURL()"))


def open_3d_view(page: Any) -> Any:
    """Waits until the embedded viser client is connected and has its scene; hides the
    software-rendering notice headless Chromium gets (it would cover the hand). Returns the
    iframe's locator."""
    frame = page.frame_locator("iframe.viewer")
    sync_api.expect(frame.get_by_text("Connected")).to_be_visible(timeout=60_000)
    notice = frame.locator(".mantine-Notification-root", has_text="Software WebGL")
    for i in range(notice.count()):  # hidden, not clicked: its close control varies by version
        notice.nth(i).evaluate("n => { n.style.display = 'none'; }")
    return page.locator("iframe.viewer")


def hand_region(view: Any) -> Image.Image:
    """The 3D view's pixels left of the (minimised) control panel, where the hand is drawn."""
    image = Image.open(io.BytesIO(view.screenshot())).convert("RGB")
    w, h = image.size
    return image.crop((0, int(0.15 * h), int(0.8 * w), h))


def changed_pixels(a: Image.Image, b: Image.Image) -> int:
    diff = ImageChops.difference(a, b).convert("L").point(lambda v: 255 if v > 24 else 0)
    return sum(1 for v in diff.get_flattened_data() if v)


def wait_for_3d_motion(view: Any, seconds: float = 30.0, min_pixels: int = 150) -> int:
    """Screenshots of the 3D view until one differs from the first by `min_pixels` clearly
    changed pixels (a finger moved); returns that count, 0 if nothing moved in time. The
    slow tier runs beside a CPU-bound worker, where software WebGL was seen to need more than
    15 s."""
    first = hand_region(view)
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        time.sleep(0.4)
        changed = changed_pixels(first, hand_region(view))
        if changed >= min_pixels:
            return changed
    return 0


def drawn_pixels(image: Image.Image) -> int:
    """Pixels that are not the white background: something is drawn."""
    grey = image.convert("L").point(lambda v: 255 if v < 235 else 0)
    return sum(1 for v in grey.get_flattened_data() if v)



def drawn_box(image: Image.Image) -> tuple[int, int]:
    """Width and height (px) of what is drawn (not the white background) in `image`: the
    hand in hand_region's crop of the 3D view; 0 × 0 if nothing."""
    box = image.convert("L").point(lambda v: 255 if v < 235 else 0).getbbox()
    return (box[2] - box[0], box[3] - box[1]) if box else (0, 0)
