"""The demo's query parameters, declared once (:class:`Parameter`), and the one parser of every query the server
takes (:func:`parse_query`). The scene's are parsed by the command line's own parsers (``compare.values``), a
technique's settings by their declaration in its ``SETTINGS`` (:func:`setting`), so the page and ``python -m
compare render`` accept and refuse the same things with the same words; ``/api/render``, ``/api/lit`` and
``/api/live/shader`` each name the parameters they take (:data:`RENDER`, :data:`LIT`, :data:`SHADER`).
Nothing here renders.
"""
from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from urllib.parse import parse_qsl

from renderers import OURS, check_feasible
from renderers.meshes import MeshTooLarge
from renderers.registry import (
    MESH_METHODS,
    declaration,
    drawable_effects,
    effect_support,
)
from renderers.settings import find
from scenes import Camera, Scene, default_camera
from scenes import effects as scene_effects
from scenes.camera import MAX_FOV
from scenes.effects import Effects
from scenes.sierpinski import counts

from .. import values
from .limits import (
    MAX_EFFECTS_CHARS,
    MAX_MARCH_WORK,
    MAX_MESH_LEVEL,
    MAX_SIDE,
    MAX_STEPS,
    MAX_VALUE_CHARS,
)
from .webgl import MAX_LEVEL as LIVE_MAX_LEVEL

DEFAULT_LEVEL = 4
DEFAULT_SIZE = (256, 256)
DEFAULT_EFFECTS = "light"
SCENES = ("bare", "lit")


class BadParameter(ValueError):
    """A refused request parameter: answered ``400`` with ``{"error", "parameter"}``.

    ``parameter`` is the field at fault (or the unknown name that was passed); ``message`` says what was
    wrong and what to pass instead.
    """

    def __init__(self, parameter: str, message: str):
        self.parameter = parameter
        text = message if message.startswith(parameter) else f"{parameter}: {message}"
        super().__init__(text)


@dataclass(frozen=True)
class Parameter:
    """One query parameter: ``parse(text)`` (ValueError with the words of its refusal) and its default.

    ``required`` is the refusal when it is missing ("" where the default stands in); ``technique`` names
    the technique whose setting it is, kept in a view only when that technique draws it.
    """

    name: str
    parse: Callable[[str], object]
    default: object = None
    required: str = ""
    max_chars: int = MAX_VALUE_CHARS
    technique: str | None = None


def setting(technique: str, name: str, cap: int | None = None) -> Parameter:
    """The technique's setting ``name`` as a parameter: its declaration's parser and default
    (``Setting.parse``), and at most ``cap`` on the demo server (a cap of ``limits`` where it has one)."""
    declared = find(declaration(technique), name)

    def parse(text: str):
        value = declared.parse(text)
        if cap is not None and value > cap:
            raise ValueError(f"{name} must be at most {cap:,} on the demo server (a page answers in seconds), "
                             f"got {value:,}: use python -m compare render for more")
        return value

    return Parameter(name, parse, declared.default, technique=technique)


def _choice(name: str, choices: tuple):
    def parse(text: str) -> str:
        if text not in choices:
            raise ValueError(f"{name} must be one of {', '.join(choices)}, got {text!r}")
        return text

    return parse


_CAMERA = default_camera()
# The march settings the page's form offers (their types, ranges and defaults: renderers.march.SETTINGS).
MARCH_PARAMETERS = ("eps", "max_steps", "step_factor", "precision")
METHOD = Parameter("method", _choice("method", OURS), required=f"required: one of {', '.join(OURS)}")
EFFECTS = Parameter("effects", scene_effects.parse, max_chars=MAX_EFFECTS_CHARS)
AO_METHOD = setting("march", "ao_method")
SHAPE = setting("march", "shape")
RENDER = (METHOD, Parameter("n", values.level, DEFAULT_LEVEL), Parameter("size", values.size, DEFAULT_SIZE),
          Parameter("eye", values.vector, _CAMERA.eye), Parameter("target", values.vector, _CAMERA.target),
          Parameter("fov", values.fov("fov"), _CAMERA.fov),
          *(setting("march", name, MAX_STEPS if name == "max_steps" else None) for name in MARCH_PARAMETERS))
LIT = (*RENDER, EFFECTS, AO_METHOD)
SHADER = (Parameter("n", values.whole_number(0, "n", LIVE_MAX_LEVEL), DEFAULT_LEVEL),
          Parameter("scene", _choice("scene", SCENES), "bare"), EFFECTS, SHAPE, AO_METHOD)
PARAMETERS = tuple(p.name for p in RENDER)


def parse_query(query, parameters: tuple) -> dict:
    """``{name: value}`` of every parameter in ``parameters`` (the default where one is missing).

    ``query`` is a query string or its ``(name, text)`` pairs as the request parsed them. Raises
    BadParameter naming the field: unknown, repeated, too long, too many fields, a required one
    missing, or a value its parser refuses.
    """
    known = {p.name: p for p in parameters}
    names = ", ".join(known)
    if isinstance(query, str):
        try:
            pairs = parse_qsl(query, keep_blank_values=True, max_num_fields=2 * len(known))
        except ValueError:
            raise BadParameter("query", f"too many parameters: use at most {names}") from None
    else:
        pairs = list(query)
        if len(pairs) > 2 * len(known):
            raise BadParameter("query", f"too many parameters: use at most {names}")
    texts = {}
    for name, text in pairs:
        if name not in known:
            raise BadParameter(name[:MAX_VALUE_CHARS], f"unknown parameter: use {names}")
        if name in texts:
            raise BadParameter(name, "given more than once: pass it once")
        if len(text) > known[name].max_chars:
            raise BadParameter(name, f"value longer than {known[name].max_chars} characters")
        texts[name] = text
    parsed = {}
    for parameter in parameters:
        if parameter.name not in texts:
            if parameter.required:
                raise BadParameter(parameter.name, parameter.required)
            parsed[parameter.name] = parameter.default
            continue
        try:
            parsed[parameter.name] = parameter.parse(texts[parameter.name])
        except ValueError as error:
            raise BadParameter(parameter.name, str(error)) from None
    return parsed


@dataclass(frozen=True)
class ViewRequest:
    """What one render request asks for: a method, a scene and the method's settings.

    ``march`` holds march's settings as sorted ``(name, value)`` pairs and is empty for the other
    methods, so that changing eps does not throw away a cached raster image of the same view.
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


def _view(parsed: dict) -> ViewRequest:
    """The view of parsed :data:`RENDER` parameters: every technique's settings were validated, the
    method's own are kept."""
    width, height = parsed["size"]
    kept = tuple(sorted((p.name, parsed[p.name]) for p in RENDER if p.technique == parsed["method"]))
    return ViewRequest(method=parsed["method"], n=parsed["n"], width=width, height=height, eye=parsed["eye"],
                       target=parsed["target"], fov=parsed["fov"], march=kept)


def parse_request(query) -> ViewRequest:
    """A ``/api/render`` query (:data:`RENDER`); ``method`` is required, the rest default to n = 4, 256x256,
    :func:`scenes.default_camera` and march's defaults."""
    return _view(parse_query(query, RENDER))


@dataclass(frozen=True)
class LitRequest:
    """One technique drawing the lit view: a view request, the effects asked for and the AO method."""

    view: ViewRequest
    effects: Effects
    ao_method: str = "steps"

    def drawn(self) -> tuple[Effects, dict]:
        """The effects this method draws and ``{effect: why not}`` for those it cannot (the feature matrix's words)."""
        return drawable_effects(self.view.method, self.effects)

    def scene(self) -> Scene:
        return Scene(n=self.view.n, camera=self.view.scene().camera, effects=self.drawn()[0])

    def settings(self) -> dict:
        own = {s.name for s in declaration(self.view.method)}  # ao_method: march's setting alone
        return {**self.view.settings(), "ao_method": self.ao_method} if "ao_method" in own else {}

    def key(self) -> str:
        canonical = json.dumps([self.view.key(), self.effects.describe(), self.settings().get("ao_method")])
        return hashlib.sha256(canonical.encode()).hexdigest()[:16]

    def describe(self) -> str:
        return f"{self.view.method} n={self.view.n} lit ({self.effects.describe()}) at {self.view.width}x{self.view.height}"

    def support(self) -> dict:
        """``{effect: [kind, how]}`` of each effect asked for (``light`` first), from the method's EFFECTS table."""
        table = effect_support(self.view.method)
        return {name: list(table[name]) for name in ["light", *self.effects.names()]}


def _effects_or_light(effects: Effects | None) -> Effects:
    return scene_effects.parse(DEFAULT_EFFECTS) if effects is None else effects


def parse_lit_request(query) -> LitRequest:
    """A ``/api/lit`` query (:data:`LIT`): ``/api/render``'s parameters plus ``effects`` and ``ao_method``."""
    parsed = parse_query(query, LIT)
    return LitRequest(_view(parsed), _effects_or_light(parsed["effects"]), parsed["ao_method"])


def parse_shader_query(query) -> dict:
    """The keyword arguments of ``webgl.live_sources`` a ``/api/live/shader`` query (:data:`SHADER`) asks for."""
    parsed = parse_query(query, SHADER)
    if parsed["scene"] == "bare" and parsed["effects"] is not None:
        raise BadParameter("effects", "effects belong to the lit scene: pass scene=lit")
    effects = _effects_or_light(parsed["effects"]) if parsed["scene"] == "lit" else None
    return {"n": parsed["n"], "effects": effects, "shape": parsed["shape"], "ao_method": parsed["ao_method"]}


def config() -> dict:
    """What the page's form reads once (``/api/config``): its defaults and limits, from the declarations they stand for.

    The page types none of them: the level and size are this module's, the camera is
    ``scenes.default_camera``'s, the march settings' defaults, bounds and choices are
    ``renderers.march.SETTINGS``'.
    """
    from scenes.sierpinski import MAX_LEVEL

    march = {name: find(declaration("march"), name) for name in MARCH_PARAMETERS}
    return {
        "defaults": {"n": DEFAULT_LEVEL, "size": "x".join(map(str, DEFAULT_SIZE)), "eye": list(_CAMERA.eye),
                     "target": list(_CAMERA.target), "fov": _CAMERA.fov,
                     **{name: declared.default for name, declared in march.items()}},
        "limits": {"max_level": MAX_LEVEL, "max_side": MAX_SIDE, "fov": [0, MAX_FOV],
                   **{name: [declared.low, min(declared.high, MAX_STEPS) if name == "max_steps" else declared.high]
                      for name, declared in march.items() if declared.kind in (int, float)}},
        "choices": {name: list(declared.choices) for name, declared in march.items() if declared.choices},
    }


def check_within_limits(request: ViewRequest) -> Scene:
    """Refuse, before any work, what the server will not render in reasonable time or memory.

    A view that passes has been shown feasible by ``renderers.check_feasible`` as well.

    Returns the request's Scene. Raises BadParameter (the server's caps, a camera that sees nothing, a
    mesh too large for memory) or ``renderers.gl.GLUnavailable`` (not the client's fault: answered 503).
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
    if "max_steps" in settings and settings["max_steps"] * request.width * request.height > MAX_MARCH_WORK:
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
