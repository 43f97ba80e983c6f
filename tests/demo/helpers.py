"""HTTP helpers the demo tests share: requests sent exactly as written, answers as bytes or JSON; processes from /proc."""
from __future__ import annotations

import http.client
import json
import socket
from pathlib import Path


def request(server, method: str, path: str, body: bytes | None = None, headers: dict | None = None,
            timeout: float = 60.0):
    """``method path`` exactly as written (no client-side normalising): ``(status, body bytes, headers)``."""
    connection = http.client.HTTPConnection(*server, timeout=timeout)
    try:
        connection.request(method, path, body=body, headers=headers or {})
        response = connection.getresponse()
        return response.status, response.read(), dict(response.getheaders())
    finally:
        connection.close()


def get(server, path: str, timeout: float = 60.0):
    """GET ``path``: ``(status, body bytes, headers)``."""
    return request(server, "GET", path, timeout=timeout)


def get_json(server, path: str):
    status, body, _ = get(server, path)
    return status, json.loads(body)


def raw(server, data: bytes, timeout: float = 30.0, close_write: bool = False) -> tuple[int | None, dict | None]:
    """Send ``data`` as it is on a fresh connection and read to the end: ``(status, JSON body)``.

    ``(None, None)`` when the connection ended without an answer (a reset, or
    a close with nothing sent). ``close_write`` ends the sending side after
    ``data``, as a client that gives up sending does.
    """
    with socket.create_connection(server, timeout=timeout) as connection:
        connection.sendall(data)
        if close_write:
            connection.shutdown(socket.SHUT_WR)
        answer = b""
        try:
            while chunk := connection.recv(65536):
                answer += chunk
        except ConnectionResetError:
            pass
    if not answer.startswith(b"HTTP/"):
        return None, None
    head, _, body = answer.partition(b"\r\n\r\n")
    return int(head.split()[1]), json.loads(body) if body else None


def descendants(pid: int) -> set[int]:
    """The processes below ``pid`` (children, theirs, ...), read from /proc."""
    parents = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:  # it ended while listed
            continue
        parents[int(stat.parent.name)] = int(text.rpartition(")")[2].split()[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, ended but not yet reaped, does not count)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return False
    return state != "Z"
