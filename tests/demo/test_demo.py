"""The demo: the page in a real browser, the API under load and at its door, the cache, the fold animation."""
from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from starlette.exceptions import HTTPException

from compare.cli import main
from compare.demo import params, static_files, timeline
from compare.demo.cache import LRUCache
from compare.demo.screenshot import image_sources, served, wait_for_images
from compare.demo.worker import QueueFull, RenderFailed, RenderProcess, RenderWorker

from .helpers import drag, get, get_json, request

SMALL = "size=64x64"


def stats_text(page) -> str:
    return page.inner_text("#stats tbody")


def test_page_slider_drag_and_refusal_in_a_real_browser(server, browser, tmp_path):
    host, port = server
    page = browser.new_page(viewport={"width": 1100, "height": 900})
    page.goto(f"http://{host}:{port}/")
    wait_for_images(page)
    assert page.get_attribute("#n", "type") == "range"
    assert page.text_content("#error") == ""
    first, first_stats = image_sources(page), stats_text(page)
    assert page.text_content("#row-raster [data-field=triangles]") == f"{4 * 4**4:,}"

    # The level slider: all three images re-rendered, the table shows the new mesh size.
    page.fill("#n", "5")
    wait_for_images(page, old=first)
    page.wait_for_function("() => document.querySelector('#row-trace [data-field=triangles]')?.textContent === '4,096'")
    assert page.text_content("#row-raster [data-field=triangles]") == "4,096"
    assert stats_text(page) != first_stats
    assert all(page.text_content(f"#row-{m} [data-field=render_s]").endswith("s") for m in ("raster", "trace", "march"))

    # Dragging on an image orbits the eye about the target, and the view re-renders.
    before_drag = image_sources(page)
    drag(page, "#img-march", 90, 20, steps=6)
    wait_for_images(page, old=before_drag)
    eye = [float(page.input_value(f"#eye-{axis}")) for axis in "xyz"]
    assert eye != [4.8, 1.3, 1.6]
    assert np.isclose(np.linalg.norm(eye), np.linalg.norm([4.8, 1.3, 1.6]), rtol=1e-3)  # an orbit keeps the distance

    # n = 14: the mesh methods are refused with the reason on the page; march still renders.
    before_deep = image_sources(page)
    page.fill("#n", "14")
    page.wait_for_function("() => document.getElementById('error').textContent.includes('trace')")
    error = page.text_content("#error")
    assert "raster" in error and "n = 14" in error
    wait_for_images(page, methods=("march",), old=before_deep)
    shot = tmp_path / "page.png"
    page.screenshot(path=str(shot), full_page=True)
    assert shot.stat().st_size > 10_000


# ---------------------------------------------------------------- the API under load


def mixed_requests(seed: int = 11) -> list[tuple[str, bool]]:
    """200 ``(path, good)``: two thirds good small renders, one third malformed or refused."""
    good = [f"/api/render?method={m}&n={n}&{SMALL}&eye={eye}"
            for m in ("raster", "trace", "march") for n in range(4) for eye in ("4.8,1.3,1.6", "-2,0.5,3")]
    bad = [
        f"/api/render?method=march&n=-1&{SMALL}", f"/api/render?method=march&n=abc&{SMALL}",
        f"/api/render?method=march&n=99&{SMALL}", f"/api/render?method=trace&n=2.5&{SMALL}",
        "/api/render?method=march&size=0x5", "/api/render?method=march&size=big",
        "/api/render?method=march&size=9000x9000", "/api/render?method=raster&size=2000x2000",
        f"/api/render?method=foo&{SMALL}", f"/api/render?n=3&{SMALL}",
        f"/api/render?method=raster&n=14&{SMALL}", f"/api/render?method=trace&n=30&{SMALL}",
        f"/api/render?method=march&eye=1,2&{SMALL}", f"/api/render?method=march&fov=0&{SMALL}",
        f"/api/render?method=march&eps=-1&{SMALL}", f"/api/render?method=march&max_steps=0&{SMALL}",
        f"/api/render?method=march&precision=float16&{SMALL}", f"/api/render?method=march&foo=1&{SMALL}",
        f"/api/render?method=march&n=1&n=2&{SMALL}", f"/api/render?method=march&eye=0,0,0&target=0,0,0&{SMALL}",
        "/static/../../etc/passwd", "/static/%2e%2e/%2e%2e/etc/passwd", "/static/%2E%2E%2F%2E%2E%2Fetc%2Fpasswd",
        "/static/..%2f..%2f..%2fetc%2fpasswd", "/static/.%2e/.%2e/etc/passwd", "/static/%252e%252e/etc/passwd",
        "/static/app.js%00", "/static/..\\..\\etc\\passwd", "/img/zzz/color.png", "/img/0123456789abcdef/color.png",
        "/nope", "/api/render?" + "&".join(f"x{i}=1" for i in range(40)),
    ]
    requests = [(random.Random(seed + i).choice(good), True) for i in range(134)]
    requests += [(bad[i % len(bad)], False) for i in range(66)]
    random.Random(seed).shuffle(requests)
    return requests


def test_200_mixed_requests_in_10_seconds_all_answered_and_alive(server):
    requests = mixed_requests()
    spacing = 5.0 / len(requests)  # issue them over 5 s: 40 a second
    start = time.monotonic()
    issued = [0.0] * len(requests)

    def send(index: int):
        time.sleep(max(0.0, start + index * spacing - time.monotonic()))
        issued[index] = time.monotonic() - start
        status, body, _ = get(server, requests[index][0])
        return status, body

    with ThreadPoolExecutor(max_workers=16) as pool:
        answers = list(pool.map(send, range(len(requests))))
    assert max(issued) < 10.0, f"the requests took {max(issued):.1f} s to send"
    ok = 0
    for (path, good), (status, body) in zip(requests, answers):
        if good:
            assert status in (200, 503), (path, status, body[:200])
            answer = json.loads(body)
            if status == 200:
                ok += 1
                assert answer["images"]["color"].startswith("/img/") and "status_mismatch_px" in answer["errors"]
            else:
                assert answer["error"], path
        else:
            assert 400 <= status < 500, (path, status, body[:200])
            assert b"root:" not in body  # /etc/passwd never leaks
    assert ok >= 24  # every distinct view rendered at least once
    status, health = get_json(server, "/api/health")
    assert status == 200 and health["ok"] is True
    assert get_json(server, f"/api/render?method=march&n=2&{SMALL}")[0] == 200


# /api/health must answer in about 100 ms while a render runs; asserted with 10x
# slack because the 2 cores are shared (the render itself takes both). What it
# holds: renders run outside the server's process, whose GIL Embree's BVH build
# held for the whole build (measured 2.5 s at n = 10, when renders ran on a
# thread of the server's own process).
HEALTH_BOUND_S = 1.0


def test_health_answers_at_once_while_a_level_10_trace_builds(server):
    path = f"/api/render?method=trace&n=10&{SMALL}&eye=4.1,1.9,2.2"  # a view no other test renders
    answer = {}
    render = threading.Thread(target=lambda: answer.update(zip(("status", "body"), get(server, path, timeout=300)[:2])))
    render.start()
    deadline = time.monotonic() + 60
    while "trace n=10" not in str(get_json(server, "/api/progress")[1]["busy"]) and render.is_alive():
        assert time.monotonic() < deadline, "the level-10 trace never started"
        time.sleep(0.02)
    latencies = []
    while render.is_alive():
        start = time.monotonic()
        status, health = get_json(server, "/api/health")
        latencies.append(time.monotonic() - start)
        assert status == 200 and health["ok"] is True
        time.sleep(0.05)
    render.join()
    assert answer["status"] == 200, answer
    assert len(latencies) >= 5, f"the render ended after {len(latencies)} health checks: it did not run long enough to measure"
    assert max(latencies) < HEALTH_BOUND_S, f"/api/health took up to {max(latencies):.2f} s while trace n = 10 built"


# ---------------------------------------------------------------- the API at its door


@pytest.mark.parametrize("query, parameter, words", [
    ("method=march&n=-1", "n", "n must be from 0 to 48"),
    ("method=march&n=ten", "n", "whole number"),
    ("method=march&size=64", "size", "WIDTHxHEIGHT"),
    ("method=march&size=8192x8192", "size", "at most 1024x1024"),
    ("method=raster&n=14", "n", "n = 14 is refused for raster"),
    ("method=lasers", "method", "one of raster, trace, march"),
    ("n=3", "method", "required"),
    ("method=march&eye=1,2", "eye", "three numbers"),
    ("method=march&eye=0,5,0", "eye", "parallel to the up axis"),
    ("method=march&target=nan,0,0", "target", "three numbers"),
    ("method=march&fov=180", "fov", "fov must be"),
    ("method=march&eps=0", "eps", "eps must be"),
    ("method=march&max_steps=100001", "max_steps", "max_steps must be"),
    ("method=march&max_steps=100000&size=1024x1024", "max_steps", "max_steps x pixels"),
    ("method=march&step_factor=-1", "step_factor", "step_factor must be"),
    ("method=march&precision=half", "precision", "float32, float64"),
    ("method=march&colour=red", "colour", "unknown parameter"),
    ("method=march&fov=30&fov=40", "fov", "more than once"),
])
def test_api_refuses_a_bad_parameter_with_400_naming_it(server, query, parameter, words):
    status, answer = get_json(server, f"/api/render?{query}")
    assert status == 400
    assert answer["parameter"] == parameter
    assert answer["error"].startswith(parameter) and words in answer["error"], answer["error"]


@pytest.mark.parametrize("path, status", [
    ("/static/../../etc/passwd", 403),
    ("/static/%2e%2e/%2e%2e/etc/passwd", 403),
    ("/static/%2e%2e%2f%2e%2e%2fetc%2fpasswd", 403),
    ("/static/....//....//etc/passwd", 404),
    ("/static//etc/passwd", 404),
    ("/static/%2fetc%2fpasswd", 404),
    ("/static/.hidden", 404),
    ("/static/missing.js", 404),
    ("/static/", 404),
    ("/static/a%00.js", 400),
    ("/static/%ff.js", 400),
])
def test_static_files_never_leave_their_folder(server, path, status):
    code, body, _ = get(server, path)
    assert code == status and b"root:" not in body


def test_static_files_and_the_page_are_served(server):
    for path, content_type in (("/", "text/html"), ("/static/app.js", "text/javascript"),
                               ("/static/style.css", "text/css")):
        status, body, headers = get(server, path)
        assert status == 200 and headers["Content-Type"].startswith(content_type) and body
        assert headers["X-Content-Type-Options"] == "nosniff"
    page = get(server, "/")[1].decode()
    for element in ('id="n"', 'id="img-raster"', 'id="img-trace"', 'id="img-march"', 'id="img-diff"',
                    'id="img-steps"', '<table id="stats"', 'id="error"'):
        assert element in page, element
    assert get(server, "/api/render")[0] == 400
    assert get(server, "/api/health")[0] == 200


# The inputs whose value, bounds or options the page must read from /api/config (or /api/live/config).
DERIVED_INPUTS = ("n", "size", "eye-x", "eye-y", "eye-z", "target-x", "target-y", "target-z", "fov", "eps",
                  "max-steps", "step-factor", "live-n", "live-eps", "live-max-steps")


def test_the_form_types_no_default_and_its_config_is_the_declarations(server):
    from html.parser import HTMLParser

    from renderers.march import SETTINGS
    from renderers.settings import find
    from scenes import default_camera

    status, config = get_json(server, "/api/config")
    camera = default_camera()
    assert status == 200 and config["defaults"]["n"] == params.DEFAULT_LEVEL
    assert config["defaults"]["eye"] == list(camera.eye) and config["defaults"]["fov"] == camera.fov
    for name in params.MARCH_PARAMETERS:
        setting = find(SETTINGS, name)
        assert config["defaults"][name] == setting.default
        if setting.choices:
            assert config["choices"][name] == list(setting.choices)
    assert config["limits"]["max_steps"] == [1, params.MAX_STEPS]

    typed = {}

    class Inputs(HTMLParser):
        def handle_starttag(self, tag, attrs):
            attrs = dict(attrs)
            if attrs.get("id") in DERIVED_INPUTS:
                typed[attrs["id"]] = {k for k in ("value", "max") if k in attrs}
            if tag == "option" and self.in_precision:
                typed["precision"] = {"option"}
            self.in_precision = tag == "select" and attrs.get("id") == "precision" or (
                self.in_precision and tag == "option")

        in_precision = False

    Inputs().feed(get(server, "/")[1].decode())
    assert set(typed) >= set(DERIVED_INPUTS) and not any(typed.values()), typed


@pytest.mark.parametrize("method, path, headers, status, words", [
    ("GET", "/" + "a" * 70_000, {}, 414, "shorten the query string"),
    ("GET", "/api/health", {f"X-Many-{i}": "1" for i in range(120)}, 431, "send fewer or shorter headers"),
    ("FROBNICATE", "/api/health", {}, 501, "use GET (POST only to /api/check)"),
])
def test_http_servers_own_refusals_are_json(server, method, path, headers, status, words):
    code, body, answer_headers = request(server, method, path, headers=headers)
    assert code == status
    assert answer_headers["Content-Type"] == "application/json"
    assert words in json.loads(body)["error"]


def test_resolve_refuses_a_symlink_out_of_the_folder(tmp_path):
    root, outside = tmp_path / "static", tmp_path / "secret.js"
    root.mkdir()
    outside.write_text("secret")
    (root / "ok.js").write_text("fine")
    (root / "link.js").symlink_to(outside)
    folder = static_files.StaticFolder(root)
    assert folder.lookup_path("ok.js")[0] == str((root / "ok.js").resolve())
    with pytest.raises(HTTPException) as refusal:
        folder.lookup_path("link.js")
    assert refusal.value.status_code == 403


def test_second_identical_request_comes_from_the_cache(server):
    path = f"/api/render?method=march&n=3&{SMALL}&eye=3,2.2,3.8&eps=0.02"
    status, first = get_json(server, path)
    assert status == 200 and first["cached"] is False
    status, second = get_json(server, path)
    assert status == 200 and second["cached"] is True and second["key"] == first["key"]
    assert second["stats"] == first["stats"]
    for name in ("color", "diff", "steps"):
        code, png, headers = get(server, first["images"][name])
        assert code == 200 and headers["Content-Type"] == "image/png" and png.startswith(b"\x89PNG")
    # Another march setting is another render; a mesh method ignores march settings.
    assert get_json(server, path.replace("eps=0.02", "eps=0.03"))[1]["key"] != first["key"]
    raster = f"/api/render?method=raster&n=3&{SMALL}&eye=3,2.2,3.8"
    get_json(server, raster + "&eps=0.02")
    assert get_json(server, raster + "&eps=0.5")[1]["cached"] is True


def test_render_answer_carries_stats_and_error_figures(server):
    status, answer = get_json(server, f"/api/render?method=raster&n=2&{SMALL}")
    assert status == 200
    assert answer["stats"]["triangles"] == 4 * 4**2 and answer["stats"]["rays"] == 0
    assert answer["errors"]["reference"] == "exact" and answer["errors"]["judged_px"] == 64 * 64
    assert 0 <= answer["errors"]["status_mismatch_px"] < 64 * 64 * 0.05
    assert set(answer["images"]) == {"color", "diff"}


# ---------------------------------------------------------------- pieces, without a server


def test_lru_cache_keeps_the_most_recent_within_both_bounds():
    cache = LRUCache(max_entries=3, max_bytes=100)
    for key in "abc":
        cache.put(key, key.upper(), size=10)
    cache.get("a")  # now the most recent
    cache.put("d", "D", size=10)
    assert "b" not in cache and all(k in cache for k in "acd")
    cache.put("e", "E", size=85)  # over 100 bytes in all: the oldest go
    assert "e" in cache and cache.stats()["bytes"] <= 100
    cache.put("huge", "X", size=101)
    assert "huge" not in cache


def test_worker_runs_in_order_shares_equal_jobs_and_refuses_when_full():
    release = threading.Event()
    worker = RenderWorker(max_queued=2, initialize=lambda: {"GL_RENDERER": "none"}).start()
    try:
        thread_names = []
        blocker = worker.submit("block", "blocking", lambda: release.wait(10))
        deadline = time.monotonic() + 5
        while worker.progress()["busy"] is None and time.monotonic() < deadline:
            time.sleep(0.01)
        first = worker.submit("a", "a", lambda: thread_names.append(threading.current_thread().name) or "A")
        assert worker.submit("a", "a again", lambda: "never") is first
        worker.submit("b", "b", lambda: "B")
        with pytest.raises(QueueFull):
            worker.submit("c", "c", lambda: "C")
        release.set()
        assert blocker.result(5) is True and first.result(5) == "A"
        assert thread_names == ["gl-render-worker"]
        failing = worker.submit("boom", "boom", lambda: 1 / 0)
        with pytest.raises(ZeroDivisionError):
            failing.result(5)
        assert worker.submit("after", "after", lambda: "still alive").result(5) == "still alive"
    finally:
        release.set()
        worker.stop()


def test_render_process_runs_jobs_in_a_child_and_starts_again_after_it_dies():
    import operator

    process = RenderProcess(initialize=dict)  # no GL needed: builtins are sent by reference
    try:
        assert process.start() == {}
        child = process.call(os.getpid)
        assert child != os.getpid()
        with pytest.raises(ZeroDivisionError):  # a job's own exception, raised here
            process.call(operator.truediv, 1, 0)
        assert process.call(os.getpid) == child  # and the child goes on
        with pytest.raises(RenderFailed, match="exit code 3"):
            process.call(os._exit, 3)
        assert process.call(os.getpid) not in (child, os.getpid())  # a new child for the next job
    finally:
        process.stop()


def test_request_key_depends_on_what_the_method_uses():
    march = params.parse_request("method=march&n=3&eps=0.02")
    assert march.key() != params.parse_request("method=march&n=3&eps=0.03").key()
    assert params.parse_request("method=trace&n=3&eps=0.02").key() == params.parse_request("method=trace&n=3").key()
    assert params.parse_request("method=trace&n=3").key() != params.parse_request("method=raster&n=3").key()
    assert march.settings()["eps"] == 0.02 and march.settings()["max_steps"] == 512


# ---------------------------------------------------------------- serve on the command line


@pytest.mark.parametrize("sigint", ["default", "ignored"])
def test_serve_stops_cleanly_on_ctrl_c(tmp_path, sigint):
    # "ignored": as a script's background job starts it (a non-interactive shell ignores SIGINT there, and the
    # server inherits that from this process): Ctrl-C must stop it all the same.
    before = signal.signal(signal.SIGINT, signal.SIG_IGN if sigint == "ignored" else signal.getsignal(signal.SIGINT))
    try:
        log = tmp_path / "server.log"
        with served(log=log) as (_url, process):
            process.send_signal(signal.SIGINT)
            process.wait(20)
    finally:
        signal.signal(signal.SIGINT, before)
    stderr = log.read_text()
    assert process.returncode in (0, 130)
    assert "Traceback" not in stderr and len(stderr.strip().splitlines()) == 1, stderr


@pytest.mark.parametrize("argv, words", [
    (["serve", "--port", "70000"], "--port must be from 0 to 65535"),
    (["serve", "--host", "http://example.com"], "--host must be"),
])
def test_serve_refuses_bad_flags(argv, words, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


# ---------------------------------------------------------------- the fold animation


def test_timeline_ends_at_level_n_and_counts_its_frames():
    frames = timeline.timeline(2, frames_per_step=3, fps=10)
    assert len(frames) == timeline.frame_count(2, 3) == 2 + 2 * 4 * 3
    assert frames[0].levels == 0 and frames[0].step == 0
    assert frames[-1].levels == 2 and frames[-1].step == 0
    last_step = frames[-2]  # level 1 -> 2, the x+y plane fully in
    assert (last_step.levels, last_step.step, last_step.scale, last_step.offsets) == (1, 4, 2.0, (0.0, 0.0, 0.0))
    assert frames[1].scale > 1.0 and frames[1].plane is None
    assert frames[5].plane[0] == "y+z" and frames[5].offsets[0] < 0  # sliding in from the far side


def test_construction_after_its_four_steps_is_the_next_level(gl_context):
    """The partial DE at the end of a level's steps draws exactly the next level (few edge pixels apart)."""
    from compare.demo.animation import ConstructionTracer, animation_camera

    tracer = ConstructionTracer(animation_camera(96, 96))
    try:
        joined = timeline.AnimationFrame(1, 4, 2.0, (0.0, 0.0, 0.0), ("", ""), 0)
        level_2 = timeline.AnimationFrame(2, 0, 1.0, (0.0, 0.0, 0.0), ("", ""), 0)
        halfway = timeline.AnimationFrame(1, 1, 1.5, (0.0, 0.0, 0.0), ("", ""), 0)
        status_joined, status_2, status_half = (tracer.trace(f)[1] for f in (joined, level_2, halfway))
    finally:
        tracer.release()
    assert status_2.sum() > 500
    assert (status_joined != status_2).mean() < 0.005
    assert (status_half != status_2).mean() > 0.02  # the halfway shape really is another shape


def test_animate_writes_a_gif_with_the_expected_frames(tmp_path, gl_context, capsys):
    import imageio.v3 as iio

    out = tmp_path / "fold.gif"
    assert main(["animate", "--out", str(out), "--n", "1", "--size", "48x48", "--frames-per-step", "2"]) == 0
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == timeline.frame_count(1, 2) == 10
    height, width = frames.shape[1:3]
    assert width == 48 and height > 48 and (height - 48) % 16 == 0  # the picture, then its caption band
    assert np.abs(frames[0].astype(int) - frames[4].astype(int)).mean() > 1  # it moves
    assert "wrote" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fold.gif"]  # no temporary file left


def test_animate_writes_an_mp4_when_imageio_ffmpeg_is_there(tmp_path, gl_context):
    from compare.demo.animation import mp4_unavailable

    if mp4_unavailable():
        pytest.skip(mp4_unavailable())
    out = tmp_path / "fold.mp4"
    assert main(["animate", "--out", str(out), "--n", "1", "--size", "48x48", "--frames-per-step", "1", "--fps", "10"]) == 0
    assert out.stat().st_size > 1000 and out.read_bytes()[4:8] == b"ftyp"


@pytest.mark.parametrize("argv, words", [
    (["--out", "{tmp}/fold.png"], "--out must end in .gif or .mp4"),
    (["--out", "{tmp}/fold"], "--out must end in .gif or .mp4"),
    (["--out", "/proc/fold.gif"], "/proc"),
    (["--out", "{tmp}/fold.gif", "--n", "0"], "--n must be from 1 to 6"),
    (["--out", "{tmp}/fold.gif", "--n", "7"], "--n must be from 1 to 6"),
    (["--out", "{tmp}/fold.gif", "--size", "8x8"], "--size must be from 16x16"),
    (["--out", "{tmp}/file.txt/fold.gif"], "file"),
])
def test_animate_refuses_bad_input_with_one_line_and_writes_nothing(tmp_path, argv, words):
    (tmp_path / "file.txt").write_text("a file, not a folder")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    result = subprocess.run([sys.executable, "-m", "compare", "animate", *argv], capture_output=True, text=True, check=False)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]
