"""Drive the demo page in headless Chromium: the README screenshots, and the helpers the tests use.
Needs Playwright for Python (the ``test`` extra) and Debian's ``chromium`` at ``/usr/bin/chromium``; Playwright's
own browser download is not used.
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
# --disable-gpu leaves WebGL2 to SwiftShader (ANGLE on its Vulkan), which
# --enable-unsafe-swiftshader keeps allowed where Chromium no longer falls back to it by itself.
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-quic",
                 "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync"]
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


def live_fps(page, seconds: float = 5.0) -> float:
    """Frames per second the live view draws, over ``seconds`` (the page's own frame count and clock)."""
    start = page.evaluate("[liveMarcher.state.frames, performance.now()]")
    page.wait_for_timeout(seconds * 1000)
    end = page.evaluate("[liveMarcher.state.frames, performance.now()]")
    return (end[0] - start[0]) / ((end[1] - start[1]) / 1000)


def _live_settled(page) -> None:
    page.wait_for_function("() => liveMarcher.state.current && document.getElementById('live-status').textContent === ''",
                           timeout=60_000)
    frames = page.evaluate("liveMarcher.state.frames")
    page.wait_for_function(f"() => liveMarcher.state.frames > {frames + 2}", timeout=60_000)


def take_live_screenshot(out: Path, n: int = 4) -> dict:
    """The live section: the lit scene (hard shadows, one reflection) at level ``n``, judged, and the server's three.

    Returns the GPU string and the fps measured for the bare and the lit view at 256x256.
    """
    from playwright.sync_api import sync_playwright

    with served() as (url, _), sync_playwright() as playwright:
        browser = launch_chromium(playwright)
        try:
            page = browser.new_page(viewport=VIEWPORT)
            page.goto(url)
            wait_for_images(page)  # the server's own renders done: they would share the CPU with SwiftShader
            page.wait_for_function("() => document.getElementById('progress').textContent === ''")
            page.locator("#live").scroll_into_view_if_needed()
            page.fill("#live-n", str(n))
            _live_settled(page)
            measured = {"gpu": page.text_content("#live-gpu"), "bare_fps": live_fps(page)}
            page.select_option("#live-scene", "lit")
            page.select_option("#fx-shadows", "hard")
            page.check("#fx-ao")
            page.fill("#fx-reflections", "1")
            page.dispatch_event("#fx-reflections", "change")
            _live_settled(page)
            measured["lit_fps"] = live_fps(page)
            page.click("#judge")
            page.wait_for_function("() => !document.getElementById('judge').disabled", timeout=300_000)
            page.click("#lit-render")
            page.wait_for_function("() => ['march', 'raster', 'trace'].every((m) => "
                                   "document.querySelector(`#lit-${m} img`).complete && "
                                   "document.querySelector(`#lit-${m} .lit-note`).textContent)", timeout=300_000)
            measured["verdict"] = page.text_content("#verdict")
            page.locator("#live").screenshot(path=str(out))
        finally:
            browser.close()
    return measured


def main(argv=None) -> int:
    """``python -m compare.demo.screenshot``: write a README screenshot.

    Run by hand to refresh the README's pictures::

        .venv/bin/python -m compare.demo.screenshot [--out reports/demo.png] [--n 4]
        .venv/bin/python -m compare.demo.screenshot --live [--out reports/live.png]

    ``--live`` also prints the frames per second the live marcher drew here."""
    parser = argparse.ArgumentParser(prog="python -m compare.demo.screenshot", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="default reports/demo.png (reports/live.png with --live)")
    parser.add_argument("--n", type=int, default=4)
    parser.add_argument("--live", action="store_true", help="the live marcher's section, and its frames per second")
    args = parser.parse_args(argv)
    if args.live:
        out = args.out or Path("reports/live.png")
        measured = take_live_screenshot(out, args.n)
        print(f"wrote {out}: {measured['gpu']}; {measured['bare_fps']:.1f} fps bare, {measured['lit_fps']:.1f} fps lit "
              f"(256x256, n = {args.n}); the frame judged {measured['verdict']}", file=sys.stderr)
        return 0
    print(f"wrote {take_screenshot(args.out or Path('reports/demo.png'), args.n)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
