"""Headless Chromium for the viewer's tests, driven by Playwright (never a browser download).

The browser is Debian's ``chromium`` (``/usr/bin/chromium``; another one with
``PTR_CHROMIUM=/path``). Where it or Playwright is missing the tests skip
with a message that says how to install them, unless ``PTR_REQUIRE_BROWSER=1``
(set by ``.ci/run``), where they fail instead: CI must not pass by skipping.

Chromium starts as the project's machines need it (root, a closed network):
``--no-sandbox`` and no background networking, GPU, QUIC, first-run or sync,
with Playwright's own fresh, empty profile each time.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]
VIEWPORT = {"width": 1480, "height": 1330}


def _unavailable(reason: str) -> None:
    if os.environ.get("PTR_REQUIRE_BROWSER") == "1":
        pytest.fail(f"{reason} (PTR_REQUIRE_BROWSER=1: the browser tests must run)")
    pytest.skip(reason)


def chromium_path() -> str:
    """The Chromium to drive, or skip (fail under ``PTR_REQUIRE_BROWSER=1``)."""
    path = os.environ.get("PTR_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    if not path:
        _unavailable("Chromium not found: install Debian's package (apt-get install chromium) to run the viewer's "
                     "browser tests; .ci/run installs it")
    return path


@contextmanager
def chromium() -> Iterator[Any]:
    """A Playwright ``Browser`` on the system's Chromium."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("Playwright is not installed (pip install -e '.[test]')")
    path = chromium_path()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=path, headless=True, args=CHROMIUM_ARGS)
        try:
            yield browser
        finally:
            browser.close()


@dataclass
class Page:
    """An opened page and what it did: console messages, page errors, every request it made."""

    page: Any
    url: str
    console: list[tuple[str, str]] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)

    @property
    def console_errors(self) -> list[str]:
        return [text for kind, text in self.console if kind == "error"] + self.errors

    @property
    def other_requests(self) -> list[str]:
        """Requests other than the page's own file."""
        return [u for u in self.requests if u != self.url]


def open_file(browser: Any, path: Path, ready: str | None = "body[data-ptr-ready='1']",
              folder: bool = False) -> Page:
    """Open ``path`` (file://) in a new page, recording console, errors and requests; any request that is
    not the file itself (with ``folder``: not a file of its folder, for following links) is recorded and
    aborted. Waits for ``ready`` (a CSS selector) if given."""
    page = browser.new_page(viewport=VIEWPORT)
    url = Path(path).resolve().as_uri()
    prefix = Path(path).resolve().parent.as_uri() + "/"
    opened = Page(page, url)

    def allowed(request_url: str) -> bool:
        return request_url == url or (folder and request_url.startswith(prefix))

    page.on("console", lambda m: opened.console.append((m.type, m.text)))
    page.on("pageerror", lambda e: opened.errors.append(str(e)))
    page.on("request", lambda r: opened.requests.append(r.url))
    page.route("**/*", lambda route: route.continue_() if allowed(route.request.url) else route.abort())
    page.goto(url)
    if ready:
        page.wait_for_selector(ready, state="attached", timeout=60_000)
    return opened
