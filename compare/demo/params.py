"""One ``/api/render`` query string -> a validated, bounded view request.

Every value is parsed by the same parsers as the command line (``compare.values``
for the scene, march's own settings declaration, ``renderers.march.SETTINGS``,
for its settings), so the page and ``python -m compare render`` accept and
refuse the same things with the same words, and then held to the server's
time caps, which are tighter than the CLI's memory bounds: a page must answer
in seconds, a batch job may take an hour. Nothing here renders; a request
that passes has been shown feasible by ``renderers.check_feasible`` as well.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, replace
from urllib.parse import parse_qsl

from renderers import OURS, check_feasible
from renderers.meshes import MeshTooLarge
from renderers.registry import MESH_METHODS
from scenes import Camera, Scene, default_camera
from scenes.camera import MAX_FOV
from scenes.sierpinski import counts

from .. import values

# The march settings the page offers (their types, ranges and defaults: renderers.march.SETTINGS).
MARCH_PARAMETERS = ("eps", "max_steps", "step_factor", "precision")
PARAMETERS = ("method", "n", "size", "eye", "target", "fov", *MARCH_PARAMETERS)
DEFAULT_LEVEL = 4
DEFAULT_SIZE = (256, 256)
# Server time caps (the CLI's bounds are memory bounds). Measured on 2 cores
# with llvmpipe: n = 11 costs raster ~13 s and trace ~20 s of mesh and BVH
# building; n = 12 would be four times that, too long to wait for on a page.
MAX_SIDE = 1024
MAX_MESH_LEVEL = 11
# march's worst case is every ray running out of steps: max_steps x pixels DE
# evaluations, ~2**30 of which llvmpipe runs in tens of seconds here.
MAX_MARCH_WORK = 2**30
MAX_STEPS = 100_000  # of march's 10,000,000: a page answers in seconds
# Longer values are never meaningful ("1e-3" .. "1024x1024") and only cost parsing.
MAX_VALUE_CHARS = 64
MAX_FIELDS = 2 * len(PARAMETERS)


class BadParameter(ValueError):
    """A refused request parameter: answered ``400`` with ``{"error", "parameter"}``.

    Parameters
    ----------
    parameter : str
        The query parameter at fault (one of :data:`PARAMETERS`, or the
        unknown name that was passed).
    message : str
        What was wrong and what to pass instead.
    """

    def __init__(self, parameter: str, message: str):
        self.parameter = parameter
        text = message if message.startswith(parameter) else f"{parameter}: {message}"
        super().__init__(text)


@dataclass(frozen=True)
class ViewRequest:
    """What one render request asks for: a method, a scene and (for march) its settings.

    ``march`` holds the march settings as sorted ``(name, value)`` pairs and
    is empty for the other methods, so that changing eps does not throw away
    a cached raster image of the same view.
    """

    method: str
    n: int
    width: int
    height: int
    eye: tuple
    target: tuple
    fov: float
    march: tuple = ()

    def scene(self) -> Scene:
        """The Scene this request renders."""
        camera = Camera(eye=self.eye, target=self.target, fov=self.fov, width=self.width, height=self.height)
        return Scene(n=self.n, camera=camera)

    def settings(self) -> dict:
        """Keyword settings for ``renderers.render``."""
        return dict(self.march)

    def scene_key(self) -> tuple:
        """What the exact reference depends on: the scene alone."""
        return (self.n, self.width, self.height, self.eye, self.target, self.fov)

    def key(self) -> str:
        """A short stable name of this request, used in cache keys and image URLs."""
        canonical = json.dumps([self.method, *self.scene_key(), self.march])
        return hashlib.sha256(canonical.encode()).hexdigest()[:16]

    def describe(self) -> str:
        """``"raster n=10 at 256x256"``: what a progress line says."""
        return f"{self.method} n={self.n} at {self.width}x{self.height}"


def query_fields(query: str) -> dict:
    """``{name: value}`` of a query string; BadParameter for unknown, repeated or oversized fields."""
    try:
        pairs = parse_qsl(query, keep_blank_values=True, max_num_fields=MAX_FIELDS)
    except ValueError:
        raise BadParameter("query", f"too many parameters: use at most {', '.join(PARAMETERS)}") from None
    fields = {}
    for name, value in pairs:
        if name not in PARAMETERS:
            raise BadParameter(name[:MAX_VALUE_CHARS], f"unknown parameter: use {', '.join(PARAMETERS)}")
        if name in fields:
            raise BadParameter(name, "given more than once: pass it once")
        if len(value) > MAX_VALUE_CHARS:
            raise BadParameter(name, f"value longer than {MAX_VALUE_CHARS} characters")
        fields[name] = value
    return fields


def _parse(fields: dict, name: str, parse, default):
    """One field through a value parser, its ValueError turned into BadParameter."""
    if name not in fields:
        return default
    try:
        return parse(fields[name])
    except ValueError as error:
        raise BadParameter(name, str(error)) from None


def _choice(choices: tuple, name: str):
    def parse(text: str) -> str:
        """``text`` if it is one of ``choices``; ValueError naming them otherwise."""
        if text not in choices:
            raise ValueError(f"{name} must be one of {', '.join(choices)}, got {text!r}")
        return text

    return parse


def _march_settings(fields: dict) -> tuple:
    """The march settings, each parsed and checked by its declaration, then held to the server's step cap;
    missing ones take march's defaults."""
    from renderers.march import SETTINGS
    from renderers.settings import find

    settings = {}
    for name in MARCH_PARAMETERS:
        setting = find(SETTINGS, name)
        settings[name] = _parse(fields, name, setting.parse, setting.default)
    if settings["max_steps"] > MAX_STEPS:
        raise BadParameter("max_steps", f"max_steps must be at most {MAX_STEPS:,} on the demo server (a page "
                                        f"answers in seconds), got {settings['max_steps']:,}: use python -m compare "
                                        f"render for more")
    return tuple(sorted(settings.items()))


def config() -> dict:
    """What the page's form reads once (``/api/config``): its defaults and limits, from the declarations they stand for.

    The page types none of them: the level and size are this module's, the
    camera is ``scenes.default_camera``'s, the march settings' defaults, bounds
    and choices are ``renderers.march.SETTINGS``'.
    """
    from renderers.march import SETTINGS
    from renderers.settings import find
    from scenes.sierpinski import MAX_LEVEL

    camera = default_camera()
    march = {name: find(SETTINGS, name) for name in MARCH_PARAMETERS}
    return {
        "defaults": {"n": DEFAULT_LEVEL, "size": "x".join(map(str, DEFAULT_SIZE)), "eye": list(camera.eye),
                     "target": list(camera.target), "fov": camera.fov,
                     **{name: setting.default for name, setting in march.items()}},
        "limits": {"max_level": MAX_LEVEL, "max_side": MAX_SIDE, "fov": [0, MAX_FOV],
                   **{name: [setting.low, min(setting.high, MAX_STEPS) if name == "max_steps" else setting.high]
                      for name, setting in march.items() if setting.kind in (int, float)}},
        "choices": {name: list(setting.choices) for name, setting in march.items() if setting.choices},
    }


def parse_request(query: str) -> ViewRequest:
    """Parse and bound a ``/api/render`` query string; raises BadParameter naming the field.

    Missing fields take the defaults of :func:`scenes.default_camera`, n = 4
    and 256x256; ``method`` is required. The march settings are validated
    for every method (a bad eps is a bad request whatever it is sent with)
    but kept only for march.
    """
    fields = query_fields(query)
    if "method" not in fields:
        raise BadParameter("method", f"required: one of {', '.join(OURS)}")
    camera = default_camera()
    method = _parse(fields, "method", _choice(OURS, "method"), None)
    width, height = _parse(fields, "size", values.size, DEFAULT_SIZE)
    request = ViewRequest(
        method=method,
        n=_parse(fields, "n", values.level, DEFAULT_LEVEL),
        width=width,
        height=height,
        eye=_parse(fields, "eye", values.vector, camera.eye),
        target=_parse(fields, "target", values.vector, camera.target),
        fov=_parse(fields, "fov", values.fov("fov"), camera.fov),
        march=_march_settings(fields),
    )
    if method != "march":
        request = replace(request, march=())
    return request


def check_within_limits(request: ViewRequest) -> Scene:
    """Refuse, before any work, what the server will not render in reasonable time or memory.

    Returns the request's Scene. Raises BadParameter (the server's caps, a
    camera that sees nothing, a mesh too large for memory) or
    ``renderers.gl.GLUnavailable`` (not the client's fault: answered 503).
    """
    if request.width > MAX_SIDE or request.height > MAX_SIDE:
        raise BadParameter("size", f"size must be at most {MAX_SIDE}x{MAX_SIDE} on the demo server, "
                                   f"got {request.width}x{request.height}: use python -m compare render for more")
    if request.method in MESH_METHODS and request.n > MAX_MESH_LEVEL:
        triangles = counts(request.n)["triangles"]
        raise BadParameter("n", f"n = {request.n} is refused for {request.method}: its mesh has {triangles:,} "
                                f"triangles; the demo server draws meshes up to n = {MAX_MESH_LEVEL} "
                                f"(tens of seconds here). march needs no mesh: use it for deeper levels")
    settings = request.settings()
    if request.method == "march" and settings["max_steps"] * request.width * request.height > MAX_MARCH_WORK:
        raise BadParameter("max_steps", f"max_steps x pixels must be at most {MAX_MARCH_WORK:,} on the demo "
                                        f"server (the worst case: every ray runs out of steps), got "
                                        f"{settings['max_steps']} x {request.width * request.height:,}")
    try:
        scene = request.scene()
    except ValueError as error:  # the camera: eye on target, looking straight up, ...
        raise BadParameter("fov" if "fov" in str(error) else "eye", str(error)) from None
    try:
        check_feasible(request.method, scene, **settings)
    except MeshTooLarge as error:
        raise BadParameter("n", str(error)) from None
    except ValueError as error:
        raise BadParameter("settings", str(error)) from None
    return scene
