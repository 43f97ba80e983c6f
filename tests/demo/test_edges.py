"""The demo server at its edges: hostile bodies, jobs past their bounds, signals, and 200 clients at once."""
from __future__ import annotations

import contextlib
import http.client
import json
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import replace

import pytest

from compare.demo import limits, live
from compare.demo.screenshot import REPO_ROOT, served, wait_healthy
from compare.demo.worker import JobTimedOut, RenderProcess
from scenes import Scene, default_camera
from scenes import effects as scene_effects

from . import load
from .helpers import alive, command_of, descendants, get, get_json, raw, read_answer, stat_fields
from .test_live import SMALL_SCENE, frame_body, small_frame

POST = b"POST /api/check HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
GOOD = frame_body(small_frame(), SMALL_SCENE)  # a body the server judges: each case below spoils it
LONG_TRACE = "/api/lit?method=trace&n=4&size=1024x1024&effects=ao,soft-shadows"  # ~19 s estimated: within the bound


def posted(body: bytes, length: bytes | None = None) -> bytes:
    """A POST /api/check of ``body`` with its Content-Length (or ``length`` as written)."""
    return POST + b"Content-Length: " + (length if length is not None else str(len(body)).encode()) + b"\r\n\r\n" + body


@pytest.mark.parametrize("data, status, words", [
    (posted(b"[" * 100_000), 400, "nests 100,000 deep"),
    (posted(b'{"n": 1' + b"0" * 5000 + b"}"), 400, "5,001 digits"),
    (posted(b'{"fov": 1e999}'), 400, "past a float's range"),
    (posted(b'{"eye": [1' + b"0" * 400 + b', 0, 0]}'), 400, "401 digits"),  # an integer no float holds
    (posted(b'{"n": 1, "n": 2}'), 400, "appears twice"),
    (posted(b'{"' + b"x" * 120_000 + b'": 1}'), 400, "unknown field"),
    (posted(GOOD.replace(b'"effects": null', b'"effects": "' + b"glow," * 24_000 + b'"')), 400, "at most 256 characters"),
    (posted(b"{}", "²".encode("latin-1")), 400, "ASCII digits"),
    (posted(b"{}", b"two"), 400, "ASCII digits"),
    (posted(b"{}", b"2, 3"), 400, "ASCII digits"),
    (POST + b"\r\n{}", 411, "Content-Length header is required"),
    (POST + b"Transfer-Encoding: chunked\r\n\r\n2\r\n{}\r\n0\r\n\r\n", 411, "no chunked bodies"),
    (posted(b"{}", str(live.MAX_POST_BYTES + 1).encode()), 413, "at most"),
    (posted(b"{}", b"9" * 40), 400, "ASCII digits"),
    (b"GET /api/check HTTP/1.1\r\nHost: x\r\n\r\n", 405, "use POST"),
    (b"GET /api/lit?method=trace&effects=" + b"x" * 250 + b" HTTP/1.0\r\n\r\n", 400, "effects"),
])
def test_a_hostile_request_is_answered_with_one_short_line_of_json(server, data, status, words):
    code, answer = raw(server, data)
    assert code == status, (code, answer)
    error = answer["error"]
    assert words in error, error
    assert "\n" not in error and "Traceback" not in error and len(error) <= 300, error


def test_a_short_body_is_answered_408_once_its_time_is_up(server):
    # It declares 100 bytes, sends 2 and waits: the server answers instead of holding the connection.
    code, answer = raw(server, posted(b"{}", b"100"), timeout=limits.BODY_TIMEOUT_S + 20)
    assert code == 408 and "did not arrive" in answer["error"], answer
    # One that gives up sending (closes its side) is told how much arrived.
    code, answer = raw(server, posted(b"{}", b"100"), close_write=True)
    assert code == 400 and "2 of the 100 bytes" in answer["error"], answer
    assert get(server, "/api/health")[0] == 200


def test_get_on_the_post_endpoint_names_post_and_allows_it(server):
    status, body, headers = get(server, "/api/check")
    assert status == 405 and headers["Allow"] == "POST" and "use POST" in json.loads(body)["error"]


def test_stalled_clients_hold_no_handler_thread(server):
    # More clients than the pool has threads send half a request and stall; a whole request is still
    # answered, well before their header timeout would free a thread (the client's timeout is shorter).
    stalled = [socket.create_connection(server, timeout=30) for _ in range(2 * limits.HANDLER_THREADS)]
    try:
        for connection in stalled:
            connection.sendall(b"GET /api/config HTTP/1.1\r\nHost: x\r\n")
        status, _, _ = get(server, "/api/config", timeout=limits.HEADER_TIMEOUT_S / 2)
        assert status == 200
        assert read_answer(stalled[0])[0] == 408  # and each is answered once its time is up
    finally:
        for connection in stalled:
            connection.close()


# ---------------------------------------------------------------- jobs past their bounds


def test_a_lit_job_past_the_bound_is_refused_naming_its_estimate_and_what_fits(server):
    status, answer = get_json(server, "/api/lit?method=trace&n=4&size=1024x1024&effects=dof:0.5@5x256,ao,soft-shadows")
    assert status == 400 and answer["parameter"] == "effects", answer
    assert "4,947 s" in answer["error"] and "dof:0.5@5x3" in answer["error"] and "size=112x112" in answer["error"]
    status, answer = get_json(server, "/api/lit?method=raster&n=11&size=64x64&effects=dof:0.5@5x256,shadows")
    assert status == 400 and "n=9" in answer["error"], answer
    assert get_json(server, "/api/health")[1]["worker"]["busy"] is None  # refused before it was queued


def _lit(method: str, n: int, size: int, text: str) -> Scene:
    return Scene(n=n, camera=default_camera(size, size), effects=scene_effects.parse(text))


@pytest.mark.parametrize("method, scene, fits, too_much", [
    ("trace", _lit("trace", 4, 1024, "dof:0.5@5x256,ao,soft-shadows"),
     [lambda s: replace(s, effects=replace(s.effects, lens_samples=3)), lambda s: replace(s, camera=default_camera(112, 112))],
     [lambda s: replace(s, effects=replace(s.effects, lens_samples=4)), lambda s: replace(s, camera=default_camera(113, 113))]),
    ("raster", _lit("raster", 11, 64, "dof:0.5@5x256,shadows"),
     [lambda s: replace(s, n=9), lambda s: replace(s, effects=replace(s.effects, lens_samples=23))],
     [lambda s: replace(s, n=10), lambda s: replace(s, effects=replace(s.effects, lens_samples=24))]),
])
def test_the_change_a_refusal_names_is_the_smallest_that_fits(method, scene, fits, too_much):
    with pytest.raises(limits.JobTooLarge):
        limits.check_job(method, scene)
    for change in fits:
        assert limits.check_job(method, change(scene)) <= limits.MAX_JOB_S
    for change in too_much:
        with pytest.raises(limits.JobTooLarge):
            limits.check_job(method, change(scene))
    assert limits.check_job("march", replace(scene, n=4)) is None  # its per-pixel loop cap bounds it


def test_a_call_past_its_timeout_kills_the_render_process_and_the_next_starts_another():
    process = RenderProcess(initialize=dict)
    try:
        process.start()
        first = process.pid
        with pytest.raises(JobTimedOut, match="0.5 s"):
            process.call(time.sleep, 60, timeout=0.5)
        assert process.pid is None and not alive(first)
        process.ensure_running()
        assert process.call(_pid_of_child) == process.pid != first and process.started == 2
    finally:
        process.close()
    assert process.pid is None


def _pid_of_child() -> int:
    import os

    return os.getpid()


SERVE = """
import signal, sys
from compare.demo.server import make_server
server = make_server("127.0.0.1", 0, job_time_limit={limit}{initialize})
print(server.url, flush=True)
signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
try:
    server.serve_forever()
finally:
    server.close()
"""


@contextlib.contextmanager
def _served_with(limit: float = limits.JOB_TIME_LIMIT_S, initialize: str = "", log=None):
    """A demo server subprocess made by ``make_server`` itself (so its time limit can be set): ``(host, port)``."""
    code = SERVE.format(limit=limit, initialize=initialize)
    with open(log or "/dev/null", "w") as errors:
        process = subprocess.Popen([sys.executable, "-c", code], cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=errors,
                                   text=True)
        try:
            url = process.stdout.readline().strip()
            assert url.startswith("http://"), f"the server did not start (exit {process.poll()})"
            wait_healthy(url)
            host, port = url.removeprefix("http://").rstrip("/").split(":")
            yield (host, int(port)), process
        finally:
            process.terminate()
            try:
                process.wait(20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            process.stdout.close()


def test_a_job_past_the_time_limit_is_answered_504_and_the_render_process_replaced(tmp_path):
    with _served_with(limit=5, log=tmp_path / "server.log") as (server, process):
        first = get_json(server, "/api/health")[1]["render_process"]
        status, answer = get_json(server, LONG_TRACE)  # ~19 s of rays: past 5 s, within the 60 s bound
        assert status == 504 and "5 s" in answer["error"] and "\n" not in answer["error"], answer
        assert not alive(first["pid"])
        deadline = time.monotonic() + 60
        while (now := get_json(server, "/api/health")[1]["render_process"])["started"] < 2:
            assert time.monotonic() < deadline, "the render process was not started again"
            time.sleep(0.1)
        assert now["pid"] != first["pid"] and alive(now["pid"])
        assert now["pid"] in descendants(process.pid)
        assert get_json(server, "/api/render?method=march&n=1&size=16x16")[0] == 200  # the new one renders
    assert "Traceback" not in (tmp_path / "server.log").read_text()


# ---------------------------------------------------------------- signals


def _busy_with_a_long_render(server) -> threading.Thread:
    """Ask for a long render on a thread (its answer never comes: the server is stopped) and wait until it runs."""
    def ask():
        with contextlib.suppress(OSError, http.client.HTTPException):  # the server stops under it
            get(server, LONG_TRACE.replace("n=4", "n=5"), timeout=120)

    thread = threading.Thread(target=ask, daemon=True)
    thread.start()
    deadline = time.monotonic() + 60
    while get_json(server, "/api/progress")[1]["busy"] is None:
        assert time.monotonic() < deadline, "the render never started"
        time.sleep(0.05)
    return thread


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_the_server_and_reaps_the_render_process(tmp_path, signum):
    log = tmp_path / "server.log"
    with served(log=log) as (url, process):
        host, port = url.removeprefix("http://").rstrip("/").split(":")
        children = descendants(process.pid)
        render_pid = get_json((host, int(port)), "/api/health")[1]["render_process"]["pid"]
        assert render_pid in children
        _busy_with_a_long_render((host, int(port)))
        process.send_signal(signum)
        process.wait(30)
    # Reaped by the server itself before it exited (a zombie would still have its /proc entry).
    assert stat_fields(render_pid) is None or stat_fields(render_pid)[19] != children[render_pid]
    # multiprocessing's resource tracker (spawn starts one for the server) ends by itself once the
    # server's process has: it reads its pipe's end, a moment later.
    deadline = time.monotonic() + 10
    while left := {pid: command_of(pid) for pid, started in children.items() if alive(pid, started)}:
        assert time.monotonic() < deadline, f"processes left after the server stopped: {left}; its log: " \
                                            f"{log.read_text()[-2000:]}"
        time.sleep(0.05)
    assert process.returncode in (0, 130), log.read_text()[-2000:]
    assert "Traceback" not in log.read_text()


def test_the_render_process_ends_with_a_killed_server():
    with _served_with(initialize=", initialize=dict") as (server, process):
        children = descendants(process.pid)
        assert children
        process.kill()
        process.wait(10)
        deadline = time.monotonic() + 10
        while [pid for pid, started in children.items() if alive(pid, started)]:
            assert time.monotonic() < deadline, "the render process outlived its killed server"
            time.sleep(0.05)


# ---------------------------------------------------------------- 200 clients at once


def _under_load(server, seconds: float) -> dict:
    figures = load.run(server, count=200, seconds=seconds)
    print(json.dumps(figures))  # the figures, for the record (pytest -s shows them)
    assert figures["requests"] > 0 and figures["unanswered"] == 0, figures["outcomes"]
    assert set(figures["health"]["outcomes"]) == {"200"}, figures["health"]
    # The acceptance bound for the demo server, kept although this project's tests hold no
    # timings otherwise: health answered within 0.5 s at p99 under 200 clients on loopback.
    assert figures["health"]["p99_s"] < 0.5, figures["health"]
    assert get_json(server, "/api/health")[1]["ok"] is True
    return figures


def test_200_clients_for_12_s_every_request_answered_and_health_within_half_a_second(server):
    _under_load(server, 12.0)


@pytest.mark.slow
def test_200_clients_for_60_s_every_request_answered_and_health_within_half_a_second(server):
    _under_load(server, 60.0)
