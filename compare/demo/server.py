"""The demo's HTTP server: the page, its static files, the render API and the image cache.

Routes (GET unless said):

``/``                    the page (``static/index.html``)
``/static/<file>``       its scripts and styles, from ``static/`` only
``/api/render?...``      render one method for one view (see ``params``): JSON
``/api/lit?...``         one method drawing the lit view (see ``live``): JSON
``/api/config``          the form's defaults and limits (see ``params.config``)
``/api/live/config``     the live marcher's defaults and limits
``/api/live/shader?...`` the live marcher's WebGL2 shaders (see ``webgl``)
``POST /api/check``      judge the browser's frame against the exact reference (see ``live``)
``/api/health``          liveness, GL renderer, worker, cache and the server's limits
``/api/progress``        what the render worker is doing now
``/img/<key>/<name>.png`` an image of a recent render, from the in-memory cache

GETs that have arrived whole are handled by a fixed pool of
``limits.HANDLER_THREADS`` threads, the rest (POSTs, slow clients) by the
slow lane's (see :meth:`DemoServer.process_request`); at most
``limits.MAX_WAITING`` handlers wait on renders (one more is answered 503 at
once). ``/api/health`` is answered by the accept loop itself, ahead of the
pool's queue, and takes no lock but the cache's own. Every render goes
through the single :class:`~compare.demo.worker.RenderWorker` queue to the
:class:`~compare.demo.worker.RenderProcess`, a child process that owns the
GL context: what renders hold (Embree's BVH build holds the GIL for seconds)
never stalls the HTTP threads. A job is estimated before it is queued
(``limits.check_job``) and ended past its time limit (the child killed and
started again). Every answer is JSON or a file; no handler error reaches the
client as a traceback, and every error line is cropped to a screen.
"""
from __future__ import annotations

import concurrent.futures
import json
import queue
import re
import socket
import sys
import threading
import time
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import urlsplit

from renderers.gl import GLUnavailable
from renderers.registry import GL_METHODS

from .. import inputs
from . import jobs, limits, live, params, static_files, webgl
from .cache import LRUCache
from .worker import JobTimedOut, QueueFull, RenderProcess, RenderWorker, create_gl_context

LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
# A health probe's request line, which the accept loop answers itself.
HEALTH_REQUEST = re.compile(rb"GET /api/health[ ?]")
# ASCII digits only (str.isdigit also takes '²', which int() refuses), at most 12 of them (a terabyte).
CONTENT_LENGTH = re.compile(r"[0-9]{1,12}")
IMAGE_PATH = re.compile(r"/img/([0-9a-f]{16})/(color|diff|steps|status|depth|normal|status_unexplained)\.png")
SECURITY_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "Content-Security-Policy": "default-src 'self'; img-src 'self' data:; frame-ancestors 'none'",
    "Referrer-Policy": "no-referrer",
}


class DemoServer(ThreadingHTTPServer):
    """ThreadingHTTPServer with the demo's render worker and caches.

    Parameters
    ----------
    address : (host, port)
        Where to listen; port 0 picks a free one (see :attr:`url`).
    max_queued : int
        Renders that may wait for the worker before requests get 503.
    cache_entries, cache_bytes : int
        Bounds of the cache of finished renders (JSON and PNGs).
    verbose : bool
        Log every request on stderr.
    initialize : callable
        Run first in the render process (default: make the GL context there);
        a module-level function.
    job_time_limit : float
        Seconds a job may run before the render process is killed and
        started again (``limits.JOB_TIME_LIMIT_S``).
    handler_threads, max_waiting : int
        Threads handling requests, and how many of them may wait on renders
        at once (one more is answered 503).
    """

    daemon_threads = True  # a stalled client never keeps the process alive
    block_on_close = False  # nor does close() wait for handlers still waiting on a render
    allow_reuse_address = True
    request_queue_size = limits.LISTEN_BACKLOG

    def __init__(self, address, max_queued: int = 8, cache_entries: int = 64,
                 cache_bytes: int = 256 * 2**20, verbose: bool = False, initialize=create_gl_context,
                 job_time_limit: float = limits.JOB_TIME_LIMIT_S, handler_threads: int = limits.HANDLER_THREADS,
                 max_waiting: int = limits.MAX_WAITING):
        self.address_family = socket.AF_INET6 if ":" in address[0] else socket.AF_INET
        super().__init__(address, DemoHandler)
        self.verbose = verbose
        self.job_time_limit = job_time_limit
        self.max_waiting = max_waiting
        self.waiting = threading.BoundedSemaphore(max_waiting)
        self.pending: queue.Queue = queue.Queue(limits.MAX_PENDING)  # whole GETs, for the handler pool
        self.slow: queue.Queue = queue.Queue(limits.MAX_PENDING)  # the rest, for the slow lane's threads
        self.results = LRUCache(cache_entries, cache_bytes)
        self.renders = RenderProcess(initialize)
        self.worker = RenderWorker(max_queued, self._start_renders, after_job=self.renders.ensure_running)
        # Daemon threads, not a ThreadPoolExecutor: its threads are joined at exit, and one waiting on a
        # render would hold the process for minutes after Ctrl-C. All started here: a thread started per
        # connection makes the accept loop wait for it to get the GIL.
        for lane, count in ((self.pending, handler_threads), (self.slow, limits.SLOW_LANE_THREADS)):
            for _ in range(count):
                threading.Thread(target=self._handle_from, args=(lane,), daemon=True).start()

    def _start_renders(self) -> dict:
        """The worker thread's first job: start the render process (its GL context), then make this
        process's own context there too, which ``check_feasible`` asks for (it never draws)."""
        info = self.renders.start()
        create_gl_context()
        return info

    def run_job(self, function, request):
        """``function(request)`` in the render process, its result cached under ``request.key()``.

        Runs on the worker thread; the result is cached whether or not the
        client is still waiting, for the next identical request.
        """
        result = self.renders.call(function, request, timeout=self.job_time_limit)
        self.results.put(request.key(), result, size=result.size)
        return result

    @property
    def url(self) -> str:
        """The page's address, e.g. ``http://127.0.0.1:8000/``."""
        host, port = self.server_address[:2]
        return f"http://[{host}]:{port}/" if ":" in host else f"http://{host}:{port}/"

    def start_worker(self) -> None:
        """Start the render worker and wait for its GL context."""
        self.worker.start()

    def close(self) -> None:
        """Stop listening, end the render process (killed if a job still runs) and reap it, stop the worker.

        The render process goes first: the worker thread may be waiting on a
        job that would otherwise run on for minutes.
        """
        self.server_close()
        self.renders.close()
        self.worker.stop()

    def process_request(self, request, client_address):
        """Hand a new connection on by what of it has arrived, without waiting for more.

        ``/api/health``, whole: answered here and now. Any other GET whose
        headers are all in: queued for the handler pool, whose threads so
        never wait on a client. The rest (a POST's body to come, headers
        still arriving or never sent): queued for the slow lane's
        :data:`limits.SLOW_LANE_THREADS`, so slow or stalled clients hold no
        pool thread. Past :data:`limits.MAX_PENDING` in either queue: 503 at once.
        """
        try:
            head = request.recv(4096, socket.MSG_PEEK | socket.MSG_DONTWAIT)
        except OSError:  # nothing arrived yet (BlockingIOError), or the client is gone
            head = b""
        whole = head.startswith(b"GET ") and b"\r\n\r\n" in head
        if whole and HEALTH_REQUEST.match(head):
            return self.process_request_thread(request, client_address)  # on this thread, despite its name
        try:
            (self.pending if whole else self.slow).put_nowait((request, client_address))
        except queue.Full:
            _refuse_at_the_door(request, head)

    def shutdown_request(self, request):
        """End the connection, reading first what the client sent and was never read (a refused body):
        closing with unread bytes sends a reset, which can discard the answer before the client reads it."""
        try:
            request.shutdown(socket.SHUT_WR)
            request.setblocking(False)
            for _ in range(16):  # at most 1 MiB of what has arrived; none is waited for
                if not request.recv(1 << 16):
                    break
        except OSError:
            pass
        self.close_request(request)

    def _handle_from(self, lane: queue.Queue) -> None:
        while True:
            self.process_request_thread(*lane.get())

    def handle_error(self, request, client_address):
        """One line for an unexpected handler error; nothing for a client that hung up."""
        error = sys.exc_info()[1]
        if not isinstance(error, (ConnectionError, TimeoutError)):
            print(inputs.crop(f"demo server: {type(error).__name__}: {error}"), file=sys.stderr)

    def health(self) -> dict:
        """What ``/api/health`` answers: read without taking the worker's lock (only the cache's, briefly)."""
        return {"ok": True, "gl_renderer": self.worker.info.get("GL_RENDERER"), "gl_error": self.worker.init_error,
                "worker": self.worker.progress(), "cache": self.results.stats(),
                "render_process": {"pid": self.renders.pid, "started": self.renders.started},
                "limits": {"max_side": params.MAX_SIDE, "max_mesh_level": params.MAX_MESH_LEVEL,
                           "max_level": _max_level(), "max_march_work": params.MAX_MARCH_WORK,
                           "max_job_s": limits.MAX_JOB_S, "job_time_limit_s": self.job_time_limit,
                           "max_body_bytes": live.MAX_POST_BYTES, "max_waiting": self.max_waiting},
                "pending": self.pending.qsize()}


def _max_level() -> int:
    from scenes.sierpinski import MAX_LEVEL

    return MAX_LEVEL


class DemoHandler(BaseHTTPRequestHandler):
    """One request: routed by path, answered with JSON, a static file or a cached PNG."""

    server_version = "sierpinski-demo/0.1"
    protocol_version = "HTTP/1.0"  # one request per connection: no idle keep-alive threads
    timeout = limits.HEADER_TIMEOUT_S  # seconds each read of the request line and headers may wait

    def do_GET(self):
        self.answer(lambda: self.route(urlsplit(self.path)))

    def do_POST(self):
        if urlsplit(self.path).path != "/api/check":
            return self.refuse_method()
        self.answer(self.api_check)

    def answer(self, handle) -> None:
        """Run ``handle``; a bug there still answers (500, one line) and keeps the server up."""
        try:
            handle()
        except (ConnectionError, TimeoutError):
            pass  # the client hung up or stalled; nobody to answer
        except Exception as error:  # noqa: BLE001
            self.server.handle_error(self.request, self.client_address)
            self.send_json(HTTPStatus.INTERNAL_SERVER_ERROR, {"error": f"internal error: {type(error).__name__}"})

    def refuse_method(self):
        """Anything but GET (and POST to /api/check): 405 naming the method that is served there."""
        if urlsplit(self.path).path == "/api/check":
            text, allow = f"{self.command} is not supported on /api/check: use POST, with the frame as JSON", "POST"
        else:
            text, allow = f"{self.command} is not supported here: use GET (POST only to /api/check)", "GET"
        self.send_json(HTTPStatus.METHOD_NOT_ALLOWED, {"error": inputs.crop(text)}, {"Allow": allow})

    do_PUT = do_DELETE = do_PATCH = do_HEAD = do_OPTIONS = refuse_method

    # http.server's own refusals, sent before any route runs, with what to do instead.
    _FIXES = {HTTPStatus.REQUEST_URI_TOO_LONG: "shorten the query string",
              HTTPStatus.REQUEST_HEADER_FIELDS_TOO_LARGE: "send fewer or shorter headers",
              HTTPStatus.NOT_IMPLEMENTED: "use GET (POST only to /api/check)",
              HTTPStatus.BAD_REQUEST: "send an HTTP/1.0 or 1.1 request line: METHOD /path HTTP/1.1",
              HTTPStatus.HTTP_VERSION_NOT_SUPPORTED: "send HTTP/1.0 or HTTP/1.1"}

    def send_error(self, code, message=None, explain=None):
        """http.server's refusals (414 URI too long, 431 headers too large, 501 unknown method, 400 bad request
        line) as JSON like every other answer, not its HTML page; the connection is closed after."""
        status = HTTPStatus(code)
        self.close_connection = True
        fix = self._FIXES.get(status)
        text = f"{message or status.phrase}: {fix}" if fix else (message or status.phrase)
        if getattr(self, "command", None) == "HEAD" or code < 200 or code in (204, 304):
            self.send_response(code)
            return self.end_headers()
        self.send_json(status, {"error": inputs.crop(text)}, {"Connection": "close"})

    def parse_request(self) -> bool:
        """http.server's parse of the request line and headers; a client that stalls in its headers is answered
        408 (http.server itself would close without a word)."""
        try:
            return super().parse_request()
        except TimeoutError:
            self.send_timeout(f"the request's headers (each read within {limits.HEADER_TIMEOUT_S:g} s)",
                              "send the request line and headers at once, ending in a blank line")
            return False

    def send_timeout(self, what: str, fix: str) -> None:
        """408 for a client that stopped sending ``what``; the connection is closed after."""
        self.close_connection = True
        try:
            self.send_json(HTTPStatus.REQUEST_TIMEOUT, {
                "error": f"{what} did not arrive: {fix}"}, {"Connection": "close"})
        except OSError:
            pass  # it stopped reading too

    def route(self, url) -> None:
        """Answer ``url`` (a urlsplit result) by its path."""
        path = url.path
        if path in ("/", "/index.html"):
            self.send_static("index.html")
        elif path.startswith("/static/"):
            self.send_static(path[len("/static/"):])
        elif path == "/api/render":
            self.api_render(url.query)
        elif path == "/api/lit":
            self.api_lit(url.query)
        elif path == "/api/config":
            self.send_json(HTTPStatus.OK, params.config())
        elif path == "/api/live/config":
            self.send_json(HTTPStatus.OK, live.config())
        elif path == "/api/live/shader":
            self.api_live_shader(url.query)
        elif path == "/api/check":
            self.refuse_method()
        elif path == "/api/health":
            self.send_json(HTTPStatus.OK, self.server.health())
        elif path == "/api/progress":
            self.send_json(HTTPStatus.OK, self.server.worker.progress())
        elif path.startswith("/img/"):
            self.send_image(path)
        else:
            self.send_json(HTTPStatus.NOT_FOUND, {"error": "not found: see /api/health and /"})

    def gl_ready(self, method: str) -> None:
        """Raise GLUnavailable while ``method`` needs GL and the render process has none (yet)."""
        server = self.server
        # GL methods are checked (check_feasible asks for the context) only once the
        # worker has made it: the context must never be first made on this thread.
        if method in GL_METHODS and not server.worker.ready:
            raise GLUnavailable("the render worker is still making its OpenGL context: try again shortly")
        if method in GL_METHODS and server.worker.init_error:
            raise GLUnavailable(server.worker.init_error)

    def api_render(self, query: str) -> None:
        """Validate, look in the cache, else render on the worker and wait."""
        self.render_view(jobs.render_view, lambda: params.parse_request(query), params.check_within_limits,
                         lambda request: request.method)

    def api_lit(self, query: str) -> None:
        """One method drawing the lit view (the effects it cannot draw left out, named)."""
        self.render_view(jobs.render_lit, lambda: live.parse_lit_request(query), live.check_lit_within_limits,
                         lambda request: request.view.method)

    def render_view(self, job, parse, check, method_of) -> None:
        """``parse()`` a view request and ``check`` it (400 naming the parameter; 503 while its method has no GL),
        then answer ``job(request)``."""
        try:
            request = parse()
            self.gl_ready(method_of(request))
            check(request)
        except params.BadParameter as error:
            return self.send_bad(error)
        except GLUnavailable as error:
            return self.send_json(HTTPStatus.SERVICE_UNAVAILABLE, {"error": inputs.crop(f"{method_of(request)}: {error}")})
        self.run_and_answer(job, request)

    def api_live_shader(self, query: str) -> None:
        """The live marcher's shaders: text work, answered on this thread."""
        try:
            arguments = live.parse_shader_query(query)
        except params.BadParameter as error:
            return self.send_bad(error)
        self.send_json(HTTPStatus.OK, webgl.live_sources(**arguments))

    def api_check(self) -> None:
        """``POST /api/check``: the browser's frame, judged against the exact reference in the render process."""
        if self.headers.get_content_type() != "application/json":
            return self.send_json(HTTPStatus.UNSUPPORTED_MEDIA_TYPE,
                                  {"error": "post the frame as Content-Type: application/json", "parameter": "body"})
        length = self.body_length()
        if length is None:
            return
        try:
            body = self.read_body(length)
        except TimeoutError:
            return self.send_timeout(f"the body's {length:,} bytes (all within {limits.BODY_TIMEOUT_S:g} s)",
                                     "send the whole body at once, with a Content-Length of the bytes sent")
        try:
            if len(body) != length:
                raise params.BadParameter("body", f"the body ended after {len(body):,} of the {length:,} bytes its "
                                                  "Content-Length said: send them all")
            posted = live.parse_posted_frame(body)
        except params.BadParameter as error:
            return self.send_bad(error)
        self.run_and_answer(jobs.judge_frame, posted)

    def body_length(self) -> int | None:
        """The body's Content-Length, held to ``live.MAX_POST_BYTES``; None once refused (400, 411 or 413)."""
        given = self.headers.get_all("Content-Length") or []
        refusal = None
        if self.headers.get("Transfer-Encoding") or not given:
            refusal = (HTTPStatus.LENGTH_REQUIRED, "a Content-Length header is required (no chunked bodies): "
                                                   "send the body's size in bytes")
        elif len(given) > 1 or not CONTENT_LENGTH.fullmatch(given[0].strip()):
            refusal = (HTTPStatus.BAD_REQUEST, f"Content-Length must be one whole number of bytes in ASCII digits, "
                                               f"got {', '.join(repr(inputs.crop(v, 40)) for v in given)}")
        elif int(given[0]) > live.MAX_POST_BYTES:
            refusal = (HTTPStatus.REQUEST_ENTITY_TOO_LARGE,
                       f"the frame is {int(given[0]):,} bytes; at most {live.MAX_POST_BYTES:,} are read "
                       f"(up to {live.MAX_POST_SIDE}x{live.MAX_POST_SIDE} pixels): post a smaller frame")
        if refusal is not None:
            self.close_connection = True  # what was sent of the body is never read
            self.send_json(refusal[0], {"error": inputs.crop(refusal[1]), "parameter": "body"},
                           {"Connection": "close"})
            return None
        return int(given[0])

    def read_body(self, length: int) -> bytes:
        """The body's bytes as they arrive within ``limits.BODY_TIMEOUT_S`` in all (TimeoutError past it), fewer
        where the client closes first: a deadline for the whole body, since a per-read timeout alone lets a
        client hold the thread with a byte every few seconds."""
        deadline = time.monotonic() + limits.BODY_TIMEOUT_S
        chunks, got = [], 0
        try:
            while got < length:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError
                self.connection.settimeout(left)
                chunk = self.rfile.read1(min(length - got, 1 << 16))
                if not chunk:
                    break
                chunks.append(chunk)
                got += len(chunk)
        finally:
            self.connection.settimeout(self.timeout)
        return b"".join(chunks)

    def run_and_answer(self, function, request) -> None:
        """Answer from the cache, else run ``function(request)`` in the render process and wait (503 at once
        when :data:`limits.MAX_WAITING` handlers wait already, so the rest of the pool stays free)."""
        server = self.server
        cached = server.results.get(request.key())
        if cached is not None:
            return self.send_json(HTTPStatus.OK, {**cached.record, "cached": True})
        if not server.waiting.acquire(blocking=False):
            return self.send_json(HTTPStatus.SERVICE_UNAVAILABLE, {
                "error": f"{server.max_waiting} requests are waiting for renders already: try again in a moment"},
                {"Retry-After": "1"})
        try:
            future = server.worker.submit(request.key(), request.describe(),
                                          lambda: server.run_job(function, request))
            result = future.result(timeout=limits.RENDER_WAIT_S)
        except Exception as error:  # noqa: BLE001  each kind answered by send_failure
            return self.send_failure(request, error)
        finally:
            server.waiting.release()
        self.send_json(HTTPStatus.OK, {**result.record, "cached": False})

    def send_failure(self, request, error: Exception) -> None:
        """The answer to a job that did not give a result: a full queue or a long wait (503), a job past its
        time limit (504), the renderer's own failure (500, its first line)."""
        if isinstance(error, QueueFull):
            return self.send_json(HTTPStatus.SERVICE_UNAVAILABLE, {"error": str(error)}, {"Retry-After": "1"})
        if self.server.renders.closed:  # the job was ended by the server's own stop: nothing to report
            return self.send_json(HTTPStatus.SERVICE_UNAVAILABLE, {"error": "the server is stopping: start it again"})
        if isinstance(error, concurrent.futures.TimeoutError):
            return self.send_json(HTTPStatus.SERVICE_UNAVAILABLE, {"error": inputs.crop(
                f"{request.describe()} is still rendering after {limits.RENDER_WAIT_S:.0f} s: ask again later, "
                "the result will be cached")})
        if isinstance(error, JobTimedOut):
            print(inputs.crop(f"demo server: {request.describe()}: {error}"), file=sys.stderr)
            return self.send_json(HTTPStatus.GATEWAY_TIMEOUT, {"error": inputs.crop(
                f"{request.describe()} ran past the demo server's {self.server.job_time_limit:g} s a job and was "
                "stopped: ask for less (a smaller size, fewer lens samples or effects)")})
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        detail = " | ".join(line.strip() for line in str(error).splitlines()[:12] if line.strip())
        print(inputs.crop(f"demo server: {request.describe()} failed: {type(error).__name__}: {detail}", 1000),
              file=sys.stderr)
        self.send_json(HTTPStatus.INTERNAL_SERVER_ERROR, {"error": inputs.crop(f"{request.describe()} failed: {reason}")})

    def send_bad(self, error: params.BadParameter) -> None:
        """400 naming the parameter, its line cropped to a screen (a value may be long)."""
        self.send_json(HTTPStatus.BAD_REQUEST, {"error": inputs.crop(error), "parameter": inputs.crop(error.parameter, 80)})

    def send_image(self, path: str) -> None:
        """``/img/<key>/<name>.png`` from the cache of recent renders, or 404."""
        match = IMAGE_PATH.fullmatch(path)
        result = self.server.results.get(match.group(1)) if match else None
        if result is None or match.group(2) not in result.images:
            return self.send_json(HTTPStatus.NOT_FOUND, {"error": "no such image (renders are cached for a while only): "
                                                                  "ask /api/render again"})
        # Keys name the parameters and rendering is deterministic: an image never changes.
        self.send_body(HTTPStatus.OK, result.images[match.group(2)], "image/png", {"Cache-Control": "max-age=3600"})

    def send_static(self, relative: str) -> None:
        """A file of ``static/`` (see :func:`static_files.resolve`), or its refusal as JSON."""
        try:
            path = static_files.resolve(relative)
        except static_files.Refused as refusal:
            return self.send_json(refusal.status, {"error": str(refusal)})
        self.send_body(HTTPStatus.OK, path.read_bytes(), static_files.content_type(path), {"Cache-Control": "no-cache"})

    def send_json(self, status, body: dict, headers: dict | None = None) -> None:
        """``body`` as strict JSON (``allow_nan=False``: callers pass ``jsonable`` values)."""
        data = json.dumps(body, allow_nan=False).encode()
        self.send_body(status, data, "application/json", {"Cache-Control": "no-store", **(headers or {})})

    def send_body(self, status, data: bytes, content_type: str, headers: dict | None = None) -> None:
        """One complete response: status, headers (with the security ones), body."""
        self.send_response(status)
        for name, value in {"Content-Type": content_type, "Content-Length": str(len(data)),
                            **SECURITY_HEADERS, **(headers or {})}.items():
            self.send_header(name, value)
        self.end_headers()
        self.wfile.write(data)

    def log_message(self, format, *args):
        """Request log lines on stderr, only with ``--verbose``."""
        if getattr(self.server, "verbose", False):
            sys.stderr.write(f"{self.address_string()} - {format % args}\n")


def _refuse_at_the_door(connection, head: bytes) -> None:
    """503 for a connection past :data:`limits.MAX_PENDING`, written by the accept loop without waiting on it.

    What the client sent is read first (as much as has arrived), since
    closing a socket with unread bytes resets the connection instead of
    delivering the answer.
    """
    body = json.dumps({"error": f"the server has {limits.MAX_PENDING} connections waiting already: try again "
                                "in a moment"}).encode()
    try:
        connection.recv(max(len(head), 1), socket.MSG_DONTWAIT)
        connection.setblocking(False)
        connection.send(b"HTTP/1.0 503 Service Unavailable\r\nContent-Type: application/json\r\nRetry-After: 1\r\n"
                        b"Connection: close\r\nContent-Length: %d\r\n\r\n%s" % (len(body), body))
        connection.shutdown(socket.SHUT_WR)
    except OSError:
        pass  # it is gone, or its buffer is full: nothing more to do without waiting
    connection.close()


def make_server(host: str = "127.0.0.1", port: int = 8000, **options) -> DemoServer:
    """A listening :class:`DemoServer` with its worker started (GL made on the worker thread).

    Raises OSError when the address cannot be bound.
    """
    server = DemoServer((host, port), **options)
    try:
        server.start_worker()
    except BaseException:
        server.server_close()
        raise
    return server


def is_loopback(host: str) -> bool:
    """Whether ``host`` is reachable from this machine only."""
    return host in LOOPBACK_HOSTS or host.startswith("127.")
