"""Fixtures of the browser tests: Debian's Chromium driven by Playwright, pages with their errors
collected, and a folder for screenshots.

Chromium is the one from the ``chromium`` package (``/usr/bin/chromium``, or ``PANCAKE_TEST_CHROMIUM``);
Playwright's own browser downloads are never used. In CI (``CI`` set) a missing Chromium or Playwright
fails the ``browser`` tests; elsewhere they skip.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from pathlib import Path

import pytest

CHROMIUM_ENV = "PANCAKE_TEST_CHROMIUM"
ARTIFACTS_ENV = "PANCAKE_TEST_ARTIFACTS"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]
VIEWPORT = {"width": 1000, "height": 680}


def _unavailable(reason: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"{reason}; .ci/run must install it (apt-get install chromium, pip install -e '.[test]')")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def chromium() -> Iterator[object]:
    """A headless Chromium (Debian's) under Playwright, shared by the session's browser tests."""
    executable = Path(os.environ.get(CHROMIUM_ENV, "/usr/bin/chromium"))
    if not executable.exists():
        _unavailable(f"no Chromium at {executable} (set {CHROMIUM_ENV} or install Debian's chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("playwright is not installed (the test extra)")
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path=str(executable), headless=True, args=CHROMIUM_ARGS
        )
        try:
            yield browser
        finally:
            browser.close()


@pytest.fixture
def artifacts(request, tmp_path) -> Path:
    """Where a test saves its screenshots: ``$PANCAKE_TEST_ARTIFACTS/<test>`` or the test's tmp dir."""
    root = os.environ.get(ARTIFACTS_ENV)
    folder = Path(root) / re.sub(r"[^\w.-]+", "_", request.node.name) if root else tmp_path / "artifacts"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


@pytest.fixture
def new_page(chromium):
    """A factory of pages, each in a fresh browser context (its own sessionStorage). Uncaught script
    errors on any page fail the test."""
    contexts = []
    errors: list[str] = []

    def make(viewport: dict | None = None):
        context = chromium.new_context(viewport=viewport or VIEWPORT)
        contexts.append(context)
        page = context.new_page()
        page.set_default_timeout(30_000)
        page.on("pageerror", lambda exc: errors.append(f"{page.url}: {exc}"))
        return page

    yield make
    for context in contexts:
        context.close()
    assert not errors, f"uncaught errors in the pages: {errors}"
