"""The demo's HTTP server: a Starlette app served by uvicorn (:class:`DemoServer`, ``python -m compare serve``), its
renders in a child process, its answers cached. Every answer is JSON or a file, every error one line. Requests
are answered on one event loop (a posted frame parsed and shaders written on a few threads beside it), and every
render goes through the one :class:`~compare.demo.worker.RenderWorker` queue in the
:class:`~compare.demo.worker.RenderProcess`, so nothing a render holds stalls an answer.
"""
from __future__ import annotations

import asyncio
import concurrent.futures
import functools
import json
import logging
import re
import socket
import sys

import anyio
import uvicorn
from starlette.applications import Starlette
from starlette.exceptions import HTTPException
from starlette.requests import ClientDisconnect
from starlette.responses import FileResponse, Response
from starlette.routing import Mount, Route

from renderers.gl import GLUnavailable
from renderers.registry import GL_METHODS

from .. import inputs
from . import jobs, limits, live, params, webgl
from .cache import LRUCache
from .door import SERVER_NAME, Acceptor, Door, Protocol
from .static_files import CONTENT_TYPES, STATIC_ROOT, StaticFolder
from .worker import (
    JobTimedOut,
    QueueFull,
    RenderProcess,
    RenderWorker,
    create_gl_context,
)

LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
# ASCII digits only (str.isdigit also takes '²', which int() refuses), at most 12 of them (a terabyte).
CONTENT_LENGTH = re.compile(r"[0-9]{1,12}")
IMAGE_PATH = re.compile(r"/img/([0-9a-f]{16})/(color|diff|steps|status|depth|normal|status_unexplained)\.png")
NOT_FOUND = "not found: see /api/health and /"


def json_response(status: int, body: dict, headers: dict | None = None) -> Response:
    """``body`` as strict JSON (``allow_nan=False``: callers pass ``jsonable`` values), never cached."""
    return Response(json.dumps(body, allow_nan=False).encode(), status, media_type="application/json",
                    headers={"Cache-Control": "no-store", **(headers or {})})


def bad(error: params.BadParameter) -> Response:
    """400 naming the parameter, its line cropped to a screen (a value may be long)."""
    return json_response(400, {"error": inputs.crop(error), "parameter": inputs.crop(error.parameter, 80)})


class DemoServer:
    """The demo's app, its render worker and caches, listening on ``address`` from construction on.

    ``address`` is ``(host, port)`` (port 0 picks a free one, see :attr:`url`); ``max_queued`` renders may
    wait for the worker before requests get 503; ``cache_entries`` and ``cache_bytes`` bound the finished
    renders kept; ``initialize`` runs first in the render process (default: its GL context);
    ``job_time_limit`` is the seconds a job may run before that process is replaced; ``handler_threads``
    parse and check requests; ``max_waiting`` requests may wait on renders at once. Raises OSError when
    the address cannot be bound.

    Routes (GET unless said): ``/`` the page; ``/static/<file>`` its files, from ``static/`` only;
    ``/api/render`` and ``/api/lit`` one method drawing one view (``params``), JSON; ``/api/config`` and
    ``/api/live/config`` the forms' defaults and limits; ``/api/live/shader`` the live marcher's WebGL2 shaders;
    ``/api/live/raster`` the live raster's programs and the mesh's constants;
    ``POST /api/check`` the browser's frame judged (``live``); ``/api/health`` and ``/api/progress``;
    ``/img/<key>/<name>.png`` an image of a recent render.
    """

    def __init__(self, address, max_queued: int = 8, cache_entries: int = 64, cache_bytes: int = 256 * 2**20,
                 verbose: bool = False, initialize=create_gl_context,
                 job_time_limit: float = limits.JOB_TIME_LIMIT_S, handler_threads: int = limits.HANDLER_THREADS,
                 max_waiting: int = limits.MAX_WAITING):
        self.socket = _listen(address)
        self.verbose = verbose
        self.job_time_limit = job_time_limit
        self.handler_threads = handler_threads
        self.max_waiting = max_waiting
        self.waiting = 0  # requests waiting on a render (counted on the event loop: no lock)
        self._limiter = None  # made on the event loop, at its first use
        self.results = LRUCache(cache_entries, cache_bytes)
        self.renders = RenderProcess(initialize)
        self.worker = RenderWorker(max_queued, self._start_renders, after_job=self.renders.ensure_running)
        self.door = Door(self._app())

    def _app(self) -> Starlette:
        page = Route("/", self.page)
        app = Starlette(routes=[
            page, Route("/index.html", self.page), Mount("/static", StaticFolder()),
            Route("/api/render", self.api_render), Route("/api/lit", self.api_lit),
            Route("/api/config", self.api_config), Route("/api/live/config", self.api_live_config),
            Route("/api/live/shader", self.api_live_shader), Route("/api/live/raster", self.api_live_raster), Route("/api/check", self.api_check, methods=["POST"]),
            Route("/api/health", self.api_health), Route("/api/progress", self.api_progress),
            Route("/img/{key}/{name}", self.image),
        ], exception_handlers={HTTPException: _http_error, Exception: _internal_error})
        app.router.redirect_slashes = False  # /api/health/ is not found, as any other unknown path
        return app

    def _start_renders(self) -> dict:
        """The worker thread's first job: start the render process (its GL context), then make this
        process's own context there too, which ``check_feasible`` asks for (it never draws)."""
        info = self.renders.start()
        create_gl_context()
        return info

    def run_job(self, function, request):
        """``function(request)`` in the render process, its result cached under ``request.key()`` (on the
        worker thread, whether or not the client still waits)."""
        result = self.renders.call(function, request, timeout=self.job_time_limit)
        self.results.put(request.key(), result, size=result.size)
        return result

    @property
    def url(self) -> str:
        """The page's address, e.g. ``http://127.0.0.1:8000/``."""
        host, port = self.socket.getsockname()[:2]
        return f"http://[{host}]:{port}/" if ":" in host else f"http://{host}:{port}/"

    def start_worker(self) -> None:
        """Start the render worker and wait for its GL context."""
        self.worker.start()

    def serve_forever(self) -> None:
        """Answer requests until SIGINT or SIGTERM: the render process is ended first, then uvicorn stops
        and raises the signal again for the caller's own handler."""
        config = uvicorn.Config(
            self.door, http=Protocol, loop="asyncio", interface="asgi3", lifespan="off", log_config=None,
            access_log=self.verbose, proxy_headers=False, server_header=False, headers=[("Server", SERVER_NAME)],
            h11_max_incomplete_event_size=limits.MAX_HEAD_BYTES, timeout_keep_alive=limits.KEEP_ALIVE_S,
            timeout_graceful_shutdown=limits.STOP_S, backlog=limits.LISTEN_BACKLOG)
        _log_to_stderr(self.verbose)
        _Uvicorn(config, self.socket, self.health, before_stop=self.renders.close).run()

    def close(self) -> None:
        """Stop listening, end the render process (killed if a job still runs) and reap it, stop the worker."""
        self.socket.close()
        self.renders.close()
        self.worker.stop()

    def health(self) -> dict:
        """What ``/api/health`` answers: read without waiting on the worker (the cache's lock only, briefly)."""
        from scenes.sierpinski import MAX_LEVEL

        return {"ok": True, "gl_renderer": self.worker.info.get("GL_RENDERER"), "gl_error": self.worker.init_error,
                "worker": self.worker.progress(), "cache": self.results.stats(),
                "render_process": {"pid": self.renders.pid, "started": self.renders.started},
                "limits": {"max_side": limits.MAX_SIDE, "max_mesh_level": limits.MAX_MESH_LEVEL,
                           "max_level": MAX_LEVEL, "max_march_work": limits.MAX_MARCH_WORK,
                           "max_job_s": limits.MAX_JOB_S, "job_time_limit_s": self.job_time_limit,
                           "max_body_bytes": limits.MAX_POST_BYTES, "max_waiting": self.max_waiting},
                "in_flight": self.door.in_flight}

    async def _on_thread(self, function, *args):
        """``function(*args)`` on one of :attr:`handler_threads` threads, the event loop free meanwhile."""
        if self._limiter is None:
            self._limiter = anyio.CapacityLimiter(self.handler_threads)
        return await anyio.to_thread.run_sync(function, *args, limiter=self._limiter)

    # Every endpoint is a coroutine: Starlette runs a plain function on a thread, a hop these answers never need.
    async def api_config(self, _request) -> Response:
        return _constant_json(params.config)

    async def api_live_config(self, _request) -> Response:
        return _constant_json(live.config)

    async def api_health(self, _request) -> Response:
        return json_response(200, self.health())

    async def api_progress(self, _request) -> Response:
        return json_response(200, self.worker.progress())

    async def page(self, _request) -> Response:
        return FileResponse(STATIC_ROOT / "index.html", media_type=CONTENT_TYPES[".html"],
                            headers={"Cache-Control": "no-cache"})

    def gl_ready(self, method: str) -> None:
        """Raise GLUnavailable while ``method`` needs GL and the render process has none (yet)."""
        # GL methods are checked (check_feasible asks for the context) only once the worker has made it:
        # the context must never be first made on a handler thread.
        if method in GL_METHODS and not self.worker.ready:
            raise GLUnavailable("the render worker is still making its OpenGL context: try again shortly")
        if method in GL_METHODS and self.worker.init_error:
            raise GLUnavailable(self.worker.init_error)

    async def api_render(self, request) -> Response:
        return await self.render_view(request, jobs.render_view, params.parse_request, params.check_within_limits,
                                      lambda view: view.method)

    async def api_lit(self, request) -> Response:
        """One method drawing the lit view (the effects it cannot draw left out, named)."""
        return await self.render_view(request, jobs.render_lit, params.parse_lit_request,
                                      live.check_lit_within_limits, lambda lit: lit.view.method)

    async def render_view(self, request, job, parse, check, method_of) -> Response:
        """Parse a view query and ``check`` it (400 naming the parameter; 503 while its method has no GL),
        then answer ``job`` of it."""
        try:
            view = parse(request.query_params.multi_items())
            if view.key() not in self.results:  # a cached view passed its checks already
                self.gl_ready(method_of(view))
                check(view)  # arithmetic on the parameters, a millisecond at most: on the loop, no thread hop
        except params.BadParameter as error:
            return bad(error)
        except GLUnavailable as error:
            return json_response(503, {"error": inputs.crop(f"{method_of(view)}: {error}")})
        return await self.run_and_answer(job, view)

    async def api_live_shader(self, request) -> Response:
        try:
            arguments = params.parse_shader_query(request.query_params.multi_items())
        except params.BadParameter as error:
            return bad(error)
        return json_response(200, await self._on_thread(lambda: webgl.live_sources(**arguments)))

    async def api_live_raster(self, request) -> Response:
        """``/api/live/raster``: the live raster's programs and the mesh's constants (no parameters)."""
        for name, _ in request.query_params.multi_items():
            return bad(params.BadParameter(name[:limits.MAX_VALUE_CHARS] or "query",
                                           "unknown parameter: /api/live/raster takes none"))
        return json_response(200, await self._on_thread(webgl.raster_sources))

    async def api_check(self, request) -> Response:
        """``POST /api/check``: the browser's frame, judged against the exact reference in the render process."""
        content_type = request.headers.get("content-type", "").split(";")[0].strip().lower()
        if content_type != "application/json":
            return json_response(415, {"error": "post the frame as Content-Type: application/json",
                                       "parameter": "body"}, {"Connection": "close"})  # its body is never read
        length = body_length(request.headers)
        if isinstance(length, Response):
            return length
        try:
            body = await asyncio.wait_for(read_body(request, length), limits.BODY_TIMEOUT_S)
        except asyncio.TimeoutError:
            return json_response(408, {"error": f"the body's {length:,} bytes (all within {limits.BODY_TIMEOUT_S:g} "
                                                "s) did not arrive: send the whole body at once, with a "
                                                "Content-Length of the bytes sent"}, {"Connection": "close"})
        try:
            if len(body) != length:
                raise params.BadParameter("body", f"the body ended after {len(body):,} of the {length:,} bytes its "
                                                  "Content-Length said: send them all")
            posted = await self._on_thread(live.parse_posted_frame, body)
        except params.BadParameter as error:
            return bad(error)
        return await self.run_and_answer(jobs.judge_frame, posted)

    async def run_and_answer(self, function, request) -> Response:
        """Answer from the cache, else run ``function(request)`` in the render process and wait (503 at once
        when :attr:`max_waiting` requests wait already)."""
        cached = self.results.get(request.key())
        if cached is not None:
            return json_response(200, {**cached.record, "cached": True})
        if self.waiting >= self.max_waiting:
            return json_response(503, {"error": f"{self.max_waiting} requests are waiting for renders already: "
                                                "try again in a moment"}, {"Retry-After": "1"})
        self.waiting += 1
        try:
            future = asyncio.wrap_future(self.worker.submit(request.key(), request.describe(),
                                                            lambda: self.run_job(function, request)))
            future.add_done_callback(_retrieve)
            # shielded: a client's timeout or the server's stop never cancels the job, which others may share
            result = await asyncio.wait_for(asyncio.shield(future), limits.RENDER_WAIT_S)
        except Exception as error:  # noqa: BLE001  each kind answered by failure
            return self.failure(request, error)
        finally:
            self.waiting -= 1
        return json_response(200, {**result.record, "cached": False})

    def failure(self, request, error: Exception) -> Response:
        """The answer to a job that did not give a result: a full queue or a long wait (503), a job past its
        time limit (504), the renderer's own failure (500, its first line)."""
        if isinstance(error, QueueFull):
            return json_response(503, {"error": str(error)}, {"Retry-After": "1"})
        if self.renders.closed:  # the job was ended by the server's own stop: nothing to report
            return json_response(503, {"error": "the server is stopping: start it again"})
        if isinstance(error, (asyncio.TimeoutError, concurrent.futures.TimeoutError)):
            return json_response(503, {"error": inputs.crop(
                f"{request.describe()} is still rendering after {limits.RENDER_WAIT_S:.0f} s: ask again later, "
                "the result will be cached")})
        if isinstance(error, JobTimedOut):
            print(inputs.crop(f"demo server: {request.describe()}: {error}"), file=sys.stderr, flush=True)
            return json_response(504, {"error": inputs.crop(
                f"{request.describe()} ran past the demo server's {self.job_time_limit:g} s a job and was "
                "stopped: ask for less (a smaller size, fewer lens samples or effects)")})
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        detail = " | ".join(line.strip() for line in str(error).splitlines()[:12] if line.strip())
        print(inputs.crop(f"demo server: {request.describe()} failed: {type(error).__name__}: {detail}", 1000),
              file=sys.stderr, flush=True)
        return json_response(500, {"error": inputs.crop(f"{request.describe()} failed: {reason}")})

    async def image(self, request) -> Response:
        """``/img/<key>/<name>.png`` from the cache of recent renders, or 404."""
        match = IMAGE_PATH.fullmatch(request.url.path)
        result = self.results.get(match.group(1)) if match else None
        if result is None or match.group(2) not in result.images:
            return json_response(404, {"error": "no such image (renders are cached for a while only): "
                                                "ask /api/render again"})
        # Keys name the parameters and rendering is deterministic: an image never changes.
        return Response(result.images[match.group(2)], media_type="image/png",
                        headers={"Cache-Control": "max-age=3600"})


def body_length(headers) -> int | Response:
    """The body's Content-Length, held to ``limits.MAX_POST_BYTES``; its refusal (400, 411 or 413) otherwise,
    closing the connection (what was sent of the body is never read)."""
    given = headers.getlist("content-length")
    refusal = None
    if headers.get("transfer-encoding") or not given:
        refusal = 411, ("a Content-Length header is required (no chunked bodies): send the body's size in bytes")
    elif len(given) > 1 or not CONTENT_LENGTH.fullmatch(given[0].strip()):
        refusal = 400, (f"Content-Length must be one whole number of bytes in ASCII digits, "
                        f"got {', '.join(repr(inputs.crop(v, 40)) for v in given)}")
    elif int(given[0]) > limits.MAX_POST_BYTES:
        refusal = 413, (f"the frame is {int(given[0]):,} bytes; at most {limits.MAX_POST_BYTES:,} are read "
                        f"(up to {limits.MAX_POST_SIDE}x{limits.MAX_POST_SIDE} pixels): post a smaller frame")
    if refusal is None:
        return int(given[0])
    return json_response(refusal[0], {"error": inputs.crop(refusal[1]), "parameter": "body"}, {"Connection": "close"})


async def read_body(request, length: int) -> bytes:
    """The body's bytes as they arrive, fewer where the client stops sending (half-closes or goes)."""
    chunks, got = [], 0
    try:
        async for chunk in request.stream():
            chunks.append(chunk)
            got += len(chunk)
            if got >= length:
                break
    except ClientDisconnect:
        pass
    return b"".join(chunks)


@functools.cache
def _json_of(function) -> bytes:
    return json.dumps(function(), allow_nan=False).encode()


def _constant_json(function) -> Response:
    """``function()``'s answer, which never changes while the server runs, encoded once."""
    return Response(_json_of(function), media_type="application/json", headers={"Cache-Control": "no-store"})


def _retrieve(future) -> None:
    """Read a finished job's outcome, so that one nobody waited for is not logged as never retrieved."""
    if not future.cancelled():
        future.exception()


async def _http_error(_request, error: HTTPException) -> Response:
    """Starlette's and the static folder's refusals (404, 403, 400, 405) as JSON."""
    text = NOT_FOUND if error.status_code == 404 and error.detail == "Not Found" else error.detail
    return json_response(error.status_code, {"error": inputs.crop(text)}, error.headers)


async def _internal_error(_request, error: Exception) -> Response:
    """A bug in a handler: 500 in one line (the door prints it), the server stays up."""
    return json_response(500, {"error": f"internal error: {type(error).__name__}"})


class _Uvicorn(uvicorn.Server):
    """uvicorn's server, its connections accepted by an :class:`~compare.demo.door.Acceptor` (health probes
    answered on its thread), ending the render process before it stops: a request waiting on a render is
    answered (503) at once instead of holding the stop until its render ends."""

    def __init__(self, config: uvicorn.Config, listening: socket.socket, health, before_stop):
        super().__init__(config)
        self.listening, self.health, self.before_stop = listening, health, before_stop
        self.acceptor = None

    async def startup(self, sockets=None) -> None:
        await super().startup(sockets=[])  # uvicorn listens on nothing itself
        loop = asyncio.get_running_loop()

        def protocol():
            return self.config.http_protocol_class(config=self.config, server_state=self.server_state,
                                                   app_state=self.lifespan.state, _loop=loop)

        def adopt(connection: socket.socket) -> None:
            try:
                loop.call_soon_threadsafe(_serve_connection, loop, protocol, connection)
            except RuntimeError:  # the loop has stopped
                connection.close()

        self.acceptor = Acceptor(self.listening, self.health, adopt)
        self.acceptor.start()

    async def shutdown(self, sockets=None) -> None:
        loop = asyncio.get_running_loop()
        if self.acceptor is not None:
            await loop.run_in_executor(None, self.acceptor.stop)
        await loop.run_in_executor(None, self.before_stop)
        await super().shutdown(sockets)


def _serve_connection(loop, protocol, connection: socket.socket) -> None:
    """Serve an accepted ``connection`` on ``loop`` with a new ``protocol()``."""
    def done(task) -> None:
        if not task.cancelled() and task.exception() is not None:
            connection.close()  # gone before it was served

    loop.create_task(loop.connect_accepted_socket(protocol, connection)).add_done_callback(done)


class _OneLine(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        return inputs.crop(f"demo server: {record.getMessage()}")


def _log_to_stderr(verbose: bool) -> None:
    """uvicorn's errors on stderr, one line each (warnings too with ``verbose``), and its request log with it."""
    for name, level in (("uvicorn.error", logging.WARNING if verbose else logging.ERROR),
                        ("uvicorn.access", logging.INFO if verbose else logging.CRITICAL)):
        logger = logging.getLogger(name)
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(_OneLine() if name == "uvicorn.error" else logging.Formatter("%(message)s"))
        logger.handlers, logger.propagate = [handler], False
        logger.setLevel(level)


def _listen(address) -> socket.socket:
    """A listening socket on ``address`` (reused at once after a stop); OSError when it cannot be bound."""
    host, port = address
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
        sock.listen(limits.LISTEN_BACKLOG)
    except BaseException:
        sock.close()
        raise
    return sock


def make_server(host: str = "127.0.0.1", port: int = 8000, **options) -> DemoServer:
    """A listening :class:`DemoServer` with its worker started (GL made on the worker thread).

    Raises OSError when the address cannot be bound.
    """
    server = DemoServer((host, port), **options)
    try:
        server.start_worker()
    except BaseException:
        server.socket.close()
        raise
    return server


def is_loopback(host: str) -> bool:
    """Whether ``host`` is reachable from this machine only."""
    return host in LOOPBACK_HOSTS or host.startswith("127.")
