"""What every connection passes before a route, every refusal answered in JSON: the :class:`Acceptor` (health probes
answered on its own thread), uvicorn's h11 :class:`Protocol` with the demo's deadlines, and the :class:`Door`, the
outermost ASGI layer, with the refusals no route makes.
"""
from __future__ import annotations

import json
import re
import selectors
import socket
import sys
import threading
import time
from http import HTTPStatus

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

from .. import inputs
from . import limits

SERVER_NAME = "sierpinski-demo/0.1"
SECURITY_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "Content-Security-Policy": "default-src 'self'; img-src 'self' data:; frame-ancestors 'none'",
    "Referrer-Policy": "no-referrer",
}
_SECURITY = [(name.lower().encode(), value.encode()) for name, value in SECURITY_HEADERS.items()]
# Methods a client may mean here (405, naming what is served); any other is 501.
KNOWN_METHODS = ("GET", "POST", "PUT", "DELETE", "PATCH", "HEAD", "OPTIONS")
HEALTH = "/api/health"
# A whole health probe, as the acceptor finds it arrived: answered on the acceptor's thread.
HEALTH_PROBE = re.compile(rb"GET /api/health(?:\?[^ ]*)? HTTP/1\.[01]\r\n")
ACCEPT_POLL_S = 0.2  # how often the acceptor looks whether it is to stop
CHECK = "/api/check"
REQUEST_LINE_FIX = "send an HTTP/1.0 or 1.1 request line: METHOD /path HTTP/1.1"


def json_bytes(status: int, body: dict, headers: dict | None = None) -> bytes:
    """A whole HTTP/1.1 answer of ``body`` as JSON, closing the connection: for answers h11 cannot send."""
    data = json.dumps(body).encode()
    lines = [f"HTTP/1.1 {status} {HTTPStatus(status).phrase}", "Content-Type: application/json",
             f"Content-Length: {len(data)}", "Cache-Control: no-store", "Connection: close", f"Server: {SERVER_NAME}",
             *(f"{name}: {value}" for name, value in {**SECURITY_HEADERS, **(headers or {})}.items())]
    return ("\r\n".join(lines) + "\r\n\r\n").encode() + data


class _Connection(h11.Connection):
    """h11's connection, keeping the protocol error it raised last (uvicorn answers without it)."""

    error: h11.RemoteProtocolError | None = None

    def next_event(self):
        try:
            return super().next_event()
        except h11.RemoteProtocolError as error:
            self.error = error
            raise


def parser_refusal(error: h11.RemoteProtocolError | None, buffered: bytes) -> tuple[int, dict]:
    """``(status, body)`` for what h11 refused: a head past its bound (414 while the request line itself is
    unfinished, else 431), a Content-Length that is not one number, or a malformed request (400)."""
    if error is not None and error.error_status_hint == 431:
        if b"\r\n" not in buffered:
            return 414, {"error": f"the request line is over {limits.MAX_HEAD_BYTES:,} bytes: shorten the query string"}
        return 431, {"error": f"the request's head is over {limits.MAX_HEAD_BYTES:,} bytes: send fewer or shorter "
                              "headers"}
    text = str(error) if error is not None else "a malformed request"
    if "Content-Length" in text:
        return 400, {"error": inputs.crop(f"Content-Length must be one whole number of bytes in ASCII digits "
                                          f"({text}): send the body's size in bytes"), "parameter": "body"}
    return 400, {"error": inputs.crop(f"{text}: {REQUEST_LINE_FIX}")}


class Protocol(H11Protocol):
    """uvicorn's HTTP/1.1 protocol with a deadline for the request head and JSON for the parser's refusals.

    The deadline (``limits.HEADER_TIMEOUT_S``) runs from the connection (or its last answer) until the head is
    in: past it the client is answered 408 where it sent part of a request, and the connection closed without
    a word where it sent nothing. A client that half-closes after its request still gets its answer. Closing
    half-closes the connection and drops what else arrives for a moment first, so that the client reads its
    answer rather than a reset. h11's own refusals (a malformed request, a head past ``limits.MAX_HEAD_BYTES``) are
    answered as JSON.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.conn = _Connection(h11.SERVER, limits.MAX_HEAD_BYTES)
        self._head_timer = None
        self._answered = False

    def connection_made(self, transport) -> None:
        super().connection_made(_GentleClose(transport, self))
        self._arm()

    def connection_lost(self, exc) -> None:
        self._disarm()
        super().connection_lost(exc)

    def on_response_complete(self) -> None:
        super().on_response_complete()
        if not self.transport.is_closing():
            self._arm()  # the next request's head has its own deadline

    def data_received(self, data: bytes) -> None:
        if not self._answered:
            super().data_received(data)

    def eof_received(self):
        cycle = self.cycle
        if self._answered or cycle is None or cycle.response_complete:
            return None  # it sent all it will, so nothing is left unread: the transport closes at once
        cycle.keep_alive = False  # what it sent is the whole request: answer it, then close
        if cycle.more_body:
            cycle.more_body = False
            cycle.message_event.set()
        return True

    def send_400_response(self, msg: str) -> None:
        status, body = parser_refusal(self.conn.error, self.conn.trailing_data[0])
        self._answer(json_bytes(status, body))

    def _arm(self) -> None:
        self._disarm()
        self._head_timer = self.loop.call_later(limits.HEADER_TIMEOUT_S, self._head_late)

    def _disarm(self) -> None:
        if self._head_timer is not None:
            self._head_timer.cancel()
            self._head_timer = None

    def _head_late(self) -> None:
        self._head_timer = None
        if self.transport.is_closing() or self._answered or self.conn.their_state is not h11.IDLE:
            return  # closed, or its head is in (a body has its own deadline)
        if not self.conn.trailing_data[0]:
            self.transport.close()
            return
        self._answer(json_bytes(408, {"error": f"the request's headers did not arrive (all within "
                                               f"{limits.HEADER_TIMEOUT_S:g} s): send the request line and "
                                               "headers at once, ending in a blank line"}))

    def _answer(self, data: bytes) -> None:
        self._disarm()
        self.transport.write(data)
        self.transport.close()


class _GentleClose:
    """A transport whose ``close`` half-closes first and drops what else arrives for ``limits.DRAIN_S``:
    closing with unread bytes (a refused body) sends a reset, which can discard the answer unread."""

    def __init__(self, transport, protocol: Protocol):
        self._transport, self._protocol, self._closing = transport, protocol, False

    def __getattr__(self, name):
        return getattr(self._transport, name)

    def is_closing(self) -> bool:
        return self._closing or self._transport.is_closing()

    def close(self) -> None:
        if self._closing:
            return
        self._closing = True
        self._protocol._answered = True  # what arrives from now on is dropped
        if self._transport.is_closing() or not self._transport.can_write_eof():
            return self._transport.close()
        self._transport.resume_reading()
        self._transport.write_eof()
        self._protocol.loop.call_later(limits.DRAIN_S, self._transport.close)


def _title(name: bytes) -> bytes:
    """``Content-Type`` for ``content-type``: header names as clients have always read them from this server."""
    return b"-".join(part.capitalize() for part in name.split(b"-"))


def _refusal(scope) -> tuple[int, dict, dict] | None:
    """``(status, body, headers)`` for a request no route takes, or None."""
    target = len(scope["raw_path"]) + len(scope["query_string"]) + 1
    if target > limits.MAX_TARGET_BYTES:
        return 414, {"error": f"the request's target is {target:,} bytes, over {limits.MAX_TARGET_BYTES:,}: "
                              "shorten the query string"}, {"Connection": "close"}
    headers = scope["headers"]
    head = target + sum(len(name) + len(value) + 4 for name, value in headers)
    if len(headers) > limits.MAX_HEADERS or head > limits.MAX_HEAD_BYTES:
        return 431, {"error": f"{len(headers)} headers of {head:,} bytes with the target, over {limits.MAX_HEADERS} "
                              f"or {limits.MAX_HEAD_BYTES:,}: send fewer or shorter headers"}, {"Connection": "close"}
    method, path = scope["method"], scope["path"]
    if method not in KNOWN_METHODS:
        return 501, {"error": inputs.crop(f"unsupported method {method!r}: use GET (POST only to {CHECK})")}, \
            {"Connection": "close"}
    if (method == "GET" and path != CHECK) or (method == "POST" and path == CHECK):
        return None
    if path == CHECK:
        return 405, {"error": f"{method} is not supported on {CHECK}: use POST, with the frame as JSON"}, \
            {"Allow": "POST"}
    return 405, {"error": f"{method} is not supported here: use GET (POST only to {CHECK})"}, {"Allow": "GET"}


class Door:
    """The outermost ASGI layer: the refusals no route makes, the bound on requests at once, the security
    headers, and one line (on stderr, and as a 500) for an error no handler caught.

    A method, a target or a head past its bound is refused at once, and so is a request past ``max_pending``
    (``limits.MAX_PENDING``) in flight."""

    def __init__(self, app, max_pending: int = limits.MAX_PENDING):
        self.app = app
        self.max_pending = max_pending
        self.in_flight = 0  # requests being handled now (the event loop's own count: no lock)

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        started = False

        async def send_secured(message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                message = {**message, "headers": [(_title(name), value) for name, value in
                                                  (*message.get("headers", ()), *_SECURITY)]}
            await send(message)

        refusal = _refusal(scope)
        counted = scope["path"] != HEALTH
        if refusal is None and counted and self.in_flight >= self.max_pending:
            refusal = 503, {"error": f"the server is handling {self.max_pending} requests already: try again in "
                                     "a moment"}, {"Retry-After": "1"}
        if refusal is not None:
            return await answer_json(send_secured, *refusal)
        self.in_flight += counted
        try:
            await self.app(scope, receive, send_secured)
        except Exception as error:  # noqa: BLE001  answered, and said in one line
            if not isinstance(error, (ConnectionError, TimeoutError)):
                print(inputs.crop(f"demo server: {type(error).__name__}: {error}"), file=sys.stderr, flush=True)
            if not started:
                await answer_json(send_secured, 500, {"error": f"internal error: {type(error).__name__}"})
        finally:
            self.in_flight -= counted


async def answer_json(send, status: int, body: dict, headers: dict | None = None) -> None:
    """Send ``body`` as a whole JSON answer through an ASGI ``send``."""
    data = json.dumps(body).encode()
    fields = {"content-type": "application/json", "content-length": str(len(data)), "cache-control": "no-store",
              **{name.lower(): value for name, value in (headers or {}).items()}}
    await send({"type": "http.response.start", "status": status,
                "headers": [(name.encode(), value.encode()) for name, value in fields.items()]})
    await send({"type": "http.response.body", "body": data})


class Acceptor:
    """Accepts the connections on a thread of its own and waits there for each one's first bytes (at most
    ``limits.FIRST_BYTES_S``): a whole health probe is answered there and then, ahead of every request queued
    on the event loop; every other connection is handed to the loop (``adopt(connection)``, thread-safe)."""

    def __init__(self, listening: socket.socket, health, adopt):
        self.listening, self.health, self.adopt = listening, health, adopt
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="demo-acceptor", daemon=True)

    def start(self) -> None:
        self.listening.setblocking(False)
        self._thread.start()

    def stop(self) -> None:
        """Accept no more; waits for the thread (at most a poll)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2 * ACCEPT_POLL_S + 1)

    def _run(self) -> None:
        waiting: dict[socket.socket, float] = {}  # accepted, no byte yet -> when it is handed over anyway
        with selectors.DefaultSelector() as selector:
            selector.register(self.listening, selectors.EVENT_READ)
            while not self._stop.is_set():
                soonest = min(waiting.values(), default=time.monotonic() + ACCEPT_POLL_S)
                for key, _ in selector.select(max(0.0, min(ACCEPT_POLL_S, soonest - time.monotonic()))):
                    if key.fileobj is self.listening:
                        self._accept(selector, waiting)
                    else:
                        selector.unregister(key.fileobj)
                        del waiting[key.fileobj]
                        self._route(key.fileobj)
                now = time.monotonic()
                for connection in [c for c, deadline in waiting.items() if deadline <= now]:
                    selector.unregister(connection)
                    del waiting[connection]
                    self.adopt(connection)  # its head has the loop's deadline
        for connection in waiting:
            connection.close()

    def _accept(self, selector, waiting: dict) -> None:
        for _ in range(limits.LISTEN_BACKLOG):
            try:
                connection, _ = self.listening.accept()
            except BlockingIOError:
                return
            except OSError:  # out of file descriptors: the next look, a moment later
                time.sleep(0.05)
                return
            connection.setblocking(False)
            if not self._route(connection, first=True):
                selector.register(connection, selectors.EVENT_READ)
                waiting[connection] = time.monotonic() + limits.FIRST_BYTES_S

    def _route(self, connection: socket.socket, first: bool = False) -> bool:
        """Answer a whole health probe, else hand the connection over; False (nothing done) where nothing
        has arrived yet and ``first``."""
        try:
            head = connection.recv(4096, socket.MSG_PEEK)
        except BlockingIOError:
            if first:
                return False
            head = b""
        except OSError:  # the client is gone
            connection.close()
            return True
        if head.endswith(b"\r\n\r\n") and HEALTH_PROBE.match(head) and head.count(b"\r\n") <= limits.MAX_HEADERS + 2:
            self._answer_health(connection, len(head))
        else:
            self.adopt(connection)
        return True

    def _answer_health(self, connection: socket.socket, length: int) -> None:
        try:
            connection.recv(length)  # read what it sent: closing with it unread resets the connection
            connection.send(json_bytes(200, self.health()))
            connection.shutdown(socket.SHUT_WR)
        except OSError:
            pass  # it is gone, or its buffer is full: nothing more to do without waiting
        connection.close()
