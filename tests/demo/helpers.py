"""HTTP helpers the demo tests share: requests sent exactly as written, answers as bytes or JSON."""
from __future__ import annotations

import http.client
import json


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
