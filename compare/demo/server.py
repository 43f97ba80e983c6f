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

Requests are handled on one thread each (ThreadingHTTPServer). Every render
goes through the single :class:`~compare.demo.worker.RenderWorker` queue to
the :class:`~compare.demo.worker.RenderProcess`, a child process that owns
the GL context: what renders hold (Embree's BVH build holds the GIL for
seconds) never stalls the HTTP threads, so ``/api/health`` answers at once.
Every answer is JSON or a file; no handler error reaches the client as a
traceback.
"""
from __future__ import annotations

import concurrent.futures
import json
import re
import socket
import sys
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import urlsplit

from renderers.gl import GLUnavailable
from renderers.registry import GL_METHODS

from . import jobs, live, params, static_files, webgl
from .cache import LRUCache
from .worker import QueueFull, RenderProcess, RenderWorker, create_gl_context

LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
# A render the client waits for at most this long; it goes on and is cached.
RENDER_WAIT_S = 300.0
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
    """

    daemon_threads = True  # a stalled client never keeps the process alive
    allow_reuse_address = True
    request_queue_size = 64

    def __init__(self, address, max_queued: int = 8, cache_entries: int = 64,
                 cache_bytes: int = 256 * 2**20, verbose: bool = False, initialize=create_gl_context):
        self.address_family = socket.AF_INET6 if ":" in address[0] else socket.AF_INET
        super().__init__(address, DemoHandler)
        self.verbose = verbose
        self.results = LRUCache(cache_entries, cache_bytes)
        self.renders = RenderProcess(initialize)
        self.worker = RenderWorker(max_queued, self._start_renders)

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
        result = self.renders.call(function, request)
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
        """Stop listening, let the worker finish and end the render process."""
        self.server_close()
        self.worker.stop()
        self.renders.stop()

    def handle_error(self, request, client_address):
        """One line for an unexpected handler error; nothing for a client that hung up."""
        error = sys.exc_info()[1]
        if not isinstance(error, (ConnectionError, TimeoutError)):
            print(f"demo server: {type(error).__name__}: {error}", file=sys.stderr)

    def health(self) -> dict:
        """What ``/api/health`` answers."""
        return {"ok": True, "gl_renderer": self.worker.info.get("GL_RENDERER"), "gl_error": self.worker.init_error,
                "worker": self.worker.progress(), "cache": self.results.stats(),
                "limits": {"max_side": params.MAX_SIDE, "max_mesh_level": params.MAX_MESH_LEVEL,
                           "max_level": _max_level(), "max_march_work": params.MAX_MARCH_WORK}}


def _max_level() -> int:
    from scenes.sierpinski import MAX_LEVEL

    return MAX_LEVEL


class DemoHandler(BaseHTTPRequestHandler):
    """One request: routed by path, answered with JSON, a static file or a cached PNG."""

    server_version = "sierpinski-demo/0.1"
    protocol_version = "HTTP/1.0"  # one request per connection: no idle keep-alive threads
    timeout = 30  # seconds a client may take to send its request

    def do_GET(self):
        self.answer(lambda: self.route(urlsplit(self.path)))

    def do_POST(self):
        path = urlsplit(self.path).path
        if path != "/api/check":
            return self.refuse_method()
        self.answer(self.api_check)

    def answer(self, handle) -> None:
        """Run ``handle``; a bug there still answers (500, one line) and keeps the server up."""
        try:
            handle()
        except (ConnectionError, TimeoutError):
            pass  # the client hung up; nobody to answer
        except Exception as error:  # noqa: BLE001
            self.server.handle_error(self.request, self.client_address)
            self.send_json(HTTPStatus.INTERNAL_SERVER_ERROR, {"error": f"internal error: {type(error).__name__}"})

    def refuse_method(self):
        """Anything but GET (and POST to /api/check): 405 naming what is served."""
        self.send_json(HTTPStatus.METHOD_NOT_ALLOWED,
                       {"error": f"{self.command} is not supported here: use GET (POST only to /api/check)"},
                       {"Allow": "GET, POST" if urlsplit(self.path).path == "/api/check" else "GET"})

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
        self.send_json(status, {"error": text.splitlines()[0]}, {"Connection": "close"})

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
            return self.send_json(HTTPStatus.SERVICE_UNAVAILABLE, {"error": f"{method_of(request)}: {error}"})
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
        length = self.headers.get("Content-Length")
        if self.headers.get_content_type() != "application/json":
            return self.send_json(HTTPStatus.UNSUPPORTED_MEDIA_TYPE,
                                  {"error": "post the frame as Content-Type: application/json", "parameter": "body"})
        if length is None or not length.isdigit():
            return self.send_json(HTTPStatus.LENGTH_REQUIRED,
                                  {"error": "a Content-Length header is required", "parameter": "body"})
        if int(length) > live.MAX_POST_BYTES:
            return self.send_json(HTTPStatus.REQUEST_ENTITY_TOO_LARGE, {
                "error": f"the frame is {int(length):,} bytes; at most {live.MAX_POST_BYTES:,} are read "
                         f"(up to {live.MAX_POST_SIDE}x{live.MAX_POST_SIDE} pixels)", "parameter": "body"})
        body = self.rfile.read(int(length))
        try:
            if len(body) != int(length):
                raise params.BadParameter("body", f"the body ended after {len(body):,} of {int(length):,} bytes")
            posted = live.parse_posted_frame(body)
        except params.BadParameter as error:
            return self.send_bad(error)
        self.run_and_answer(jobs.judge_frame, posted)

    def run_and_answer(self, function, request) -> None:
        """Answer from the cache, else run ``function(request)`` in the render process and wait."""
        server = self.server
        cached = server.results.get(request.key())
        if cached is not None:
            return self.send_json(HTTPStatus.OK, {**cached.record, "cached": True})
        try:
            future = server.worker.submit(request.key(), request.describe(),
                                          lambda: server.run_job(function, request))
            result = future.result(timeout=RENDER_WAIT_S)
        except QueueFull as error:
            return self.send_json(HTTPStatus.SERVICE_UNAVAILABLE, {"error": str(error)}, {"Retry-After": "1"})
        except concurrent.futures.TimeoutError:
            return self.send_json(HTTPStatus.SERVICE_UNAVAILABLE, {
                "error": f"{request.describe()} is still rendering after {RENDER_WAIT_S:.0f} s: ask again "
                         "later, the result will be cached"})
        except Exception as error:  # noqa: BLE001  the renderer's own failure, reported as its first line
            reason = str(error).splitlines()[0] if str(error) else type(error).__name__
            detail = " | ".join(line.strip() for line in str(error).splitlines()[:12] if line.strip())
            print(f"demo server: {request.describe()} failed: {type(error).__name__}: {detail}", file=sys.stderr)
            return self.send_json(HTTPStatus.INTERNAL_SERVER_ERROR, {"error": f"{request.describe()} failed: {reason}"})
        self.send_json(HTTPStatus.OK, {**result.record, "cached": False})

    def send_bad(self, error: params.BadParameter) -> None:
        self.send_json(HTTPStatus.BAD_REQUEST, {"error": str(error).splitlines()[0], "parameter": error.parameter})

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
