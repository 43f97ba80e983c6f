"""The demo tests' server (one subprocess per module) and headless Chromium (skipped, saying why, where it cannot start)."""
from __future__ import annotations

import os
from urllib.parse import urlsplit

import pytest

from compare.demo.screenshot import CHROMIUM, launch_chromium, served


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """One demo server subprocess for the module: ``(host, port)``; its stderr is in ``server.log``."""
    with served(log=tmp_path_factory.mktemp("demo") / "server.log") as (url, _process):
        parts = urlsplit(url)
        yield parts.hostname, parts.port


@pytest.fixture
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as error:
        pytest.skip(f"Playwright for Python is not installed ({error}): pip install -e '.[test]'")
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"{CHROMIUM} is missing: apt-get install -y chromium")
    playwright = sync_playwright().start()
    try:
        launched = launch_chromium(playwright)
    except Exception as error:  # noqa: BLE001  whatever stops Chromium is the skip reason
        playwright.stop()
        pytest.skip(f"headless Chromium could not start: {str(error).strip().splitlines()[0]}")
    yield launched
    launched.close()
    playwright.stop()
