"""Driving the dashboard in a real browser: Playwright (PyPI) with Debian's Chromium.

Playwright's own browser download does not work here, so the tests launch
``/usr/bin/chromium`` (``make browser`` installs it; ``make test`` runs that first). Every
page a test opens is watched: console errors, uncaught exceptions, and requests to any origin
other than the service's are collected, and ``PageWatch.assert_clean`` fails on any of them.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from playwright.sync_api import Browser, ConsoleMessage, Page, Request, sync_playwright

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",  # root in a container
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",  # else it dials Google's hosts, refused here
    "--disable-component-update",
    "--disable-sync",
]


@contextmanager
def chromium() -> Iterator[Browser]:
    """Debian's Chromium under Playwright; fails (not skips) the test when it is missing."""
    if not CHROMIUM.exists():
        pytest.fail(f"{CHROMIUM} is missing: run `make browser` (apt-get install chromium)")
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            yield browser
        finally:
            browser.close()


@dataclass
class PageWatch:
    """What a page did that a clean page does not: errors and requests off the machine."""

    origin: str
    errors: list[str] = field(default_factory=list)
    foreign: list[str] = field(default_factory=list)
    expected_errors: list[str] = field(default_factory=list)

    def attach(self, page: Page) -> None:
        """Watch ``page``."""
        page.on("console", self._console)
        page.on("pageerror", lambda error: self.errors.append(f"uncaught: {error}"))
        page.on("request", self._request)

    def _console(self, message: ConsoleMessage) -> None:
        if message.type == "error":
            text = f"console: {message.text} ({message.location.get('url', '')})"
            if any(expected in text for expected in self.expected_errors):
                return
            self.errors.append(text)

    def _request(self, request: Request) -> None:
        url = request.url
        if not (url.startswith(self.origin + "/") or url.startswith("data:")):
            self.foreign.append(url)

    def assert_clean(self) -> None:
        """No console error, no uncaught exception, no request to another origin."""
        assert not self.errors, self.errors
        assert not self.foreign, self.foreign


def sign_in(page: Page, origin: str, token: str, path: str = "/ui/") -> None:
    """Open ``path`` (the dashboard sends a stranger to the sign-in form) and sign in."""
    page.goto(origin + path)
    form = page.get_by_test_id("sign-in")
    form.locator("input[name=token]").fill(token)
    form.get_by_role("button", name="Sign in").click()
    page.wait_for_url(lambda url: "/ui/sign-in" not in url)
