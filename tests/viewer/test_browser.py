"""viser's own web client in a real browser (Debian's Chromium under Playwright) through the app's
port: the page loads, opens its WebSocket at the proxied address it derives from the page URL, draws
the scene and sends its camera back, which is when viser counts it as a connected client."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

CHROMIUM = Path(os.environ.get("PANCAKE_TEST_CHROMIUM", "/usr/bin/chromium"))


@pytest.fixture
def browser():
    if not CHROMIUM.exists():
        if os.environ.get("CI"):
            pytest.fail(f"no Chromium at {CHROMIUM}; .ci/run must install Debian's chromium")
        pytest.skip(f"no Chromium at {CHROMIUM}")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(
            executable_path=str(CHROMIUM), headless=True, args=["--no-sandbox", "--disable-gpu"]
        )
        try:
            yield chromium
        finally:
            chromium.close()


@pytest.mark.browser
def test_viser_in_a_browser_connects_through_the_proxy_and_draws_the_kitchen(
    browser, session, viewer, tmp_path
):
    base, sid = session
    page = browser.new_page(viewport={"width": 1000, "height": 680})
    errors: list[str] = []
    sockets: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.on("websocket", lambda ws: sockets.append(ws.url))
    page.goto(f"http://{base}/viewer/{sid}/")
    deadline = time.monotonic() + 60
    while not viewer.server.get_clients():  # its camera came back through the proxy
        assert time.monotonic() < deadline, f"the page never connected (sockets {sockets}, errors {errors})"
        page.wait_for_timeout(100)
    page.get_by_text("/kitchen").wait_for()  # viser's scene tree lists what it received
    page.screenshot(path=tmp_path / "viewer.png")
    assert sockets == [f"ws://{base}/viewer/{sid}"]
    assert not errors
