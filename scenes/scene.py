"""The scene description every renderer takes, and the one shading rule: every renderer's colour follows
:func:`shade`, so their images differ only where their geometry does (trace calls it, raster and march run its
GLSL twin ``glsl/shade.glsl``, constants from :func:`glsl_defines`, on the GPU).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .camera import Camera
from .effects import Effects, scene_radius
from .sierpinski import check_level
from .status import MISS, UNRESOLVED

# Towards the light: the two face orientations the default view sees get
# N.L = 0.69 and 0.29, so neighbouring tetrahedra stay apart on screen.
LIGHT = np.array([0.9, 0.15, 0.45]) / np.linalg.norm([0.9, 0.15, 0.45])
ALBEDO = np.array([0.93, 0.78, 0.52])
AMBIENT = 0.2
BACKGROUND = np.array([30, 32, 38], dtype=np.uint8)
UNRESOLVED_RGB = np.array([255, 0, 255], dtype=np.uint8)  # magenta: never confused with a miss
# Share of a reflective surface's colour that comes from what it mirrors
# (trace's optional reflection rays, as in the ray-budget seed).
REFLECTIVITY = 0.3


def default_camera(width: int = 600, height: int = 600) -> Camera:
    """A three-quarter view that frames the whole tetrahedron.

    The eye lies in no face plane of any level (those planes have dyadic
    offsets), so no face is seen exactly edge-on.
    """
    return Camera(eye=(4.8, 1.3, 1.6), target=(0.0, 0.0, 0.0), fov=40.0, width=width, height=height)


def view_camera(width: int = 600, height: int = 600) -> Camera:
    """The picture view: from above the corner nearest the eye, so three faces and the depth of the holes show.

    ``render``'s default and the report's pictures. The cross-check cameras
    (:func:`default_camera` and the sweep's) are not changed by it. Under
    ``LIGHT`` the three faces get N.L = 0, 0.34 and 0.68 (three shades); the
    eye lies outside the range of every face plane, so no face is edge-on.
    """
    return Camera(eye=(2.7, 3.1, 3.9), target=(0.0, -0.15, 0.0), fov=40.0, width=width, height=height)


def repetition_camera(copies: int, width: int = 600, height: int = 600) -> Camera:
    """The picture view pulled back along its line of sight until every copy of ``repeat:copies`` is in frame."""
    base = view_camera(width, height)
    eye, target = np.asarray(base.eye), np.asarray(base.target)
    reach = scene_radius(copies) / scene_radius(1)
    return replace(base, eye=tuple(target + (eye - target) * reach), target=tuple(target))


@dataclass(frozen=True)
class Scene:
    """What to draw: the level ``n``, the camera, and the effects.

    Parameters
    ----------
    n : int
        Recursion level, >= 0 (4 * 4**n triangles for the mesh methods).
    camera : Camera
        Viewpoint and image size; defaults to :func:`default_camera`.
    effects : Effects, optional
        None (the default): the bare tetrahedron under the directional
        ``LIGHT``, the scene the cross-check judges. An ``Effects``: seed 001's
        lit scene (point lights, a ground square) with the effects it switches on.
    """

    n: int = 5
    camera: Camera = field(default_factory=default_camera)
    effects: Effects | None = None

    def __post_init__(self):
        object.__setattr__(self, "n", check_level(self.n))
        if not isinstance(self.camera, Camera):
            raise ValueError("camera must be a scenes.Camera")
        if self.effects is not None and not isinstance(self.effects, Effects):
            raise ValueError("effects must be a scenes.effects.Effects or None")

    def as_record(self) -> dict:
        """The scene as JSON-able data (``n``, ``size``, ``eye``, ``target``, ``fov``, ``effects`` as
        ``--effects`` spells them or None): what a frame file carries; :func:`scene_from_record` reads it back."""
        cam = self.camera
        return {"n": self.n, "size": [cam.width, cam.height], "eye": list(cam.eye), "target": list(cam.target),
                "fov": cam.fov, "effects": None if self.effects is None else self.effects.describe()}


SCENE_FIELDS = ("n", "size", "eye", "target", "fov", "effects")
# Closer than this (relative to the eye's distance from the origin, at least 1)
# the eye cannot be told from a point on the surface: float32 ray origins hold
# positions to about 2**-23 of their size.
EYE_CLEARANCE_REL = 2.0**-23


def eye_on_or_in_solid(scene: Scene) -> str | None:
    """Where the eye lies when it is inside the level-n solid ("inside") or on its surface ("on"), else None.

    Rays then start on or in the object, so each method sees something else
    (trace depth -0.0, raster misses, march unresolved): a camera worth a warning.
    """
    from .exact import distance

    eye = np.asarray(scene.camera.eye)
    signed = float(distance(eye, scene.n, signed=True))
    if signed < 0:
        return "inside"
    return "on" if signed <= EYE_CLEARANCE_REL * max(1.0, float(np.linalg.norm(eye))) else None


def scene_from_record(record) -> Scene:
    """The Scene of :meth:`Scene.as_record`'s data; ValueError naming a missing or bad field."""
    from . import effects as effect_names

    if not isinstance(record, dict):
        raise ValueError(f"a scene record must be a dict of {', '.join(SCENE_FIELDS)}, got {type(record).__name__}")
    missing = [name for name in SCENE_FIELDS if name not in record]
    if missing:
        raise ValueError(f"the scene record lacks {', '.join(missing)}: it needs {', '.join(SCENE_FIELDS)}")
    unknown = sorted(str(name) for name in record if name not in SCENE_FIELDS)
    if unknown:
        raise ValueError(f"the scene record holds {unknown[0][:40]!r}, which a scene does not: it holds "
                         f"{', '.join(SCENE_FIELDS)} only")
    size = record["size"]
    if not isinstance(size, (list, tuple)) or len(size) != 2:
        raise ValueError(f"the scene record's size must be [width, height], got {size!r}")
    camera = Camera(eye=record["eye"], target=record["target"], fov=record["fov"],
                    width=size[0], height=size[1])
    effects = record["effects"]
    return Scene(n=record["n"], camera=camera, effects=None if effects is None else effect_names.parse(effects))


def radiance(normal: np.ndarray, lit=None) -> np.ndarray:
    """Linear Lambert radiance (float64, ..., 3) from ``LIGHT``; ambient only where not ``lit``."""
    lambert = np.clip(np.asarray(normal, dtype=np.float64) @ LIGHT, 0.0, 1.0)
    if lit is not None:
        lambert = np.where(lit, lambert, 0.0)
    return ALBEDO * (AMBIENT + (1.0 - AMBIENT) * lambert[..., None])


def shade(normal: np.ndarray, status: np.ndarray, lit=None, value=None) -> np.ndarray:
    """Lambert shading from the fixed light ``LIGHT``.

    Parameters
    ----------
    normal : (H, W, 3) float array
        Unit world-space normals.
    status : (H, W) int array
        0 miss, 1 hit, 2 unresolved.
    lit : (H, W) bool array, optional
        False where a shadow ray found the light blocked (ambient only).
    value : (H, W, 3) float array, optional
        Precomputed linear radiance (e.g. with reflections mixed in) to use
        instead of :func:`radiance`.

    Returns
    -------
    (H, W, 3) uint8 image.
    """
    normal = np.asarray(normal, dtype=np.float64)
    status = np.asarray(status)
    if normal.shape[:-1] != status.shape or normal.shape[-1] != 3:
        raise ValueError(f"normal {normal.shape} and status {status.shape} must be (H, W, 3) and (H, W)")
    value = radiance(normal, lit) if value is None else value
    image = np.round(np.clip(value, 0.0, 1.0) * 255.0).astype(np.uint8)
    image[status == MISS] = BACKGROUND
    image[status == UNRESOLVED] = UNRESOLVED_RGB
    return image


def glsl_defines() -> dict:
    """This module's shading constants as the ``#define``s of ``glsl/shade.glsl`` (double and uint literals)."""
    def dvec(values):
        return "dvec3(" + ", ".join(f"{float(v)!r}LF" for v in values) + ")"

    def uvec(values):
        return "uvec3(" + ", ".join(f"{int(v)}u" for v in values) + ")"

    return {"SHADE_LIGHT": dvec(LIGHT), "SHADE_ALBEDO": dvec(ALBEDO), "SHADE_AMBIENT": f"{float(AMBIENT)!r}LF",
            "BACKGROUND_RGB": uvec(BACKGROUND), "UNRESOLVED_RGB": uvec(UNRESOLVED_RGB)}
