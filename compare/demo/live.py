"""The live view's server side: its page config, the lit view's bounds, and the browser's frame posted to be judged.
The live view's queries (``/api/live/shader``, ``/api/lit``) are parsed by ``params``, the one parser of the
server's parameters; ``POST /api/check``'s body is parsed here, at the door (:func:`parse_posted_frame`). What it
returns is picklable: the render process (``compare.demo.jobs``) does the work.
"""
from __future__ import annotations

import base64
import binascii
import hashlib
import json
from dataclasses import dataclass

import numpy as np

from renderers import check_feasible
from renderers.march import DEFAULTS as MARCH_DEFAULTS
from renderers.march import SETTINGS as MARCH_SETTINGS
from renderers.march import check_settings
from renderers.meshes import MeshTooLarge
from renderers.registry import MESH_METHODS
from renderers.settings import find
from scenes import Camera, Scene, default_camera
from scenes import effects as scene_effects
from scenes.effects import Effects
from scenes.sierpinski import counts

from .. import checks, inputs, values
from . import limits, params, webgl
from .limits import (
    MAX_EFFECTS_CHARS,
    MAX_MARCH_WORK,
    MAX_MESH_TRIANGLES,
    MAX_POST_BYTES,
    MAX_POST_SIDE,
    MAX_VALUE_CHARS,
)
from .params import BadParameter, LitRequest

__all__ = ["MAX_POST_BYTES", "MAX_POST_SIDE", "PostedFrame", "check_lit_within_limits", "config",
           "parse_posted_frame", "rays_of_counters"]

BODY_FIX = "post the frame as the page does (see the README)"
POST_FIELDS = ("n", "size", "eye", "target", "fov", "eps", "max_steps", "shape", "effects", "ao_method", "planes",
               "tolerances", "subpixel_bits")
# GL_SUBPIXEL_BITS a raster frame may name: the OpenGL (ES) spec's minimum up to what any GL has.
SUBPIXEL_BITS_RANGE = (4, 16)
# The tolerances a posted frame may be held to: the live marcher's (the default) or the live raster's.
POSTED_TOLERANCES = ("march", "raster")


def config() -> dict:
    """What the page reads once: defaults and limits, from the Python values they stand for."""
    camera = default_camera()
    return {
        "defaults": {"n": params.DEFAULT_LEVEL, "eye": list(camera.eye), "target": list(camera.target),
                     "fov": camera.fov, "eps": MARCH_DEFAULTS["eps"], "max_steps": MARCH_DEFAULTS["max_steps"],
                     "shape": MARCH_DEFAULTS["shape"], "ao_method": MARCH_DEFAULTS["ao_method"]},
        "limits": {"max_level": webgl.MAX_LEVEL, "max_lights": scene_effects.MAX_LIGHTS,
                   "max_reflections": scene_effects.MAX_REFLECTIONS, "max_copies": scene_effects.MAX_COPIES,
                   "max_post_side": MAX_POST_SIDE, "max_steps": limits.MAX_STEPS,
                   "raster_max_level": webgl.raster_max_level()},
        "targets": [list(target) for target in webgl.TARGETS],
        "ao_methods": list(find(MARCH_SETTINGS, "ao_method").choices),
    }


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
    ``tolerances``: march's for the live marcher, raster's for the live raster); ``counters`` the lit view's per-pixel shadow and
    mirror rays (or None for the bare view).
    """

    n: int
    camera: Camera
    settings: dict
    frame: object
    effects: Effects | None = None
    ao_method: str = "steps"
    counters: dict | None = None
    tolerances: str = "march"
    subpixel_bits: int | None = None

    def scene(self) -> Scene:
        return Scene(n=self.n, camera=self.camera)

    def describe(self) -> str:
        return f"check of the browser's {self.tolerances} frame n={self.n} at {self.camera.width}x{self.camera.height}"

    def key(self) -> str:
        digest = hashlib.sha256()
        for array in (self.frame.depth, self.frame.status, self.frame.normal):
            digest.update(np.ascontiguousarray(array).tobytes())
        digest.update(json.dumps([self.n, self.camera.eye, self.camera.target, self.camera.fov, self.camera.size,
                                  sorted(self.settings.items()),
                                  None if self.effects is None else self.effects.describe(),
                                  self.tolerances, self.subpixel_bits]).encode())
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

    It runs on the server's threads and renders nothing. The body holds the browser's depth, status and normals
    (float render targets read back), with the camera and n they were marched at, and the lit view's ray counters.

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
        raise BadParameter(unknown[0][:MAX_VALUE_CHARS], f"unknown field: use {', '.join(POST_FIELDS)}")
    n = _number(data, "n", values.whole_number(0, "n", webgl.MAX_LEVEL))
    size = data.get("size")
    if not (isinstance(size, list) and len(size) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in size)
            and all(1 <= v <= MAX_POST_SIDE for v in size)):
        raise BadParameter("size", f"size must be [width, height], each a whole number from 1 to {MAX_POST_SIDE}, "
                                   f"got {json.dumps(size)[:40]}")
    width, height = size
    tolerances = data.get("tolerances", "march")
    if tolerances not in POSTED_TOLERANCES:
        raise BadParameter("tolerances", f"tolerances must be one of {', '.join(POSTED_TOLERANCES)} (whose frame "
                                         f"it is), got {json.dumps(tolerances)[:40]}")
    if tolerances == "raster" and data.get("effects") is not None:
        raise BadParameter("effects", "the live raster draws the bare scene: post effects null with raster tolerances")
    subpixel_bits = data.get("subpixel_bits")
    low, high = SUBPIXEL_BITS_RANGE
    if subpixel_bits is not None and not (tolerances == "raster" and isinstance(subpixel_bits, int)
                                          and not isinstance(subpixel_bits, bool) and low <= subpixel_bits <= high):
        raise BadParameter("subpixel_bits", f"subpixel_bits must be the raster's GL_SUBPIXEL_BITS, a whole number "
                                            f"from {low} to {high}, with tolerances raster; got "
                                            f"{json.dumps(subpixel_bits)[:40]}")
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
    if settings["max_steps"] * width * height > MAX_MARCH_WORK:
        raise BadParameter("max_steps", f"max_steps x pixels must be at most {MAX_MARCH_WORK:,} on the demo server")
    effects = None
    if data.get("effects") is not None:
        if not isinstance(data["effects"], str) or len(data["effects"]) > MAX_EFFECTS_CHARS:
            raise BadParameter("effects", f"effects must be a string like 'light,shadows' of at most "
                                          f"{MAX_EFFECTS_CHARS} characters, or null (the bare view)")
        effects = params.parse_query([("effects", data["effects"])], (params.EFFECTS,))["effects"]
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
                       frame=frame, effects=effects, ao_method=settings["ao_method"], counters=counters,
                       tolerances=tolerances, subpixel_bits=subpixel_bits)


def rays_of_counters(width: int, height: int, counters: dict) -> dict:
    """A frame's rays by kind from its per-pixel counters, as ``python -m compare effects`` counts them
    (``renderers.march.lit``: every pixel's primary; the shadow and mirror rays its shader counted)."""
    return {"primary": width * height, "shadow": int(counters["shadow_rays"].astype(np.float64).sum()),
            "reflection": int(counters["mirror_rays"].astype(np.float64).sum())}

