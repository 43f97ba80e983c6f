"""The live view's requests: its shaders, the lit scene on the server, and the browser's frame posted to be judged.

Each parser validates at the door (the server's HTTP threads run them; they
render nothing) and raises :class:`~compare.demo.params.BadParameter` naming
the field, answered 4xx with one line. What they return is picklable: the
render process (``compare.demo.jobs``) does the work.

``/api/live/shader``
    :func:`parse_shader_query` -> ``webgl.live_sources`` arguments.
``/api/lit``
    :func:`parse_lit_request` -> :class:`LitRequest`: one of our techniques
    drawing the lit view, with the effects it cannot draw left out and named.
``POST /api/check``
    :func:`parse_posted_frame` -> :class:`PostedFrame`: the browser's depth,
    status and normals (float render targets read back), with the camera and
    n they were marched at, and the lit view's ray counters.
"""
from __future__ import annotations

import base64
import binascii
import hashlib
import json
from dataclasses import dataclass
from urllib.parse import parse_qsl, urlencode

import numpy as np

from renderers import check_feasible
from renderers.march import DEFAULTS as MARCH_DEFAULTS
from renderers.march import SETTINGS as MARCH_SETTINGS
from renderers.march import check_settings
from renderers.meshes import MeshTooLarge
from renderers.registry import MESH_METHODS, drawable_effects, effect_support
from renderers.settings import find
from scenes import Camera, Scene, default_camera
from scenes import effects as scene_effects
from scenes.effects import Effects
from scenes.sierpinski import counts

from .. import checks, inputs, values
from . import limits, params, webgl
from .params import BadParameter, ViewRequest

SHADER_FIELDS = ("n", "scene", "effects", "shape", "ao_method")
SCENES = ("bare", "lit")
LIT_FIELDS = ("effects", "ao_method")
# The mesh methods' cap, in triangles: copies of the tetrahedron count like levels do.
MAX_MESH_TRIANGLES = counts(params.MAX_MESH_LEVEL)["triangles"]
# A posted frame: at most this many pixels a side (the exact reference of
# 512x512 is sampled, as check's is above 250,000 pixels).
MAX_POST_SIDE = 512
# Bytes a plane may take per pixel, as posted (base64 of float32 x 3, the normals).
_POST_PLANES = {"depth": 1, "status": 1, "normal": 3, "shadow_rays": 1, "mirror_rays": 1}
MAX_POST_BYTES = 4 * sum(_POST_PLANES.values()) * MAX_POST_SIDE**2 * 4 // 3 + 65536
BODY_FIX = "post the frame as the page does (see the README)"
POST_FIELDS = ("n", "size", "eye", "target", "fov", "eps", "max_steps", "shape", "effects", "ao_method", "planes")


def _pairs(query: str, names: tuple) -> dict:
    """``{name: value}`` of a query string with names from ``names`` only, each once."""
    try:
        pairs = parse_qsl(query, keep_blank_values=True, max_num_fields=params.MAX_FIELDS + len(names))
    except ValueError:
        raise BadParameter("query", f"too many parameters: use at most {', '.join(names)}") from None
    fields = {}
    for name, value in pairs:
        if name not in names:
            raise BadParameter(name[:params.MAX_VALUE_CHARS], f"unknown parameter: use {', '.join(names)}")
        if name in fields:
            raise BadParameter(name[:params.MAX_VALUE_CHARS], "given more than once: pass it once")
        if len(value) > 4 * params.MAX_VALUE_CHARS:
            raise BadParameter(name[:params.MAX_VALUE_CHARS], f"value longer than {4 * params.MAX_VALUE_CHARS} characters")
        fields[name] = value
    return fields


def _effects(text: str) -> Effects:
    try:
        return scene_effects.parse(text)
    except ValueError as error:
        raise BadParameter("effects", str(error)) from None


AO_METHOD = find(MARCH_SETTINGS, "ao_method")  # march's declaration: its choices, default and words


def _ao_method(text: str) -> str:
    try:
        return AO_METHOD.check(text)
    except ValueError as error:
        raise BadParameter("ao_method", str(error)) from None


def parse_shader_query(query: str) -> dict:
    """The keyword arguments of ``webgl.live_sources`` a ``/api/live/shader`` query asks for."""
    fields = _pairs(query, SHADER_FIELDS)
    try:
        n = values.whole_number(0, "n", webgl.MAX_LEVEL)(fields.get("n", str(params.DEFAULT_LEVEL)))
    except ValueError as error:
        raise BadParameter("n", str(error)) from None
    scene = fields.get("scene", "bare")
    if scene not in SCENES:
        raise BadParameter("scene", f"scene must be one of {', '.join(SCENES)}, got {scene!r}")
    if scene == "bare" and "effects" in fields:
        raise BadParameter("effects", "effects belong to the lit scene: pass scene=lit")
    shape = fields.get("shape", MARCH_DEFAULTS["shape"])
    try:
        check_settings(shape=shape)
    except ValueError as error:
        raise BadParameter("shape", str(error)) from None
    return {"n": n, "effects": _effects(fields.get("effects", "light")) if scene == "lit" else None,
            "shape": shape, "ao_method": _ao_method(fields.get("ao_method", MARCH_DEFAULTS["ao_method"]))}


def config() -> dict:
    """What the page reads once: defaults and limits, from the Python values they stand for."""
    camera = default_camera()
    return {
        "defaults": {"n": params.DEFAULT_LEVEL, "eye": list(camera.eye), "target": list(camera.target),
                     "fov": camera.fov, "eps": MARCH_DEFAULTS["eps"], "max_steps": MARCH_DEFAULTS["max_steps"],
                     "shape": MARCH_DEFAULTS["shape"], "ao_method": MARCH_DEFAULTS["ao_method"]},
        "limits": {"max_level": webgl.MAX_LEVEL, "max_lights": scene_effects.MAX_LIGHTS,
                   "max_reflections": scene_effects.MAX_REFLECTIONS, "max_copies": scene_effects.MAX_COPIES,
                   "max_post_side": MAX_POST_SIDE, "max_steps": params.MAX_STEPS},
        "targets": [list(target) for target in webgl.TARGETS],
        "ao_methods": list(AO_METHOD.choices),
    }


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
        return {**self.view.settings(), "ao_method": self.ao_method} if self.view.method == "march" else {}

    def key(self) -> str:
        canonical = json.dumps([self.view.key(), self.effects.describe(), self.settings().get("ao_method")])
        return hashlib.sha256(canonical.encode()).hexdigest()[:16]

    def describe(self) -> str:
        return f"{self.view.method} n={self.view.n} lit ({self.effects.describe()}) at {self.view.width}x{self.view.height}"

    def support(self) -> dict:
        """``{effect: [kind, how]}`` of each effect asked for (``light`` first), from the method's EFFECTS table."""
        table = effect_support(self.view.method)
        return {name: list(table[name]) for name in ["light", *self.effects.names()]}


def parse_lit_request(query: str) -> LitRequest:
    """A ``/api/lit`` query: ``/api/render``'s parameters plus ``effects`` and ``ao_method``."""
    fields = _pairs(query, params.PARAMETERS + LIT_FIELDS)
    rest = urlencode([(k, v) for k, v in fields.items() if k not in LIT_FIELDS])
    view = params.parse_request(rest)
    return LitRequest(view, _effects(fields.get("effects", "light")),
                      _ao_method(fields.get("ao_method", MARCH_DEFAULTS["ao_method"])))


def check_lit_within_limits(request: LitRequest) -> Scene:
    """The server's caps (``params.check_within_limits``) on the lit view, copies counted as triangles, and its
    cost estimate held to the server's bound (``limits.check_job``)."""
    params.check_within_limits(request.view)
    method, n = request.view.method, request.view.n
    drawn, _ = request.drawn()
    if method in MESH_METHODS and counts(n)["triangles"] * drawn.copies > MAX_MESH_TRIANGLES:
        raise BadParameter("effects", f"{drawn.copies} copies of the level-{n} mesh is "
                                      f"{counts(n)['triangles'] * drawn.copies:,} triangles for {method}; the demo "
                                      f"server draws at most {MAX_MESH_TRIANGLES:,}: fewer copies or a lower n")
    scene = request.scene()
    try:  # the server's bound first: it names the smallest change that fits, the technique's own door does not
        limits.check_job(method, scene)
    except limits.JobTooLarge as error:
        raise BadParameter(error.parameter, str(error)) from None
    try:
        check_feasible(method, scene, **request.settings())
    except MeshTooLarge as error:
        raise BadParameter("n", str(error)) from None
    except ValueError as error:
        raise BadParameter("effects", str(error)) from None
    return scene


@dataclass(frozen=True)
class PostedFrame:
    """The browser's frame: what it marched (camera, n, settings, effects) and what it read back.

    ``frame`` is the bare scene's depth, status and normals (a Frame held to
    march's tolerances); ``counters`` the lit view's per-pixel shadow and
    mirror rays (or None for the bare view).
    """

    n: int
    camera: Camera
    settings: dict
    frame: object
    effects: Effects | None = None
    ao_method: str = "steps"
    counters: dict | None = None

    def scene(self) -> Scene:
        return Scene(n=self.n, camera=self.camera)

    def describe(self) -> str:
        return f"check of the browser's frame n={self.n} at {self.camera.width}x{self.camera.height}"

    def key(self) -> str:
        digest = hashlib.sha256()
        for array in (self.frame.depth, self.frame.status, self.frame.normal):
            digest.update(np.ascontiguousarray(array).tobytes())
        digest.update(json.dumps([self.n, self.camera.eye, self.camera.target, self.camera.fov, self.camera.size,
                                  sorted(self.settings.items()),
                                  None if self.effects is None else self.effects.describe()]).encode())
        for name in sorted(self.counters or {}):
            digest.update(self.counters[name].tobytes())
        return digest.hexdigest()[:16]


def _number(body: dict, name: str, parse, default=None):
    value = body.get(name, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise BadParameter(name, f"{name} must be a number, got {json.dumps(value)[:40]}")
    try:
        return parse(repr(value))
    except ValueError as error:
        raise BadParameter(name, str(error)) from None


def _vector(body: dict, name: str) -> tuple:
    value = body.get(name)
    if not isinstance(value, list) or len(value) != 3 or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise BadParameter(name, f"{name} must be a list of three numbers, got {json.dumps(value)[:60]}")
    try:
        return values.vector(",".join(repr(float(v)) for v in value))
    except ValueError as error:
        raise BadParameter(name, str(error)) from None


def _plane(planes: dict, name: str, count: int, dtype) -> np.ndarray:
    text = planes.get(name)
    if not isinstance(text, str):
        raise BadParameter(f"planes.{name}", f"planes.{name} must be a base64 string of {count:,} {np.dtype(dtype).name}")
    try:
        raw = base64.b64decode(text, validate=True)
    except (binascii.Error, ValueError):
        raise BadParameter(f"planes.{name}", f"planes.{name} is not base64") from None
    expected = count * np.dtype(dtype).itemsize
    if len(raw) != expected:
        raise BadParameter(f"planes.{name}", f"planes.{name} holds {len(raw):,} bytes, expected {expected:,} "
                                             f"({count:,} {np.dtype(dtype).name})")
    return np.frombuffer(raw, dtype=np.dtype(dtype).newbyteorder("<")).astype(dtype)


def parse_posted_frame(body: bytes) -> PostedFrame:
    """A ``POST /api/check`` body (JSON, see the README) as a validated :class:`PostedFrame`.

    Raises BadParameter naming the field: not JSON, a missing or malformed
    field, a plane of the wrong length, a size over MAX_POST_SIDE, or arrays
    ``python -m compare check --frame`` would refuse.
    """
    try:
        data = inputs.parse_json(body, "body", fix=BODY_FIX)
    except inputs.InputError as error:
        raise BadParameter("body", inputs.crop(str(error))) from None
    if not isinstance(data, dict):
        raise BadParameter("body", "body must be a JSON object with " + ", ".join(POST_FIELDS))
    unknown = sorted(set(data) - set(POST_FIELDS))
    if unknown:
        raise BadParameter(unknown[0][:params.MAX_VALUE_CHARS], f"unknown field: use {', '.join(POST_FIELDS)}")
    n = _number(data, "n", values.whole_number(0, "n", webgl.MAX_LEVEL))
    size = data.get("size")
    if not (isinstance(size, list) and len(size) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in size)
            and all(1 <= v <= MAX_POST_SIDE for v in size)):
        raise BadParameter("size", f"size must be [width, height], each a whole number from 1 to {MAX_POST_SIDE}, "
                                   f"got {json.dumps(size)[:40]}")
    width, height = size
    eye, target = _vector(data, "eye"), _vector(data, "target")
    fov = _number(data, "fov", values.fov("fov"))
    try:
        camera = Camera(eye=eye, target=target, fov=fov, width=width, height=height)
    except ValueError as error:
        raise BadParameter("eye", str(error)) from None
    try:
        settings = check_settings(eps=_number(data, "eps", float, MARCH_DEFAULTS["eps"]),
                                  max_steps=_number(data, "max_steps", int, MARCH_DEFAULTS["max_steps"]),
                                  shape=data.get("shape", MARCH_DEFAULTS["shape"]),
                                  ao_method=data.get("ao_method", MARCH_DEFAULTS["ao_method"]))
    except (TypeError, ValueError) as error:
        raise BadParameter("settings", str(error).splitlines()[0]) from None
    if settings["max_steps"] * width * height > params.MAX_MARCH_WORK:
        raise BadParameter("max_steps", f"max_steps x pixels must be at most {params.MAX_MARCH_WORK:,} on the demo server")
    effects = None
    if data.get("effects") is not None:
        if not isinstance(data["effects"], str) or len(data["effects"]) > 4 * params.MAX_VALUE_CHARS:
            raise BadParameter("effects", f"effects must be a string like 'light,shadows' of at most "
                                          f"{4 * params.MAX_VALUE_CHARS} characters, or null (the bare view)")
        effects = _effects(data["effects"])
    planes = data.get("planes")
    if not isinstance(planes, dict):
        raise BadParameter("planes", "planes must be an object of base64 arrays: depth, status, normal "
                                     "(and shadow_rays, mirror_rays with effects)")
    count = width * height
    arrays = {"depth": _plane(planes, "depth", count, np.float32).reshape(height, width),
              "status": _plane(planes, "status", count, np.uint8).reshape(height, width),
              "normal": _plane(planes, "normal", 3 * count, np.float32).reshape(height, width, 3)}
    try:
        frame = checks.frame_from_arrays(arrays, method="browser", content=True)
    except ValueError as error:
        raise BadParameter("planes", str(error).splitlines()[0]) from None
    counters = None
    if effects is not None:
        counters = {name: _plane(planes, name, count, np.float32).reshape(height, width)
                    for name in ("shadow_rays", "mirror_rays")}
        for name, array in counters.items():
            if not (np.isfinite(array).all() and (array >= 0).all() and (array == np.round(array)).all()):
                raise BadParameter(f"planes.{name}", f"planes.{name} must hold whole numbers of rays per pixel")
    return PostedFrame(n=n, camera=camera, settings={k: settings[k] for k in ("eps", "max_steps", "shape")},
                       frame=frame, effects=effects, ao_method=settings["ao_method"], counters=counters)


def rays_of_counters(width: int, height: int, counters: dict) -> dict:
    """A frame's rays by kind from its per-pixel counters, as ``python -m compare effects`` counts them
    (``renderers.march.lit``: every pixel's primary; the shadow and mirror rays its shader counted)."""
    return {"primary": width * height, "shadow": int(counters["shadow_rays"].astype(np.float64).sum()),
            "reflection": int(counters["mirror_rays"].astype(np.float64).sum())}

