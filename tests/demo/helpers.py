"""HTTP helpers the demo tests share: requests sent exactly as written, answers as bytes or JSON; processes from /proc."""
from __future__ import annotations

import http.client
import json
import re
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

    ``close_write`` ends the sending side after ``data``, as a client that
    gives up sending does. See :func:`read_answer`.
    """
    with socket.create_connection(server, timeout=timeout) as connection:
        connection.sendall(data)
        if close_write:
            connection.shutdown(socket.SHUT_WR)
        return read_answer(connection)


def read_answer(connection) -> tuple[int | None, dict | None]:
    """Read ``connection`` until its answer is whole (its head and Content-Length's bytes; a kept-alive connection
    stays open after it) or the connection ends: ``(status, JSON body)``, or ``(None, None)`` when it ended without
    an answer (a reset, or a close with nothing sent)."""
    answer = b""
    try:
        while not _whole(answer) and (chunk := connection.recv(65536)):
            answer += chunk
    except ConnectionResetError:
        pass
    if not answer.startswith(b"HTTP/"):
        return None, None
    head, _, body = answer.partition(b"\r\n\r\n")
    return int(head.split()[1]), json.loads(body) if body else None


def _whole(answer: bytes) -> bool:
    head, found, body = answer.partition(b"\r\n\r\n")
    if not found:
        return False
    length = re.search(rb"(?im)^content-length:\s*(\d+)\s*$", head)
    return length is not None and len(body) >= int(length[1])


def stat_fields(pid) -> list[str] | None:
    """The fields of ``/proc/<pid>/stat`` after the command's name (state first), or None once it is gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    except OSError:
        return None


def descendants(pid: int) -> dict[int, str]:
    """The processes below ``pid`` (children, theirs, ...), read from /proc: ``{pid: start time}`` (a pid is
    used again once its process ends; the start time tells the two apart)."""
    fields = {int(stat.parent.name): stat_fields(stat.parent.name) for stat in Path("/proc").glob("[0-9]*/stat")}
    fields = {child: values for child, values in fields.items() if values}
    found, frontier = {}, {pid}
    while frontier:
        frontier = {child for child, values in fields.items() if int(values[1]) in frontier} - set(found)
        found.update({child: fields[child][19] for child in frontier})
    return found


def alive(pid: int, started: str | None = None) -> bool:
    """Whether ``pid`` runs (a zombie, ended but not yet reaped, does not count), and is the process that
    began at ``started`` (from :func:`descendants`) where given."""
    values = stat_fields(pid)
    return values is not None and values[0] != "Z" and (started is None or values[19] == started)


def command_of(pid: int) -> str:
    """The command line of ``pid`` (for a failure's message), or "" once it is gone."""
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")[:200]
    except OSError:
        return ""


def drag(page, selector: str, dx: float, dy: float, steps: int) -> None:
    """Drag from the middle of ``selector``'s element by (dx, dy) pixels in ``steps`` moves, as a hand would."""
    box = page.locator(selector).bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + dx, y + dy, steps=steps)
    page.mouse.up()
