"""Drive the demo page in headless Chromium: the README screenshot, and the helpers the tests use.

Run once by hand to refresh the README's picture::

    .venv/bin/python -m compare.demo.screenshot [--out reports/demo.png] [--n 4]

Needs Playwright for Python (the ``test`` extra) and Debian's ``chromium``
at ``/usr/bin/chromium``; Playwright's own browser download is not used.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
VIEWPORT = {"width": 1280, "height": 1000}
REPO_ROOT = Path(__file__).resolve().parents[2]


@contextlib.contextmanager
def served(timeout: float = 60.0, log=None):
    """Run ``python -m compare serve --port 0`` in a subprocess; yields ``(url, process)``.

    The server gets its own process so that its worker thread makes the GL
    context (a process that has one already on another thread could not
    share it). Its stderr goes to ``log`` (a path; default: discarded), never
    to an unread pipe that could fill and stall it. Stopped with SIGINT, as
    Ctrl-C would.
    """
    with open(log or os.devnull, "w") as errors:
        process = subprocess.Popen([sys.executable, "-m", "compare", "serve", "--port", "0"], cwd=REPO_ROOT,
                                   stdout=subprocess.PIPE, stderr=errors, text=True)
        try:
            line = process.stdout.readline()  # "serving the demo on http://127.0.0.1:PORT/ (Ctrl-C stops)"
            if "http://" not in line:
                process.wait(10)
                raise RuntimeError(f"the server did not start (exit {process.returncode}): {line.strip()}")
            url = line.split()[4]
            wait_healthy(url, timeout)
            yield url, process
        finally:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
                try:
                    process.wait(10)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()
            process.stdout.close()


def wait_healthy(url: str, timeout: float = 60.0) -> dict:
    """Poll ``/api/health`` until it answers; returns its JSON."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            with urllib.request.urlopen(url + "api/health", timeout=5) as response:
                return json.loads(response.read())
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def launch_chromium(playwright):
    """Headless Debian Chromium through Playwright (raises when it cannot start)."""
    if not os.path.exists(CHROMIUM):
        raise FileNotFoundError(f"{CHROMIUM} is missing: apt-get install -y chromium")
    return playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)


def wait_for_images(page, methods=("raster", "trace", "march"), old: dict | None = None, timeout_ms: int = 60_000):
    """Wait until each method's image has a rendered ``src`` (different from ``old[method]``) and has loaded."""
    old = old or {}
    page.wait_for_function(
        """([methods, old]) => methods.every((m) => {
               const img = document.getElementById(`img-${m}`);
               return img.src.includes('/img/') && img.src !== (old[m] || '') && img.complete && img.naturalWidth > 0;
           })""",
        arg=[list(methods), old], timeout=timeout_ms)


def image_sources(page, methods=("raster", "trace", "march")) -> dict:
    """``{method: src}`` of the method images now."""
    return {m: page.get_attribute(f"#img-{m}", "src") or "" for m in methods}


def take_screenshot(out: Path, n: int = 4) -> Path:
    """Serve the page, set the level to ``n``, wait for every image, save a full-page PNG to ``out``."""
    from playwright.sync_api import sync_playwright

    with served() as (url, _), sync_playwright() as playwright:
        browser = launch_chromium(playwright)
        try:
            page = browser.new_page(viewport=VIEWPORT)
            page.goto(url)
            wait_for_images(page)
            if page.input_value("#n") != str(n):
                before = image_sources(page)
                page.fill("#n", str(n))
                wait_for_images(page, old=before)
            page.wait_for_function("() => document.getElementById('progress').textContent === ''")
            page.wait_for_function("() => document.getElementById('img-steps').complete && "
                                   "document.getElementById('img-diff').complete")
            page.screenshot(path=str(out), full_page=True)
        finally:
            browser.close()
    return out


def main(argv=None) -> int:
    """``python -m compare.demo.screenshot``: write the README screenshot."""
    parser = argparse.ArgumentParser(prog="python -m compare.demo.screenshot", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("reports/demo.png"))
    parser.add_argument("--n", type=int, default=4)
    args = parser.parse_args(argv)
    print(f"wrote {take_screenshot(args.out, args.n)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
