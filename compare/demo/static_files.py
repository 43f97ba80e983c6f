"""Serving the page's files from ``compare/demo/static`` and from nowhere else.

A request path is decoded once, refused if any segment is ``..`` (or holds a
backslash or NUL), then resolved, symlinks included, and served only if the
result still lies inside the static folder and is a plain file of a known
type. The segment check refuses the obvious attempts early with a clear
status; the resolve-and-contain check is what actually keeps the server
inside the folder, whatever the path spelled.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path
from urllib.parse import unquote

STATIC_ROOT = Path(str(resources.files("compare.demo").joinpath("static")))
CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".png": "image/png",
    ".svg": "image/svg+xml",
    ".ico": "image/x-icon",
}


class Refused(Exception):
    """A static path that is not served: ``status`` is 400, 403 or 404."""

    def __init__(self, status: int, reason: str):
        super().__init__(reason)
        self.status = status


def resolve(relative: str, root: Path = STATIC_ROOT) -> Path:
    """The file under ``root`` that the URL path ``relative`` names, or Refused.

    Parameters
    ----------
    relative : str
        The URL path after ``/static/``, still percent-encoded.
    root : Path
        The folder served.
    """
    try:
        decoded = unquote(relative, errors="strict")
    except UnicodeDecodeError:
        raise Refused(400, "a path that is not UTF-8 once decoded") from None
    if "\0" in decoded:
        raise Refused(400, "a NUL byte in a path")
    segments = decoded.split("/")
    if "\\" in decoded or any(segment == ".." for segment in segments):
        raise Refused(403, "paths may not leave the static folder")
    if not decoded or decoded.startswith("/") or any(segment.startswith(".") for segment in segments if segment):
        raise Refused(404, "not found")
    base = root.resolve()
    try:
        path = (base / decoded).resolve(strict=True)
    except (OSError, RuntimeError):  # missing, or a symlink loop
        raise Refused(404, "not found") from None
    if not path.is_relative_to(base):  # a symlink pointing out of the folder
        raise Refused(403, "paths may not leave the static folder")
    if not path.is_file() or path.suffix.lower() not in CONTENT_TYPES:
        raise Refused(404, "not found")
    return path


def content_type(path: Path) -> str:
    """The Content-Type header of a file :func:`resolve` returned."""
    return CONTENT_TYPES[path.suffix.lower()]
