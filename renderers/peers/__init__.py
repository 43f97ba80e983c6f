"""Peers: what a user would pick instead of our renderers, on the same scene.

Each peer is a renderer like ours: a module with ``check_settings`` and
``render(scene, **settings) -> Frame``, reachable through
``renderers.render("peer-...", scene)``, with the usual conventions (depth =
distance along the unit camera ray, +inf on a miss; status 0/1/2) and stats
from :func:`renderers.frame.cost`, so the sweep, ``check`` and the report
treat ours and theirs alike.

``peer-trimesh`` (:mod:`.trimesh_ray`)
    ``trimesh.ray`` on ``scenes.sierpinski.mesh(n)``.
``peer-pyrender`` (:mod:`.pyrender_raster`)
    pyrender's ``OffscreenRenderer`` (PyOpenGL on EGL), depth only.
``peer-numpy-march`` (:mod:`.numpy_march`)
    A plain vectorised float64 numpy sphere tracer of ``scenes.de.distance``.
``peer-glsl-march`` (:mod:`.glsl_march`)
    The textbook GLSL sphere tracer of the same DE: one full-screen pass from
    the eye, no bound, no stages.

Each declares its settings (``SETTINGS``); those it shares with ours (the
marchers' ``eps`` and ``max_steps``) are ours, with the peer's own range.

:func:`available` says which peers can run here and, for those that cannot, why.
"""
from __future__ import annotations

import importlib.util

import numpy as np

from scenes import Scene, shade

from ..frame import Frame

PYRENDER_HINT = "pip install 'sierpinski-compare[peers]' (or: pip install pyrender)"
TRIMESH_HINT = "pip install trimesh"


class PeerUnavailable(RuntimeError):
    """A peer's optional package is missing or cannot start here; the message says what to install."""


def require_scene(scene) -> Scene:
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a scenes.Scene (e.g. Scene(5, Camera(...))), got {type(scene).__name__}")
    return scene


def camera_rays(scene: Scene):
    """The eye (float64) and the (W*H, 3) unit camera directions."""
    cam = scene.camera
    return np.asarray(cam.eye, dtype=np.float64), cam.directions().reshape(-1, 3)


def to_frame(method, scene, depth, normal, status, steps=None, stats=None) -> Frame:
    """Flat per-ray arrays reshaped into a Frame of the scene's image size."""
    shape = (scene.camera.height, scene.camera.width)
    depth = np.ascontiguousarray(depth.reshape(shape), dtype=np.float32)
    normal = np.ascontiguousarray(normal.reshape(shape + (3,)), dtype=np.float32)
    status = np.ascontiguousarray(status.reshape(shape), dtype=np.uint8)
    if steps is not None:
        steps = np.ascontiguousarray(steps.reshape(shape), dtype=np.int32)
    return Frame(method=method, color=shade(normal, status), depth=depth, normal=normal,
                 status=status, steps=steps, stats=stats or {})


def available() -> dict:
    """``{method: None or reason}``: None where the peer can run, else why not and what to install."""
    out = {}
    out["peer-trimesh"] = None if importlib.util.find_spec("trimesh") else f"trimesh is not installed; {TRIMESH_HINT}"
    missing = [name for name in ("pyrender", "OpenGL", "trimesh") if importlib.util.find_spec(name) is None]
    out["peer-pyrender"] = f"{', '.join(missing)} not installed; {PYRENDER_HINT}" if missing else None
    out["peer-numpy-march"] = None  # numpy only
    out["peer-glsl-march"] = None  # GLSL on our own context: renderers.gl says when there is none
    return out
