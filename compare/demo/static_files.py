"""The page's files, from ``compare/demo/static`` and from nowhere else: Starlette's StaticFiles, stricter. A path
is decoded and refused by :func:`relative_path` before StaticFiles resolves it (:class:`StaticFolder`).
"""
from __future__ import annotations

import os
from importlib import resources
from pathlib import Path
from urllib.parse import unquote

from starlette.datastructures import Headers
from starlette.exceptions import HTTPException
from starlette.responses import FileResponse, Response
from starlette.staticfiles import NotModifiedResponse, StaticFiles

STATIC_ROOT = Path(str(resources.files("compare.demo").joinpath("static")))
CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".png": "image/png",
    ".svg": "image/svg+xml",
    ".ico": "image/x-icon",
}
LEAVES = "paths may not leave the static folder"


def relative_path(raw: str) -> str:
    """The file a still percent-encoded path below the folder names, or HTTPException (400, 403, 404).

    The path as sent is decoded once and refused if it is not UTF-8 or holds a NUL (400), if any segment is
    ``..`` or it holds a backslash (403), or if it is empty, absolute, hidden or of a type not served (404)."""
    try:
        decoded = unquote(raw, errors="strict")
    except UnicodeDecodeError:
        raise HTTPException(400, "a path that is not UTF-8 once decoded") from None
    if "\0" in decoded:
        raise HTTPException(400, "a NUL byte in a path")
    segments = decoded.split("/")
    if "\\" in decoded or ".." in segments:
        raise HTTPException(403, LEAVES)
    if (not decoded or decoded.startswith("/") or any(segment.startswith(".") for segment in segments if segment)
            or Path(decoded).suffix.lower() not in CONTENT_TYPES):
        raise HTTPException(404, "not found")
    return decoded


class StaticFolder(StaticFiles):
    """``directory``'s files (default :data:`STATIC_ROOT`) with the refusals of :func:`relative_path`, each
    served with its type and ``Cache-Control: no-cache``. StaticFiles then resolves the path, symlinks included,
    and serves only what lies inside the folder (a symlink out of it: 403)."""

    def __init__(self, directory: Path = STATIC_ROOT):
        super().__init__(directory=directory)

    def get_path(self, scope) -> str:
        raw, mount = scope.get("raw_path", scope["path"].encode()).decode("latin-1"), scope.get("root_path", "")
        if not raw.startswith(mount + "/"):  # the mount's own name percent-encoded
            raise HTTPException(404, "not found")
        return relative_path(raw[len(mount) + 1:])

    def lookup_path(self, path: str):
        try:
            full_path, found = super().lookup_path(path)
            if found is None and os.path.exists(os.path.join(self.directory, path)):
                raise HTTPException(403, LEAVES)  # it is there, resolved outside the folder: a symlink out
        except OSError:  # a symlink loop, a name too long
            raise HTTPException(404, "not found") from None
        return full_path, found

    def file_response(self, full_path, stat_result, scope, status_code: int = 200) -> Response:
        response = FileResponse(full_path, status_code=status_code, stat_result=stat_result,
                                media_type=CONTENT_TYPES[Path(full_path).suffix.lower()],
                                headers={"Cache-Control": "no-cache"})
        if self.is_not_modified(response.headers, Headers(scope=scope)):
            return NotModifiedResponse(response.headers)
        return response
